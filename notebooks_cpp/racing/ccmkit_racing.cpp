// ccmkit_racing: the paper's Table I in simulation (issue 7).
//
// MPPI, Tube-MPPI and RMPPI (both with the iLQG-style LQR tracking feedback of lqr_feedback.hpp)
// race an AutoRally-like plant (autorally_plant.hpp: Pacejka tyres, roll) around a generated
// ~175 m track, planning with a deliberately mismatched model: a 6-32-32-4 tanh network trained
// here on logged plant data (or the simpler analytic model, --model analytic). Friction patches
// and lateral pushes (seeded) disturb the plant only. For every controller and target speed the
// program runs a campaign over seeds (notebooks_cpp/common/campaign.hpp: --seeds, --seed-range,
// --shard, --merge, --resume, MPI ranks): each seed draws its own disturbances and sampling noise,
// the same for every controller, and every controller drives warm-up + timed laps at every speed.
// It writes
//   <out>/campaign/*.records          one line per finished seed (resumable, mergeable)
//   <out>/racing_runs.csv             every run of every seed (failed, laps, crashes, lap time)
//   <out>/racing_table.csv            Table I with intervals (Wilson, bootstrap)
//   <out>/racing_comparisons.csv      paired comparisons (exact McNemar, paired bootstrap)
//   <out>/racing_report.md            the markdown report (every number from settings and records)
//   <out>/racing_<ctrl>_<speed>.csv   the first seed's time series (state, control, free energies, ...)
//   <out>/racing_track_<speed>.png    the track with the first seed's driven lines
//   <out>/racing_free_energy_<ctrl>_<speed>.png   F_MC at the real and nominal states (first seed)
// --report-only DIR re-renders DIR's report from its records (same settings flags as the run).
// Crash (counted, then the car is put back on the centre line at 2 m/s): the plant leaves the
// track (cost map >= 1, i.e. beyond the boundary), |roll| > 1.57 rad, or the car is stranded
// (slower than 1 m/s for 2 s, or pointing more than 120 degrees away from the driving direction
// for 1 s: after a spin the short-horizon controllers cannot find the three-point turn, and a
// marshal would reset the car).
// Back ends (--backend): auto (default) races on the GPU (rmppi::cuda controllers, race_gpu.cu)
// when the build has CUDA and a device is present at run time, else on the CPU; cpu or gpu force
// one (gpu fails when no GPU can be used). The CPU executor (--executor) is the batched SIMD one
// when the build has xsimd. The sampler sizes default per back end: CPU "fewer samples" (see
// race.hpp), GPU the paper's settings (2048 samples, 2 s horizon); --samples etc. override either.

#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>

#include "campaign_options.hpp"
#include "ccmkit/systems/interrupt.hpp"
#include "ccmkit/racing/race.hpp"
#include "process_communicator.hpp"

