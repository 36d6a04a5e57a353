// ccmkit_free_energy_bound: RMPPI free-energy growth vs the Lemma 3 bound, CCM vs iLQG (see the
// header). --backend auto (default) runs RMPPI on the GPU when the build has CUDA and a device is
// present, else on the CPU; the sampler sizes left unset take the chosen back end's default (shown
// as [CPU x, GPU y] in --help). The seeds run as a campaign (docs/campaigns.md): --seeds N or
// --seed-range a:b, over the ranks of mpirun, --shard i/n and --merge, --resume, -q.
#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>
#include <string>

#include "ccmkit/systems/interrupt.hpp"
#include "campaign_options.hpp"
#include "free_energy_bound/free_energy_bound.hpp"
#include "process_communicator.hpp"

int main(int argc, char** argv) {
  // Ctrl-C / SIGTERM: the run stops at its next poll and exits 130; the finished seeds' records stay
  // (records are appended atomically), so --resume continues the campaign.
  ccmkit::install_signal_interrupt();
  std::unique_ptr<ccmkit::notebooks::campaign::ProcessRun> run;
  try {
    run = std::make_unique<ccmkit::notebooks::campaign::ProcessRun>(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_free_energy_bound: " << e.what() << "\n";
    return 2;
  }
  ccmkit::notebooks::FreeEnergyBoundSettings s;
  std::string out = "out/free_energy_bound";
  CLI::App app{"RMPPI free-energy growth against the Lemma 3 bound, CCM vs iLQG feedback"};
  app.add_option("--out", out, "output folder")->capture_default_str();
  app.add_option("--steps", s.steps, "closed-loop steps per case")->capture_default_str();
  app.add_option("--backend", s.backend, "auto (GPU when available, else CPU), cpu or gpu")->capture_default_str()
      ->check(CLI::IsMember({"auto", "cpu", "gpu"}));
  app.add_option("--executor", s.executor, "CPU back end: simd (batched SIMD executor, float) or scalar (reference, double)")
      ->capture_default_str()
      ->check(CLI::IsMember({"simd", "scalar"}));
  // Sizes left unset take the chosen back end's default.
  const auto& cpu = ccmkit::notebooks::kFreeEnergyBoundCpuDefaults;
  const auto& gpu = ccmkit::notebooks::kFreeEnergyBoundGpuDefaults;
  auto per_backend = [](int c, int g) { return " [CPU " + std::to_string(c) + ", GPU " + std::to_string(g) + "]"; };
  int samples = 0, horizon = 0, candidate_samples = 0;
  auto* samples_opt = app.add_option("--samples", samples, "rollouts per iteration" + per_backend(cpu.samples, gpu.samples));
  auto* horizon_opt = app.add_option("--horizon", horizon, "rollout horizon" + per_backend(cpu.horizon, gpu.horizon));
  auto* candidate_opt = app.add_option("--candidate-samples", candidate_samples,
                                       "samples per candidate" + per_backend(cpu.candidate_samples, gpu.candidate_samples));
  app.add_option("--metric", s.manchester_metric, "Manchester-3 metric file (default: the committed one)");
  app.add_option("--di-metric", s.double_integrator_metric, "double-integrator metric file (default: the committed one)");
  app.add_option("--threads", s.threads, "worker threads (CPU back end)")->capture_default_str();
  app.add_option("--seed", s.seed, "base seed: seed index i runs with the seed value seed + i")->capture_default_str();
  // --seeds N (indices 0 .. N-1; the recorded study uses 20) or --seed-range a:b, and the campaign flags.
  ccmkit::notebooks::campaign::CampaignOptions campaign_options(app, s.seeds, s.first_seed);
  CLI11_PARSE(app, argc, argv);
  if (samples_opt->count()) s.samples = samples;
  if (horizon_opt->count()) s.horizon = horizon;
  if (candidate_opt->count()) s.candidate_samples = candidate_samples;
  try {
    campaign_options.apply(s.seeds, s.first_seed, s.run);
    s.run.comm = &run->communicator();
    const auto summary = campaign_options.report_only().empty()
                             ? ccmkit::notebooks::run_free_energy_bound(s, out)
                             : ccmkit::notebooks::render_free_energy_bound_report(campaign_options.report_only());
    for (const auto& line : summary.headlines) std::cout << line << "\n";
    if (summary.report.extension() == ".md") std::cout << "report: " << summary.report.string() << "\n";
    return summary.ok ? 0 : 1;
  } catch (const ccmkit::Interrupted& e) {
    std::cerr << "ccmkit_free_energy_bound: " << e.what() << " (signal); the finished seeds' records are kept: rerun with --resume\n";
    run->abort(ccmkit::kExitInterrupted);
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_free_energy_bound: " << e.what() << "\n";
    run->abort(2);
  }
}
