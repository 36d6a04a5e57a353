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
#include "ccmkit/systems/autorally_plant.hpp"
#include "ccmkit/systems/neural_car_model.hpp"

namespace ccmkit::racing {
namespace {

namespace fs = std::filesystem;
using Plant = AutorallyPlant<double>;
using PState = Plant::State;
using PControl = Plant::Control;

struct Sample {
  double t;
  PState x;
  PControl u;
  double f_real, f_nominal;
  int candidate;
  bool nominal_reset, crashed;
  int lap;
  double solve_ms;
};

struct RunResult {
  std::string controller;
  double target_speed = 0;
  std::vector<Sample> samples;
  std::vector<LapRecord> laps;  // all laps (warm-up included)
  int crashes = 0;
  int crashes_timed = 0;
  int nominal_resets = 0;
  std::map<int, int> candidate_histogram;
  double solve_ms_mean = 0, solve_ms_max = 0;
  double sim_time = 0;
  bool finished = false;
};

PState start_state(const Track& track, double s, double speed) {
  PState x = PState::Zero();
  const Eigen::Vector2d p = track.position(s);
  x(0) = p.x();
  x(1) = p.y();
  x(2) = track.heading(s);
  x(4) = speed;
  return x;
}

// Puts the car back on the centre line at the projection of x, keeping its heading continuous
// (yaw stays unwrapped for the nominal-state interpolation of RMPPI).
PState reset_after_crash(const Track& track, const PState& x, double speed) {
  const Track::Projection pr = track.project(x.head<2>());
  PState r = start_state(track, pr.s, speed);
  r(2) = x(2) + std::remainder(r(2) - x(2), 2.0 * 3.141592653589793);
  return r;
}

template <class Ctrl>
void reset_controller(Ctrl& ctrl, const typename Ctrl::State& x) {
  using Control = typename Ctrl::Control;
  ctrl.set_control_sequence(std::vector<Control>(static_cast<std::size_t>(ctrl.settings().horizon), Control::Zero()));
  if constexpr (requires { ctrl.set_nominal_state(x); }) ctrl.set_nominal_state(x);
}

template <class Ctrl>
RunResult race(Ctrl& ctrl, const std::string& name, double target_speed, const Plant& plant, const Track& track,
               const CostMap& map, const Disturbances& dist, const RacingSettings& o) {
  using MS = typename Ctrl::State;
  using MScalar = typename Ctrl::S;
  RunResult res;
  res.controller = name;
  res.target_speed = target_speed;
  LapTimer timer(track);
  // Rolling start on the line at the target speed (the paper's laps are flying laps).
  PState x = start_state(track, 0.0, target_speed);
  timer.reset(0.0, x);
  reset_controller(ctrl, MS(x.cast<MScalar>()));
  const int total_laps = o.laps + o.warmup_laps;
  const double t_max = o.max_time_factor * total_laps * track.length() / target_speed;
  double t = 0, solve_sum = 0;
  int steps = 0;
  double slow_time = 0, backwards_time = 0, s_hint = 0;
  while (static_cast<int>(timer.laps().size()) < total_laps && t < t_max) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto rep = ctrl.step(MS(x.cast<MScalar>()));
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    PControl u = rep.u_applied.template cast<double>();
    if (!u.allFinite()) u.setZero();  // never apply NaN controls
    const CarDisturbance<double> d = dist.at(t, x.head<2>());
    PState xn = plant.step(x, u, d);
    t += plant.dt;
    bool crashed = !xn.allFinite() || map(xn(0), xn(1)) >= 1.0 || std::abs(xn(3)) > 1.57;
    if (!crashed) {
      const Track::Projection pr = track.project_near(xn.head<2>(), s_hint, 10.0);
      s_hint = pr.s;
      slow_time = std::hypot(xn(4), xn(5)) < 1.0 ? slow_time + plant.dt : 0.0;
      const double heading_error = std::abs(std::remainder(xn(2) - track.heading(pr.s), 2.0 * 3.141592653589793));
      backwards_time = heading_error > 2.0944 ? backwards_time + plant.dt : 0.0;
      crashed = slow_time > 2.0 || backwards_time > 1.0;
    }
    if (crashed) {
      slow_time = backwards_time = 0.0;
      xn = reset_after_crash(track, xn.allFinite() ? xn : x, 2.0);
      s_hint = track.project(xn.head<2>()).s;
      reset_controller(ctrl, MS(xn.cast<MScalar>()));
      ++res.crashes;
      if (static_cast<int>(timer.laps().size()) >= o.warmup_laps) ++res.crashes_timed;
    }
    timer.update(t, xn, crashed, crashed);
    if (rep.nominal_reset) ++res.nominal_resets;
    if (rep.candidate >= 0) ++res.candidate_histogram[rep.candidate];
    res.samples.push_back({t, xn, u, double(rep.free_energy_real), double(rep.free_energy_nominal), rep.candidate,
                           rep.nominal_reset, crashed, static_cast<int>(timer.laps().size()) + 1, ms});
    solve_sum += ms;
    res.solve_ms_max = std::max(res.solve_ms_max, ms);
    ++steps;
    x = xn;
  }
  res.laps = timer.laps();
  res.solve_ms_mean = steps ? solve_sum / steps : 0.0;
  res.sim_time = t;
  res.finished = static_cast<int>(res.laps.size()) >= total_laps;
  return res;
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

std::string label(const std::string& c) {
  if (c == "mppi") return "MPPI";
  if (c == "tube") return "Tube-MPPI";
  return "RMPPI";
}

std::string fmt(double v, int prec = 2) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(prec) << v;
  return os.str();
}

template <class Model>
std::vector<RunResult> run_all(const Model& model, const Plant& plant, const Track& track, const CostMap& map,
                               const Disturbances& dist, const RacingSettings& o) {
  using S = typename Model::Scalar;
  using Cost = AutorallyCost<S>;
  using Prov = LqrTrackingProvider<Model>;
  std::vector<RunResult> results;
  for (double v : o.speeds) {
    Cost cost;
    cost.map = map.view<S>();
    cost.p.target_speed = S(v);
    cost.p.slip_limit = S(o.slip_limit);
    cost.robust = o.cost == "robust";
    rmppi::Settings<S, 2> st;
    st.samples = o.samples;
    st.horizon = o.horizon;
    st.lambda = S(o.lambda);
    st.alpha = S(o.alpha);
    st.sigma = Mat<S, 2, 2>::Zero();
    st.sigma(0, 0) = S(o.steer_std * o.steer_std);
    st.sigma(1, 1) = S(o.throttle_std * o.throttle_std);
    st.candidates = o.candidates;
    st.candidate_samples = o.candidate_samples;
    st.threads = o.threads;
    st.seed = o.seed;
    typename Prov::Weights w;
    w.Q.diagonal() << 2.0, 2.0, 4.0, 0.0, 1.0, 0.5, 0.2;
    w.R.diagonal() << 20.0, 20.0;
    w.Qf = w.Q;
    for (const auto& c : o.controllers) {
      std::cout << "  racing " << label(c) << " at " << v << " m/s ..." << std::flush;
      const auto t0 = std::chrono::steady_clock::now();
      RunResult r;
      if (c == "mppi") {
        rmppi::Mppi<Model, Cost> ctrl(model, cost, st);
        r = race(ctrl, c, v, plant, track, map, dist, o);
      } else if (c == "tube") {
        rmppi::TubeMppi<Model, Cost, Prov> ctrl(model, cost, st, Prov(model, w));
        r = race(ctrl, c, v, plant, track, map, dist, o);
      } else {
        rmppi::Rmppi<Model, Cost, Prov> ctrl(model, cost, st, Prov(model, w));
        r = race(ctrl, c, v, plant, track, map, dist, o);
      }
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::cout << " " << r.laps.size() << " laps, " << r.crashes << " crashes, " << fmt(r.sim_time, 1) << " s simulated in "
                << fmt(wall, 1) << " s (" << fmt(r.solve_ms_mean, 2) << " ms/step)\n";
      results.push_back(std::move(r));
    }
  }
  return results;
}

void write_outputs(const std::vector<RunResult>& runs, const Track& track, const RacingSettings& o, const std::string& model_note,
                   const std::string& out) {
  // Time series.
  for (const auto& r : runs) {
    const std::string path = out + "/racing_" + r.controller + "_" + fmt(r.target_speed, 0) + ".csv";
    std::ofstream f(path);
    if (!f) throw std::runtime_error("cannot write '" + path + "'");
    f << "t,px,py,yaw,roll,vx,vy,yaw_rate,steering,throttle,free_energy_real,free_energy_nominal,candidate,nominal_reset,crash,lap,solve_ms\n";
    f << std::setprecision(7);
    for (const auto& s : r.samples) {
      f << s.t;
      for (int i = 0; i < 7; ++i) f << ',' << s.x(i);
      f << ',' << s.u(0) << ',' << s.u(1) << ',' << s.f_real << ',' << s.f_nominal << ',' << s.candidate << ','
        << int(s.nominal_reset) << ',' << int(s.crashed) << ',' << s.lap << ',' << s.solve_ms << '\n';
    }
  }
  {
    std::ofstream f(out + "/racing_laps.csv");
    f << "controller,target_speed,lap,warmup,start_time,lap_time,distance,mean_speed,speed_std,top_speed,max_slip,crashes\n";
    for (const auto& r : runs)
      for (const auto& l : r.laps)
        f << r.controller << ',' << r.target_speed << ',' << l.index << ',' << int(l.index <= o.warmup_laps) << ',' << l.start_time
          << ',' << l.time << ',' << l.distance << ',' << l.mean_speed << ',' << l.speed_std << ',' << l.top_speed << ','
          << l.max_slip << ',' << l.crashes << '\n';
  }
  std::ofstream csv(out + "/racing_summary.csv");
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

  std::ofstream md(out + "/racing_report.md");
  md << "# AutoRally-style racing (the paper's Table I in simulation)\n\n";
  md << "Plant: dynamic single-track car with Pacejka tyres and roll (`systems/autorally_plant.hpp`), 50 Hz. "
     << "Controller model: " << model_note << ". Track: " << fmt(track.length(), 1) << " m centre line, "
     << fmt(2 * track.half_width(), 1) << " m wide. Cost: " << o.cost << " (slip limit " << o.slip_limit << " rad). "
     << "Disturbances: " << (o.disturbances ? std::to_string(o.friction_patches) + " friction patches (friction x 0.55-0.75), lateral pushes of 4-8 m/s^2 for 0.3 s at " + fmt(o.push_rate, 3) + "/s" : std::string("none"))
     << ". Tube-MPPI and RMPPI use LQR (iLQG-style) tracking gains along the nominal trajectory.\n\n";
  md << "Settings: " << o.samples << " samples, horizon " << o.horizon << " steps (" << fmt(o.horizon * 0.02, 2) << " s), lambda "
     << o.lambda << ", noise std (steering, throttle) = (" << o.steer_std << ", " << o.throttle_std << "), alpha " << o.alpha
     << ", RMPPI " << o.candidates << " candidates x " << o.candidate_samples << " samples, " << o.threads << " threads, seed "
     << o.seed << ". Rolling start at the target speed; " << o.warmup_laps << " warm-up lap(s) excluded from the table; "
     << "crash = leaving the track, |roll| > 1.57 rad, or stranded (< 1 m/s for 2 s, or > 120 deg off the driving direction for 1 s); "
     << "the car is then put back on the centre line at 2 m/s.\n\n";
  md << table.str() << "\n";
  md << "Mean speed and its std are over all timed samples (as in the paper); lap time and distance stds are over laps.\n\n";
  for (const auto& p : pngs) md << "![" << p << "](" << p << ")\n\n";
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
  // Sampler settings (samples, horizon, lambda, alpha, candidates, ...) are validated by rmppi.
}

}  // namespace

