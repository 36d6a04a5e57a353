// ccmkit_controller_comparison: MPPI vs Tube-MPPI vs RMPPI (iLQG and CCM feedback) on the circle task
// and on Manchester-3 regulation (see the header). --backend auto (default) runs the controllers on
// the GPU when the build has CUDA and a device is present, else on the CPU; the sampler sizes left
// unset take the chosen back end's default (shown as [CPU x, GPU y] in --help).
#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "ccmkit/systems/interrupt.hpp"
#include "campaign_options.hpp"
#include "controller_comparison/controller_comparison.hpp"
#include "process_communicator.hpp"

namespace {

namespace nb = ccmkit::notebooks;

std::string per_backend(int cpu, int gpu) { return " [CPU " + std::to_string(cpu) + ", GPU " + std::to_string(gpu) + "]"; }

// A sampler size whose default depends on the back end: set in the settings only when given.
struct SizeOption {
  int value = 0;
  CLI::Option* option = nullptr;
  void add(CLI::App& app, const std::string& name, const std::string& help, int cpu, int gpu) {
    option = app.add_option(name, value, help + per_backend(cpu, gpu));
  }
  void apply(std::optional<int>& target) const {
    if (option->count()) target = value;
  }
};
struct Sizes {
  SizeOption samples, horizon, candidate_samples, m3_samples, m3_horizon, m3_candidate_samples;
  void apply(nb::ControllerComparisonSettings& s) const {
    samples.apply(s.samples), horizon.apply(s.horizon), candidate_samples.apply(s.candidate_samples);
    m3_samples.apply(s.m3_samples), m3_horizon.apply(s.m3_horizon), m3_candidate_samples.apply(s.m3_candidate_samples);
  }
};

// The circle task's flags (the original flags keep their names).
void add_circle_options(CLI::App& app, nb::ControllerComparisonSettings& s, bool& no_di, Sizes& z) {
  const auto& cpu = nb::kComparisonCpuDefaults;
  const auto& gpu = nb::kComparisonGpuDefaults;
  app.add_flag("--no-double-integrator", no_di, "skip the circle task");
  app.add_option("--circle-settings", s.circle_settings, "circle: the settings run (standard, robust, robust_harder)")
      ->delimiter(',')->capture_default_str();
  app.add_option("--steps", s.steps, "circle: control steps per run")->capture_default_str();
  z.samples.add(app, "--samples", "circle: rollouts per iteration", cpu.samples, gpu.samples);
  z.horizon.add(app, "--horizon", "circle: rollout horizon", cpu.horizon, gpu.horizon);
  z.candidate_samples.add(app, "--candidate-samples", "circle: RMPPI samples per candidate", cpu.candidate_samples,
                          gpu.candidate_samples);
  app.add_option("--noise-ratio", s.noise_ratio, "circle: true / assumed control-noise variance")->capture_default_str();
  app.add_option("--kick", s.kick_std, "circle: velocity kick std [m/s]")->capture_default_str();
  app.add_option("--kick-period", s.kick_period, "circle: steps between kicks (0: none)")->capture_default_str();
  app.add_option("--harder-noise-ratio", s.harder_noise_ratio, "circle, harder setting: noise ratio")->capture_default_str();
  app.add_option("--harder-kick", s.harder_kick_std, "circle, harder setting: kick std [m/s]")->capture_default_str();
  app.add_option("--di-metric", s.double_integrator_metric, "circle: CCM metric file (default: the committed one)");
}

void add_manchester_options(CLI::App& app, nb::ControllerComparisonSettings& s, bool& no_m3, Sizes& z) {
  const auto& cpu = nb::kComparisonCpuDefaults;
  const auto& gpu = nb::kComparisonGpuDefaults;
  app.add_flag("--no-manchester", no_m3, "skip Manchester-3 regulation");
  app.add_option("--m3-settings", s.m3_settings, "Manchester-3: the settings run (standard, harder)")
      ->delimiter(',')->capture_default_str();
  app.add_option("--m3-steps", s.m3_steps, "Manchester-3: control steps per run (dt 0.05 s)")->capture_default_str();
  z.m3_samples.add(app, "--m3-samples", "Manchester-3: rollouts per iteration", cpu.m3_samples, gpu.m3_samples);
  z.m3_horizon.add(app, "--m3-horizon", "Manchester-3: rollout horizon", cpu.m3_horizon, gpu.m3_horizon);
  z.m3_candidate_samples.add(app, "--m3-candidate-samples", "Manchester-3: RMPPI samples per candidate",
                             cpu.m3_candidate_samples, gpu.m3_candidate_samples);
  app.add_option("--m3-sigma", s.m3_sigma, "Manchester-3: control-noise variance the controllers assume")->capture_default_str();
  app.add_option("--m3-initial-box", s.m3_initial_box, "Manchester-3: initial states uniform in [-box, box]^3")->capture_default_str();
  app.add_option("--m3-goal-radius", s.m3_goal_radius, "Manchester-3: regulated when mean |x| over the last second <= this")
      ->capture_default_str();
  app.add_option("--m3-noise-ratio", s.m3_noise_ratio, "Manchester-3: true / assumed control-noise variance")->capture_default_str();
  app.add_option("--m3-kick", s.m3_kick_std, "Manchester-3: state kick std per coordinate")->capture_default_str();
  app.add_option("--m3-kick-period", s.m3_kick_period, "Manchester-3: steps between kicks (0: none)")->capture_default_str();
  app.add_option("--m3-harder-noise-ratio", s.m3_harder_noise_ratio, "Manchester-3, harder setting: noise ratio")->capture_default_str();
  app.add_option("--m3-harder-kick", s.m3_harder_kick_std, "Manchester-3, harder setting: kick std")->capture_default_str();
  app.add_option("--m3-metric", s.manchester_metric, "Manchester-3: CCM metric file (default: the committed one)");
}

}  // namespace

