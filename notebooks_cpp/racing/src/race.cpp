// The race behind ccmkit_racing (see the header comment of ccmkit_racing.cpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

#include "backend.hpp"
#include "ccmkit/racing/cost_map.hpp"
#include "ccmkit/racing/costs.hpp"
#include "ccmkit/racing/disturbances.hpp"
#include "ccmkit/racing/laps.hpp"
#include "ccmkit/racing/lqr_feedback.hpp"
#include "ccmkit/racing/plot.hpp"
#include "ccmkit/racing/race.hpp"
#include "ccmkit/racing/track.hpp"
#include "ccmkit/racing/training.hpp"
#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/racing/autorally_plant.hpp"
#include "ccmkit/racing/neural_car_model.hpp"
#include "ccmkit/systems/atomic_file.hpp"
#include "race_loop.hpp"

namespace ccmkit::racing {
namespace {

namespace fs = std::filesystem;
using detail::fmt;
using detail::label;
using detail::Plant;
using detail::RaceEnv;
using detail::RunResult;

/// The CPU back end: rmppi::Mppi / TubeMppi / Rmppi with LqrTrackingProvider, o.threads threads.
template <class Model>
std::vector<RunResult> run_all_cpu(const Model& model, const RaceEnv& env) {
  using S = typename Model::Scalar;
  using Cost = AutorallyCost<S>;
  using Prov = LqrTrackingProvider<Model>;
  return detail::run_all(model, env.map.view<S>(), env,
                         [&](const std::string& c, double v, const Cost& cost, const rmppi::Settings<S, 2>& st,
                             const LqrWeights<7, 2>& w) {
                           if (c == "mppi") {
                             rmppi::Mppi<Model, Cost> ctrl(model, cost, st);
                             return detail::race(ctrl, c, v, env);
                           }
                           if (c == "tube") {
                             rmppi::TubeMppi<Model, Cost, Prov> ctrl(model, cost, st, Prov(model, w));
                             return detail::race(ctrl, c, v, env);
                           }
                           rmppi::Rmppi<Model, Cost, Prov> ctrl(model, cost, st, Prov(model, w));
                           return detail::race(ctrl, c, v, env);
                         });
}

struct TableRow {
  double lap_mean = 0, lap_std = 0, speed_mean = 0, speed_std = 0, fastest = 0, top = 0, max_slip = 0, dist_mean = 0,
         dist_std = 0;
  int timed = 0;
};

TableRow table_row(const RunResult& r, int warmup) {
  TableRow row;
  std::vector<LapRecord> laps(r.laps.begin() + std::min<std::ptrdiff_t>(warmup, static_cast<std::ptrdiff_t>(r.laps.size())),
                              r.laps.end());
  row.timed = static_cast<int>(laps.size());
  if (laps.empty()) return row;
  auto mean_std = [](const std::vector<double>& v, double& m, double& s) {
    m = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
    double q = 0;
    for (double a : v) q += (a - m) * (a - m);
    s = v.size() > 1 ? std::sqrt(q / static_cast<double>(v.size() - 1)) : 0.0;
  };
  std::vector<double> times, dists;
  double n = 0, sum = 0, sq = 0;
  row.fastest = 1e300;
  for (const auto& l : laps) {
    times.push_back(l.time);
    dists.push_back(l.distance);
    row.fastest = std::min(row.fastest, l.time);
    row.top = std::max(row.top, l.top_speed);
    row.max_slip = std::max(row.max_slip, l.max_slip);
    // Pool the per-lap sample statistics (speed over all timed samples, as Table I's "mean speed").
    n += l.samples;
    sum += l.mean_speed * l.samples;
    sq += (l.speed_std * l.speed_std + l.mean_speed * l.mean_speed) * l.samples;
  }
  mean_std(times, row.lap_mean, row.lap_std);
  mean_std(dists, row.dist_mean, row.dist_std);
  row.speed_mean = sum / n;
  row.speed_std = std::sqrt(std::max(0.0, sq / n - row.speed_mean * row.speed_mean));
  return row;
}

void write_outputs(const std::vector<RunResult>& runs, const Track& track, const RacingSettings& o, const SamplerSizes& z,
                   const std::string& backend_note, const std::string& model_note, const std::string& out) {
  // Time series.
  for (const auto& r : runs) {
    const std::string path = out + "/racing_" + r.controller + "_" + fmt(r.target_speed, 0) + ".csv";
    AtomicOutputFile af(path);  // temporary file + rename: never a truncated CSV
    std::ostream& f = af.stream();
    f << "t,px,py,yaw,roll,vx,vy,yaw_rate,steering,throttle,free_energy_real,free_energy_nominal,candidate,nominal_reset,crash,lap,solve_ms\n";
    f << std::setprecision(7);
    for (const auto& s : r.samples) {
      f << s.t;
      for (int i = 0; i < 7; ++i) f << ',' << s.x(i);
      f << ',' << s.u(0) << ',' << s.u(1) << ',' << s.f_real << ',' << s.f_nominal << ',' << s.candidate << ','
        << int(s.nominal_reset) << ',' << int(s.crashed) << ',' << s.lap << ',' << s.solve_ms << '\n';
    }
    af.commit();
  }
  {
    AtomicOutputFile af(out + "/racing_laps.csv");
    std::ostream& f = af.stream();
    f << "controller,target_speed,lap,warmup,start_time,lap_time,distance,mean_speed,speed_std,top_speed,max_slip,crashes\n";
    for (const auto& r : runs)
      for (const auto& l : r.laps)
        f << r.controller << ',' << r.target_speed << ',' << l.index << ',' << int(l.index <= o.warmup_laps) << ',' << l.start_time
          << ',' << l.time << ',' << l.distance << ',' << l.mean_speed << ',' << l.speed_std << ',' << l.top_speed << ','
          << l.max_slip << ',' << l.crashes << '\n';
    af.commit();
  }
  AtomicOutputFile csv_file(out + "/racing_summary.csv");
  std::ostream& csv = csv_file.stream();
  csv << "controller,target_speed,timed_laps,mean_lap_time,lap_time_std,mean_speed,speed_std,fastest_lap,top_speed,max_slip,"
         "mean_lap_distance,lap_distance_std,crashes,crashes_timed,nominal_resets,solve_ms_mean,solve_ms_max,finished\n";
  std::ostringstream table;
  table << "| Controller | Target (m/s) | Timed laps | Mean Lap Time (s) | Mean Speed (m/s) | Fastest Lap (s) | Top / Target Speed | "
           "Max slip (rad) | Mean Lap Dist. (m) | Crashes (timed / all) | Solve (ms, mean / max) |\n";
  table << "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : runs) {
    const TableRow row = table_row(r, o.warmup_laps);
    csv << r.controller << ',' << r.target_speed << ',' << row.timed << ',' << row.lap_mean << ',' << row.lap_std << ','
        << row.speed_mean << ',' << row.speed_std << ',' << row.fastest << ',' << row.top << ',' << row.max_slip << ','
        << row.dist_mean << ',' << row.dist_std << ',' << r.crashes << ',' << r.crashes_timed << ',' << r.nominal_resets << ','
        << r.solve_ms_mean << ',' << r.solve_ms_max << ',' << int(r.finished) << '\n';
    table << "| " << label(r.controller) << " | " << fmt(r.target_speed, 0) << " | " << row.timed << " | ";
    if (row.timed > 0)
      table << fmt(row.lap_mean) << " ± " << fmt(row.lap_std) << " | " << fmt(row.speed_mean) << " ± " << fmt(row.speed_std) << " | "
            << fmt(row.fastest) << " | " << fmt(row.top) << " / " << fmt(r.target_speed, 0) << " | " << fmt(row.max_slip) << " | "
            << fmt(row.dist_mean) << " ± " << fmt(row.dist_std);
    else
      table << "- | - | - | - | - | -";
    table << " | " << r.crashes_timed << " / " << r.crashes << " | " << fmt(r.solve_ms_mean) << " / " << fmt(r.solve_ms_max, 1)
          << " |\n";
  }