notebooks::ProgramSummary run_racing(const RacingSettings& o, const std::filesystem::path& out_dir) {
  validate(o);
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
      runs = run_all(net.cast<float>(), plant, track, map, dist, o);
    } else {
      const Vec<double, 4> scale = target_scale(holdout, plant.dt);
      model_note = "analytic mismatched single-track model (linear saturated tyres); normalised held-out one-step error " +
                   fmt(one_step_error(analytic, holdout, plant.dt, scale), 3);
      std::cout << "  model: " << model_note << "\n";
      runs = run_all(autorally_mismatched_model<float>(), plant, track, map, dist, o);
    }
    write_outputs(runs, track, o, model_note, out);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    std::cout << "ccmkit_racing: done in " << fmt(wall, 1) << " s; report " << out << "/racing_report.md\n";
    std::ofstream(out + "/racing_report.md", std::ios::app) << "Wall time of the whole program: " << fmt(wall, 1) << " s.\n";
  notebooks::ProgramSummary summary;
  summary.name = "racing";
  summary.report = out_dir / "racing_report.md";
  for (const auto& r : runs) {
    const TableRow row = table_row(r, o.warmup_laps);
    summary.headlines.push_back(label(r.controller) + " at " + fmt(r.target_speed, 0) + " m/s: " + std::to_string(row.timed) +
                                " timed laps, mean lap " + fmt(row.lap_mean) + " s, fastest " + fmt(row.fastest) + " s, " +
                                std::to_string(r.crashes) + " crashes");
    summary.ok = summary.ok && r.finished;
  }
  return summary;
}

}  // namespace ccmkit::racing