int main(int argc, char** argv) {
  // Ctrl-C / SIGTERM: the run stops at its next poll and exits 130; the finished seeds' records stay
  // (records are appended atomically), so --resume continues the campaign.
  ccmkit::install_signal_interrupt();
  std::unique_ptr<nb::campaign::ProcessRun> run;
  try {
    run = std::make_unique<nb::campaign::ProcessRun>(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_controller_comparison: " << e.what() << "\n";
    return 2;
  }
  nb::ControllerComparisonSettings s;
  std::string out = "out/controller_comparison";
  bool no_di = false, no_m3 = false;
  CLI::App app{"MPPI vs Tube-MPPI vs RMPPI (iLQG and CCM feedback): double-integrator circle task and Manchester-3 regulation"};
  app.add_option("--out", out, "output folder")->capture_default_str();
  nb::campaign::CampaignOptions campaign_options(app, s.seeds, s.first_seed);
  app.add_option("--threads", s.threads, "seeds run in parallel (host threads, one controller each)")->capture_default_str();
  app.add_option("--seed", s.seed, "base seed")->capture_default_str();
  app.add_option("--backend", s.backend, "auto (GPU when available, else CPU), cpu or gpu")->capture_default_str()
      ->check(CLI::IsMember({"auto", "cpu", "gpu"}));
  app.add_option("--executor", s.executor, "CPU back end: simd (batched SIMD executor, float) or scalar (reference, double)")
      ->capture_default_str()
      ->check(CLI::IsMember({"simd", "scalar"}));
  Sizes sizes;  // left unset, the chosen back end's default
  add_circle_options(app, s, no_di, sizes);
  add_manchester_options(app, s, no_m3, sizes);
  CLI11_PARSE(app, argc, argv);
  sizes.apply(s);
  s.double_integrator = !no_di;
  s.manchester = !no_m3;
  try {
    campaign_options.apply(s.seeds, s.first_seed, s.run);
    s.run.comm = &run->communicator();
    const auto summary = campaign_options.report_only().empty()
                             ? nb::run_controller_comparison(s, out)
                             : nb::render_controller_comparison_report(campaign_options.report_only());
    for (const auto& line : summary.headlines) std::cout << line << "\n";
    if (summary.report.extension() == ".md") std::cout << "report: " << summary.report.string() << "\n";
    return summary.ok ? 0 : 1;
  } catch (const ccmkit::Interrupted& e) {
    std::cerr << "ccmkit_controller_comparison: " << e.what() << " (signal); the finished seeds' records are kept: rerun with --resume\n";
    run->abort(ccmkit::kExitInterrupted);
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_controller_comparison: " << e.what() << "\n";
    run->abort(2);
  }
}