  csv_file.commit();

  // Plots.
  std::vector<std::string> pngs;
  PlotSeries inner{"boundary", {}, {}, "lines lc rgb 'black' lw 1"}, outer{"", {}, {}, "lines lc rgb 'black' lw 1"},
      centre{"centre line", {}, {}, "lines lc rgb 'gray' dt 2"};
  for (std::size_t k = 0; k <= track.points().size(); ++k) {
    const double s = track.length() * static_cast<double>(k) / static_cast<double>(track.points().size());
    const Eigen::Vector2d p = track.position(s);
    const double h = track.heading(s);
    const Eigen::Vector2d n(-std::sin(h), std::cos(h));
    centre.x.push_back(p.x());
    centre.y.push_back(p.y());
    inner.x.push_back(p.x() + track.half_width() * n.x());
    inner.y.push_back(p.y() + track.half_width() * n.y());
    outer.x.push_back(p.x() - track.half_width() * n.x());
    outer.y.push_back(p.y() - track.half_width() * n.y());
  }
  for (double v : o.speeds) {
    std::vector<PlotSeries> series{inner, outer, centre};
    for (const auto& r : runs) {
      if (r.target_speed != v) continue;
      PlotSeries line{label(r.controller), {}, {}, "lines lw 1"};
      for (std::size_t i = 0; i < r.samples.size(); i += 2) {
        line.x.push_back(r.samples[i].x(0));
        line.y.push_back(r.samples[i].x(1));
      }
      series.push_back(std::move(line));
    }
    const std::string png = out + "/racing_track_" + fmt(v, 0) + ".png";
    PlotSettings ps;
    ps.title = "Driven lines at target speed " + fmt(v, 0) + " m/s";
    ps.xlabel = "x [m]";
    ps.ylabel = "y [m]";
    ps.equal_axes = true;
    if (o.plots && write_png(png, series, ps)) pngs.push_back(fs::path(png).filename().string());
  }
  for (const auto& r : runs) {
    PlotSeries real{"F_MC(real)", {}, {}, "lines lw 1"}, nom{"F_MC(nominal)", {}, {}, "lines lw 1"};
    for (const auto& s : r.samples) {
      real.x.push_back(s.t);
      real.y.push_back(s.f_real);
      nom.x.push_back(s.t);
      nom.y.push_back(s.f_nominal);
    }
    const std::string png = out + "/racing_free_energy_" + r.controller + "_" + fmt(r.target_speed, 0) + ".png";
    PlotSettings ps;
    ps.title = label(r.controller) + " free energy, target " + fmt(r.target_speed, 0) + " m/s";
    ps.xlabel = "t [s]";
    ps.ylabel = "free energy";
    ps.height = 500;
    if (o.plots && write_png(png, {real, nom}, ps)) pngs.push_back(fs::path(png).filename().string());
  }