int main(int argc, char** argv) {
  ccmkit::install_signal_interrupt();  // Ctrl-C: stops at the next poll, exit 130; finished seeds stay (--resume)
  std::unique_ptr<ccmkit::notebooks::campaign::ProcessRun> run;
  try {
    run = std::make_unique<ccmkit::notebooks::campaign::ProcessRun>(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_racing: " << e.what() << "\n";
    return 2;
  }
  ccmkit::racing::RacingSettings o;
  std::string out = "out/racing", report_only;
  CLI::App app{"ccmkit_racing: MPPI, Tube-MPPI and RMPPI race an AutoRally-like car (the paper's Table I)"};
  app.add_option("--out", out, "output directory")->capture_default_str();
  ccmkit::notebooks::campaign::CampaignOptions campaign_options(app, o.seeds, o.first_seed);
  app.add_option("--report-only", report_only, "re-render the report of the campaign in this directory (no racing)");
  app.add_option("--seed-threads", o.seed_threads, "seeds raced in parallel (CPU)")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--executor", o.executor, "CPU executor: auto (simd when built), simd or scalar")->capture_default_str()
      ->check(CLI::IsMember({"auto", "simd", "scalar"}));
  app.add_option("--traces", o.traces, "time series and plots of the first seed")->capture_default_str();
  app.add_option("--laps", o.laps, "timed laps per run (per seed)")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--warmup-laps", o.warmup_laps, "laps excluded from the table (the start is rolling)")->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--speeds", o.speeds, "target speeds [m/s]")->capture_default_str()->delimiter(',');
  app.add_option("--controllers", o.controllers, "controllers to race (mppi,tube,rmppi)")->capture_default_str()->delimiter(',')
      ->check(CLI::IsMember({"mppi", "tube", "rmppi"}));
  app.add_option("--model", o.model, "controller model: neural or analytic")->capture_default_str()->check(CLI::IsMember({"neural", "analytic"}));
  app.add_option("--cost", o.cost, "robust or standard AutoRally cost")->capture_default_str()->check(CLI::IsMember({"robust", "standard"}));
  app.add_option("--backend", o.backend, "auto (GPU when available, else CPU), cpu or gpu")->capture_default_str()
      ->check(CLI::IsMember({"auto", "cpu", "gpu"}));
  // Sizes left unset take the chosen back end's default (CPU / GPU in the help text).
  const auto& cpu = ccmkit::racing::kCpuSamplerDefaults;
  const auto& gpu = ccmkit::racing::kGpuSamplerDefaults;
  auto per_backend = [](auto c, auto g) { return "[CPU " + std::to_string(c) + ", GPU " + std::to_string(g) + "]"; };
  int samples = 0, horizon = 0, candidate_samples = 0;
  double alpha = 0;
  auto* samples_opt = app.add_option("--samples", samples, "rollouts per iteration " + per_backend(cpu.samples, gpu.samples))
                          ->check(CLI::PositiveNumber);
  auto* horizon_opt = app.add_option("--horizon", horizon, "horizon in 0.02 s steps " + per_backend(cpu.horizon, gpu.horizon))
                          ->check(CLI::Range(2, 1000));
  app.add_option("--candidates", o.candidates, "RMPPI candidates (odd)")->capture_default_str();
  auto* candidate_opt = app.add_option("--candidate-samples", candidate_samples,
                                       "RMPPI samples per candidate " + per_backend(cpu.candidate_samples, gpu.candidate_samples))
                            ->check(CLI::PositiveNumber);
  app.add_option("--lambda", o.lambda, "temperature")->capture_default_str()->check(CLI::PositiveNumber);
  auto* alpha_opt = app.add_option("--alpha", alpha, "free-energy threshold (Tube-MPPI, RMPPI) " +
                                                         per_backend(int(cpu.alpha), int(gpu.alpha)))
                        ->check(CLI::PositiveNumber);
  app.add_option("--steer-std", o.steer_std, "steering noise std")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--throttle-std", o.throttle_std, "throttle noise std")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--slip-limit", o.slip_limit, "slip-angle limit of the cost [rad]")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--threads", o.threads, "CPU threads of each controller (CPU back end)")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--seed", o.seed, "base seed (training data; disturbances and noise of every campaign seed)")->capture_default_str();
  app.add_option("--disturbances", o.disturbances, "friction patches and lateral pushes on/off")->capture_default_str();
  app.add_option("--push-rate", o.push_rate, "lateral pushes per second")->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--friction-patches", o.friction_patches, "number of friction patches")->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--train-seconds", o.train_seconds, "seconds of logged plant driving to train on")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--epochs", o.epochs, "training epochs")->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--network", o.network, "load this network (JSON) instead of training")->check(CLI::ExistingFile);
  app.add_option("--max-time-factor", o.max_time_factor, "give up a run after this many times the ideal race time")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--plots", o.plots, "render PNGs with gnuplot")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  if (samples_opt->count()) o.samples = samples;
  if (horizon_opt->count()) o.horizon = horizon;
  if (candidate_opt->count()) o.candidate_samples = candidate_samples;
  if (alpha_opt->count()) o.alpha = alpha;

  try {
    campaign_options.apply(o.seeds, o.first_seed, o.run);
    o.run.comm = &run->communicator();
    if (!report_only.empty()) {
      o.report_only = true;
      out = report_only;
    }
    const auto summary = ccmkit::racing::run_racing(o, out);
    for (const auto& h : summary.headlines) std::cout << "  " << h << "\n";
    return summary.ok ? 0 : 1;
  } catch (const ccmkit::Interrupted& e) {
    std::cerr << "ccmkit_racing: " << e.what() << " (signal); the finished seeds' records are kept: rerun with --resume\n";
    run->abort(ccmkit::kExitInterrupted);
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_racing: " << e.what() << "\n";
    run->abort(2);  // as the other notebooks_cpp programs (every rank ends)
  }
}
