// The race behind ccmkit_racing (see the header comment of ccmkit_racing.cpp) as a campaign:
// specification (RacingSettings, validated here) -> per-seed runs (race_seed: every controller at
// every speed with the seed's disturbances and noise) -> records (race_records.hpp, one line per
// seed in <out>/campaign) -> table and report (race_report.cpp).
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "backend.hpp"
#include "campaign.hpp"
#include "ccmkit/racing/race.hpp"
#include "ccmkit/racing/training.hpp"
#include "ccmkit/rmppi/controllers.hpp"
#include "race_loop.hpp"
#include "race_records.hpp"

namespace ccmkit::racing {
namespace {

namespace fs = std::filesystem;
namespace campaign = notebooks::campaign;
using detail::fmt;
using detail::Plant;
using detail::Racer;
using detail::RaceEnv;
using detail::RunResult;

/// The CPU Racer with the scalar executor: rmppi::Mppi / TubeMppi / Rmppi with LqrTrackingProvider.
template <class Model>
Racer scalar_racer(const Model& model, const CostMap& map) {
  using S = typename Model::Scalar;
  using Cost = AutorallyCost<S>;
  using Prov = LqrTrackingProvider<Model>;
  return [model, &map](const std::string& c, double v, const RaceEnv& env) {
    return detail::race_case(map.view<S>(), env, c, v,
                             [&](const std::string& name, double speed, const Cost& cost, const rmppi::Settings<S, 2>& st,
                                 const LqrWeights<7, 2>& w) {
                               if (name == "mppi") {
                                 rmppi::Mppi<Model, Cost> ctrl(model, cost, st);
                                 return detail::race(ctrl, name, speed, env);
                               }
                               if (name == "tube") {
                                 rmppi::TubeMppi<Model, Cost, Prov> ctrl(model, cost, st, Prov(model, w));
                                 return detail::race(ctrl, name, speed, env);
                               }
                               rmppi::Rmppi<Model, Cost, Prov> ctrl(model, cost, st, Prov(model, w));
                               return detail::race(ctrl, name, speed, env);
                             });
  };
}

void validate(const RacingSettings& o) {
  auto fail = [](const std::string& what) { throw std::invalid_argument("run_racing: " + what); };
  if (o.seeds < 1) fail("seeds = " + std::to_string(o.seeds) + ", expected >= 1");
  if (o.first_seed < 0) fail("first_seed = " + std::to_string(o.first_seed) + ", expected >= 0");
  if (o.seed_threads < 1) fail("seed_threads = " + std::to_string(o.seed_threads) + ", expected >= 1");
  if (o.threads < 1) fail("threads = " + std::to_string(o.threads) + ", expected >= 1");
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
  if (o.executor != "auto" && o.executor != "simd" && o.executor != "scalar")
    fail("executor '" + o.executor + "', expected auto, simd or scalar");
  if (o.executor == "simd" && !racing_simd_available()) fail("executor 'simd' asked for, but this build has no xsimd");
  // Sampler settings (samples, horizon, lambda, alpha, candidates, ...) are validated by rmppi.
}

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

/// splitmix64: independent streams (disturbances, noise) of base seed and seed index.
std::uint64_t mix_seed(std::uint64_t base, long long index, std::uint64_t stream) {
  std::uint64_t z = base * 0x9E3779B97F4A7C15ull + static_cast<std::uint64_t>(index) * 0xBF58476D1CE4E5B9ull + stream;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// FNV-1a of a text (the network file in the fingerprint: the same on every platform).
std::uint64_t text_hash(const std::string& text) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char ch : text) h = (h ^ ch) * 1099511628211ull;
  return h;
}
std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("run_racing: cannot read " + file.string());
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// The controller model: trained here (saved to <out>/network.json), loaded, or the analytic one.
struct ControllerModel {
  std::variant<NeuralCarModel<float>, AutorallyPlant<float>> model;
  std::string note;         // for the report
  std::string fingerprint;  // what identifies it in the campaign's fingerprint
};

NeuralCarModel<double> obtain_network(const RacingSettings& o, const Plant& plant, const Track& track,
                                      const std::vector<Transition>& holdout, const fs::path& out, std::string& note) {
  std::string file = o.network;
  if (file.empty() && o.report_only) file = (out / "network.json").string();  // the campaign's own
  if (!file.empty()) {
    note = "6-32-32-4 tanh network loaded from " + file;
    return load_network(file);
  }
  DataCollectionSettings dc;
  dc.duration = o.train_seconds;
  dc.seed = o.seed + 1;
  TrainingSettings ts;
  ts.epochs = o.epochs;
  ts.seed = o.seed + 3;
  TrainingReport rep;
  NeuralCarModel<double> net = train_network(collect_plant_data(plant, track, dc), holdout, plant.dt, ts, &rep);
  note = "6-32-32-4 tanh network trained here (Adam, " + std::to_string(o.epochs) + " epochs) on " + fmt(o.train_seconds, 0) +
         " s of logged plant driving";
  return net;
}

ControllerModel prepare_model(const RacingSettings& o, const Plant& plant, const Track& track, const fs::path& out) {
  // Held-out data (an independent drive) to report the model mismatch of both controller models.
  DataCollectionSettings dc;
  dc.duration = 60.0;
  dc.seed = o.seed + 2;
  const auto holdout = collect_plant_data(plant, track, dc);
  const Vec<double, 4> scale = target_scale(holdout, plant.dt);
  const AutorallyPlant<double> analytic = autorally_mismatched_model<double>();
  const double e_an = one_step_error(analytic, holdout, plant.dt, scale);
  ControllerModel m;
  if (o.model == "analytic") {
    m.model = autorally_mismatched_model<float>();
    m.note = "analytic mismatched single-track model (linear saturated tyres); normalised held-out one-step error " + fmt(e_an, 3);
    m.fingerprint = "analytic";
    return m;
  }
  NeuralCarModel<double> net = obtain_network(o, plant, track, holdout, out, m.note);
  const fs::path saved = out / "network.json";
  if (!o.report_only) save_network(net, saved.string());
  m.model = net.cast<float>();
  m.fingerprint = "network " + std::to_string(text_hash(read_text(saved)));
  m.note += "; normalised held-out one-step error " + fmt(one_step_error(net, holdout, plant.dt, scale), 3) +
            " (analytic model: " + fmt(e_an, 3) + ", predicting the mean: 1)";
  return m;
}

/// Every setting that changes a seed's record (not the seed range, threads or processes).
std::string fingerprint(const RacingSettings& o, const SamplerSizes& z, const std::string& backend, const std::string& model) {
  std::ostringstream fp;
  fp << "racing v2 backend " << backend << " model " << model << " cost " << o.cost << " sizes " << z.samples << " " << z.horizon
     << " " << z.candidate_samples << " " << campaign::exact(z.alpha) << " candidates " << o.candidates << " lambda "
     << campaign::exact(o.lambda) << " noise " << campaign::exact(o.steer_std) << " " << campaign::exact(o.throttle_std)
     << " slip " << campaign::exact(o.slip_limit) << " seed " << o.seed << " disturbances " << o.disturbances << " "
     << campaign::exact(o.push_rate) << " " << o.friction_patches << " laps " << o.laps << " " << o.warmup_laps << " time "
     << campaign::exact(o.max_time_factor) << " speeds";
  for (double v : o.speeds) fp << " " << campaign::exact(v);
  fp << " controllers";
  for (const auto& c : o.controllers) fp << " " << c;
  return fp.str();
}

/// The back end that runs the races, and how the report names it.
struct BackEnd {
  bool gpu = false;
  std::string executor;  // "gpu", "simd" or "scalar"
  std::string note;      // for the report
};

BackEnd choose_back_end(const RacingSettings& o) {
  const notebooks::Backend backend = notebooks::choose_backend("run_racing", o.backend, racing_gpu_probe());
  BackEnd b;
  b.gpu = backend.gpu;
  if (b.gpu) {
    b.executor = "gpu";
    b.note = "GPU, " + backend.device +
             " (rmppi::cuda::GpuMppi / GpuTubeMppi / GpuRmppi in float, CUDA graphs; LQR gains recomputed on the device)";
    return b;
  }
  if (o.backend != "cpu" && !o.report_only) std::cout << "ccmkit_racing: " << backend.reason << "; racing on the CPU\n";
  b.executor = o.executor == "auto" ? (racing_simd_available() ? "simd" : "scalar") : o.executor;
  b.note = "CPU, " + std::to_string(o.seed_threads) + " seed(s) in parallel x " + std::to_string(o.threads) +
           " thread(s) per controller (rmppi::" +
           (b.executor == "simd" ? std::string("BatchedMppi / BatchedTubeMppi / BatchedRmppi, the batched SIMD executor")
                                 : std::string("Mppi / TubeMppi / Rmppi, the scalar executor")) +
           ", float)" + (o.backend == "cpu" ? std::string(", forced with backend = cpu") : std::string());
  return b;
}

Racer make_racer(const BackEnd& b, const ControllerModel& m, const CostMap& map) {
  return std::visit(
      [&](const auto& model) -> Racer {
#if defined(CCMKIT_RACING_CUDA)
        if (b.gpu) return detail::gpu_racer(model, map);
#endif
#if defined(CCMKIT_RACING_SIMD)
        if (b.executor == "simd") return detail::simd_racer(model, map);
#endif
        if (b.gpu || b.executor != "scalar") throw std::logic_error("run_racing: back end " + b.executor + " not in this build");
        return scalar_racer(model, map);
      },
      m.model);
}

/// What every seed's races share.
struct RaceWorld {
  Plant plant;
  Track track = Track::generate();
  CostMap map = CostMap::build(track);
};

/// One seed: every controller at every speed with the seed's disturbances and noise; the first
/// seed also writes its traces.
std::string race_seed(const RacingSettings& o, const SamplerSizes& z, const RaceWorld& w, const Racer& racer, long long index,
                      const fs::path& out) {
  const double horizon_time = o.max_time_factor * (o.laps + o.warmup_laps) * w.track.length() / 1.0;
  const Disturbances dist = Disturbances::generate(w.track, detail::disturbance_settings(o, index), horizon_time);
  const bool traces = o.traces && index == o.first_seed;
  RaceEnv env{w.plant, w.track, w.map, dist, o, z, mix_seed(o.seed, index, 2), traces};
  std::vector<detail::RunRecord> records;
  std::vector<RunResult> kept;
  for (const auto& c : detail::case_list(o)) {
    RunResult r = racer(c.controller, c.speed, env);
    records.push_back(detail::summarize_run(r, o.warmup_laps));
    if (traces) kept.push_back(std::move(r));
  }
  if (traces) detail::write_traces(kept, w.track, o, out);
  return detail::encode_seed(records);
}

notebooks::ProgramSummary shard_summary(const campaign::CampaignResult& result, const fs::path& out, double wall) {
  notebooks::ProgramSummary sum;
  sum.name = "racing";
  sum.report = out / "campaign";
  sum.headlines.push_back("racing: " + std::to_string(result.computed) + " seed(s) run, " + std::to_string(result.reused) +
                          " from records, in " + fmt(wall, 1) + " s; records in " + (out / "campaign").string());
  return sum;
}

/// Table, CSVs and report of the campaign's records; the summary for the main job.
notebooks::ProgramSummary publish(const RacingSettings& o, detail::ReportContext ctx, const campaign::CampaignResult& result,
                                  const fs::path& out) {
  const std::size_t n_cases = detail::case_list(o).size();
  std::vector<std::vector<detail::RunRecord>> records;
  for (const auto& rec : result.records) records.push_back(detail::decode_seed(rec.text, n_cases, rec.seed));
  const detail::RaceTable table = detail::tabulate(o, records, o.first_seed);
  detail::write_tables(o, table, records, out);
  for (const auto& png : detail::trace_pngs(o))
    if (fs::exists(out / png)) ctx.pngs.push_back(png);
  ctx.computed = result.computed;
  ctx.reused = result.reused;
  campaign::write_output(out / "racing_report.md", detail::render_report(o, ctx, table));
  notebooks::ProgramSummary summary;
  summary.name = "racing";
  summary.report = out / "racing_report.md";
  for (const auto& row : table.rows) {
    summary.headlines.push_back(detail::headline(row, ctx));
    summary.ok = summary.ok && row.unfinished == 0;
  }
  return summary;
}

}  // namespace