  AtomicOutputFile md_file(out + "/racing_report.md");
  std::ostream& md = md_file.stream();
  md << "# AutoRally-style racing (the paper's Table I in simulation)\n\n";
  md << "Plant: dynamic single-track car with Pacejka tyres and roll (`notebooks_cpp/racing/include/ccmkit/racing/autorally_plant.hpp`), 50 Hz. "
     << "Controller model: " << model_note << ". Track: " << fmt(track.length(), 1) << " m centre line, "
     << fmt(2 * track.half_width(), 1) << " m wide. Cost: " << o.cost << " (slip limit " << o.slip_limit << " rad). "
     << "Disturbances: " << (o.disturbances ? std::to_string(o.friction_patches) + " friction patches (friction x 0.55-0.75), lateral pushes of 4-8 m/s^2 for 0.3 s at " + fmt(o.push_rate, 3) + "/s" : std::string("none"))
     << ". Tube-MPPI and RMPPI use LQR (iLQG-style) tracking gains along the nominal trajectory.\n\n";
  md << "Back end: " << backend_note << ".\n\n";
  md << "Settings: " << z.samples << " samples, horizon " << z.horizon << " steps (" << fmt(z.horizon * 0.02, 2) << " s), lambda "
     << o.lambda << ", noise std (steering, throttle) = (" << o.steer_std << ", " << o.throttle_std << "), alpha " << z.alpha
     << ", RMPPI " << o.candidates << " candidates x " << z.candidate_samples << " samples, seed "
     << o.seed << ". Rolling start at the target speed; " << o.warmup_laps << " warm-up lap(s) excluded from the table; "
     << "crash = leaving the track, |roll| > 1.57 rad, or stranded (< 1 m/s for 2 s, or > 120 deg off the driving direction for 1 s); "
     << "the car is then put back on the centre line at 2 m/s.\n\n";
  md << table.str() << "\n";
  md << "Mean speed and its std are over all timed samples (as in the paper); lap time and distance stds are over laps.\n\n";
  for (const auto& p : pngs) md << "![" << p << "](" << p << ")\n\n";
  md_file.commit();
}

void validate(const RacingSettings& o) {
  auto fail = [](const std::string& what) { throw std::invalid_argument("run_racing: " + what); };
  if (o.laps < 1) fail("laps = " + std::to_string(o.laps) + ", expected >= 1");
  if (o.warmup_laps < 0) fail("warmup_laps = " + std::to_string(o.warmup_laps) + ", expected >= 0");
  if (o.speeds.empty()) fail("speeds is empty");
  for (double v : o.speeds)
    if (!(v > 0 && v < 30)) fail("speed " + std::to_string(v) + " m/s, expected in (0, 30)");
  if (o.controllers.empty()) fail("controllers is empty");
  for (const auto& c : o.controllers)
    if (c != "mppi" && c != "tube" && c != "rmppi") fail("controller '" + c + "', expected mppi, tube or rmppi");
  if (o.model != "neural" && o.model != "analytic") fail("model '" + o.model + "', expected neural or analytic");
  if (o.cost != "robust" && o.cost != "standard") fail("cost '" + o.cost + "', expected robust or standard");
  if (!(o.max_time_factor > 0)) fail("max_time_factor = " + std::to_string(o.max_time_factor) + ", expected > 0");
  if (!(o.train_seconds > 0)) fail("train_seconds = " + std::to_string(o.train_seconds) + ", expected > 0");
  if (!(o.push_rate >= 0)) fail("push_rate = " + std::to_string(o.push_rate) + ", expected >= 0");
  if (o.friction_patches < 0) fail("friction_patches = " + std::to_string(o.friction_patches) + ", expected >= 0");
  if (o.backend != "auto" && o.backend != "cpu" && o.backend != "gpu") fail("backend '" + o.backend + "', expected auto, cpu or gpu");
  // Sampler settings (samples, horizon, lambda, alpha, candidates, ...) are validated by rmppi.
}

}  // namespace