namespace detail {
DisturbanceSettings disturbance_settings(const RacingSettings& o, long long index) {
  DisturbanceSettings ds;
  ds.seed = mix_seed(o.seed, index, 1);
  ds.friction_patches = o.disturbances ? o.friction_patches : 0;
  ds.push_rate = o.disturbances ? o.push_rate : 0.0;
  ds.push_accel_min = 4.0;
  ds.push_accel_max = 8.0;
  return ds;
}
}  // namespace detail

SamplerSizes sampler_sizes(const RacingSettings& o, bool gpu) {
  SamplerSizes z = gpu ? kGpuSamplerDefaults : kCpuSamplerDefaults;
  if (o.samples) z.samples = *o.samples;
  if (o.horizon) z.horizon = *o.horizon;
  if (o.candidate_samples) z.candidate_samples = *o.candidate_samples;
  if (o.alpha) z.alpha = *o.alpha;
  return z;
}

bool racing_simd_available() {
#if defined(CCMKIT_RACING_SIMD)
  return detail::simd_layout_signature() == detail::layout_signature();
#else
  return false;
#endif
}

bool racing_gpu_available(std::string* why) {
  const notebooks::GpuProbe p = racing_gpu_probe();
  if (!p.available && why) *why = p.why;
  return p.available;
}

notebooks::ProgramSummary run_racing(const RacingSettings& settings, const std::filesystem::path& out) {
  validate(settings);
  RacingSettings o = settings;
  if (o.report_only) o.run.merge = true;
  const BackEnd back = choose_back_end(o);
  if (back.gpu) o.seed_threads = 1;  // one device: the seeds one after the other
  const SamplerSizes z = sampler_sizes(o, back.gpu);
  const auto t_start = std::chrono::steady_clock::now();
  fs::create_directories(out);
  const RaceWorld world;
  const ControllerModel model = prepare_model(o, world.plant, world.track, out);
  const bool talk = !o.run.quiet && !o.report_only;
  if (talk)
    std::cout << "ccmkit_racing: track " << fmt(world.track.length(), 1) << " m; back end " << back.note << "; " << z.samples
              << " samples, horizon " << z.horizon << ", RMPPI " << o.candidates << " x " << z.candidate_samples << ", alpha "
              << z.alpha << "\n  model: " << model.note << "\n";
  const Racer racer = o.run.merge ? Racer{} : make_racer(back, model, world.map);
  campaign::CampaignSettings camp;
  camp.seeds = {o.first_seed, o.first_seed + o.seeds};
  camp.threads = o.seed_threads;
  camp.control = o.run;
  const auto result = campaign::run_campaign(camp, out / "campaign", "racing", fingerprint(o, z, back.executor, model.fingerprint),
                                             [&](long long seed) { return race_seed(o, z, world, racer, seed, out); });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (!result.writes_outputs) return shard_summary(result, out, wall);
  detail::ReportContext ctx;
  ctx.backend_note = back.note;
  ctx.model_note = model.note;
  ctx.executor_note = back.executor;
  ctx.sizes = z;
  ctx.track_length = world.track.length();
  ctx.track_width = 2 * world.track.half_width();
  ctx.min_radius = world.track.min_radius();
  ctx.dt = world.plant.dt;
  ctx.wall_seconds = wall;
  return publish(o, ctx, result, out);
}

}  // namespace ccmkit::racing