SamplerSizes sampler_sizes(const RacingSettings& o, bool gpu) {
  SamplerSizes z = gpu ? kGpuSamplerDefaults : kCpuSamplerDefaults;
  if (o.samples) z.samples = *o.samples;
  if (o.horizon) z.horizon = *o.horizon;
  if (o.candidate_samples) z.candidate_samples = *o.candidate_samples;
  if (o.alpha) z.alpha = *o.alpha;
  return z;
}

namespace {
// The GPU back end of this build, if any, and whether a device can be used now.
notebooks::GpuProbe racing_gpu_probe() {
#if defined(CCMKIT_RACING_CUDA)
  constexpr std::size_t host_layout = detail::layout_signature();
  if (detail::gpu_layout_signature() != host_layout) {
    // A build problem (the host compiler and nvcc disagree on the layout of the shared types).
    notebooks::GpuProbe p;
    p.built = true;
    p.why = "race.cpp and race_gpu.cu were compiled with different layouts of the shared race types";
    return p;
  }
  return detail::gpu_backend_probe();
#else
  return notebooks::no_gpu_build();
#endif
}
}  // namespace

bool racing_gpu_available(std::string* why) {
  const notebooks::GpuProbe p = racing_gpu_probe();
  if (!p.available && why) *why = p.why;
  return p.available;
}

notebooks::ProgramSummary run_racing(const RacingSettings& o, const std::filesystem::path& out_dir) {
  validate(o);
  // The back end: auto = the GPU when one can be used, else the CPU (notebooks::choose_backend,
  // as the other comparison programs choose theirs).
  const notebooks::Backend backend = notebooks::choose_backend("run_racing", o.backend, racing_gpu_probe());
  const bool gpu = backend.gpu;
  if (!gpu && o.backend != "cpu") std::cout << "ccmkit_racing: " << backend.reason << "; racing on the CPU\n";
  const SamplerSizes sizes = sampler_sizes(o, gpu);
  std::string backend_note;
  if (gpu)
    backend_note = "GPU, " + backend.device +
                   " (rmppi::cuda::GpuMppi / GpuTubeMppi / GpuRmppi in float, CUDA graphs; LQR gains recomputed on the device)";
  else
    backend_note = "CPU, " + std::to_string(o.threads) + " thread(s) (rmppi::Mppi / TubeMppi / Rmppi in float)" +
                   (o.backend == "cpu" ? std::string(", forced with backend = cpu") : std::string());
  const std::string out = out_dir.string();
  const auto t_start = std::chrono::steady_clock::now();
  fs::create_directories(out_dir);
  const Track track = Track::generate();
  const CostMap map = CostMap::build(track);
  const Plant plant;
  DisturbanceSettings ds;
  ds.seed = o.seed + 1000;
  ds.friction_patches = o.disturbances ? o.friction_patches : 0;
  ds.push_rate = o.disturbances ? o.push_rate : 0.0;
  ds.push_accel_min = 4.0;
  ds.push_accel_max = 8.0;
  const double horizon_time = o.max_time_factor * (o.laps + o.warmup_laps) * track.length() / 1.0;
  const Disturbances dist = Disturbances::generate(track, ds, horizon_time);
  std::cout << "ccmkit_racing: track " << fmt(track.length(), 1) << " m, min radius " << fmt(track.min_radius(), 1) << " m, "
            << dist.patches().size() << " friction patches\n";
  std::cout << "ccmkit_racing: back end " << backend_note << "; " << sizes.samples << " samples, horizon " << sizes.horizon
            << ", RMPPI " << o.candidates << " x " << sizes.candidate_samples << ", alpha " << sizes.alpha << "\n";
  const RaceEnv env{plant, track, map, dist, o, sizes};
  auto race_model = [&](const auto& model) {
#if defined(CCMKIT_RACING_CUDA)
    if (gpu) return detail::run_all_gpu(model, env);
#endif
    return run_all_cpu(model, env);
  };

  // Held-out data (independent drive) to report model mismatch for both controller models.
  DataCollectionSettings dc;
  dc.duration = 60.0;
  dc.seed = o.seed + 2;
  const auto holdout = collect_plant_data(plant, track, dc);
  std::string model_note;
  std::vector<RunResult> runs;
  const AutorallyPlant<double> analytic = autorally_mismatched_model<double>();
  if (o.model == "neural") {
    NeuralCarModel<double> net;
    if (!o.network.empty()) {
      net = load_network(o.network);
      model_note = "6-32-32-4 tanh network loaded from " + o.network;
    } else {
      dc.duration = o.train_seconds;
      dc.seed = o.seed + 1;
      const auto train = collect_plant_data(plant, track, dc);
      TrainingSettings ts;
      ts.epochs = o.epochs;
      ts.seed = o.seed + 3;
      TrainingReport rep;
      net = train_network(train, holdout, plant.dt, ts, &rep);
      save_network(net, out + "/network.json");
      model_note = "6-32-32-4 tanh network trained here (Adam, " + std::to_string(o.epochs) + " epochs) on " +
                   fmt(o.train_seconds, 0) + " s of logged plant driving";
    }
    const Vec<double, 4> scale = target_scale(holdout, plant.dt);
    const double e_net = one_step_error(net, holdout, plant.dt, scale);
    const double e_an = one_step_error(analytic, holdout, plant.dt, scale);
    model_note += "; normalised held-out one-step error " + fmt(e_net, 3) + " (analytic model: " + fmt(e_an, 3) +
                  ", predicting the mean: 1)";
    std::cout << "  model: " << model_note << "\n";
    runs = race_model(net.cast<float>());
  } else {
    const Vec<double, 4> scale = target_scale(holdout, plant.dt);
    model_note = "analytic mismatched single-track model (linear saturated tyres); normalised held-out one-step error " +
                 fmt(one_step_error(analytic, holdout, plant.dt, scale), 3);
    std::cout << "  model: " << model_note << "\n";
    runs = race_model(autorally_mismatched_model<float>());
  }
  write_outputs(runs, track, o, sizes, backend_note, model_note, out);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  std::cout << "ccmkit_racing: done in " << fmt(wall, 1) << " s; report " << out << "/racing_report.md\n";
  {
    // Appending in place would not be atomic: the report is read back and rewritten whole.
    std::ifstream in(out + "/racing_report.md", std::ios::binary);
    std::string report((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    write_file_atomically(out + "/racing_report.md", report + "Wall time of the whole program: " + fmt(wall, 1) + " s.\n");
  }
  notebooks::ProgramSummary summary;
  summary.name = "racing";
  summary.report = out_dir / "racing_report.md";
  for (const auto& r : runs) {
    const TableRow row = table_row(r, o.warmup_laps);
    summary.headlines.push_back(label(r.controller) + " at " + fmt(r.target_speed, 0) + " m/s: " + std::to_string(row.timed) +
                                " timed laps, mean lap " + fmt(row.lap_mean) + " s, fastest " + fmt(row.fastest) + " s, " +
                                std::to_string(r.crashes) + " crashes (" + (gpu ? "GPU" : "CPU") + ", " +
                                std::to_string(sizes.samples) + " samples, horizon " + std::to_string(sizes.horizon) + ")");
    summary.ok = summary.ok && r.finished;
  }
  return summary;
}

}  // namespace ccmkit::racing
