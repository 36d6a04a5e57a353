// ccmkit_controller_comparison: MPPI vs Tube-MPPI vs RMPPI on the circle task (see the header).
#include <CLI/CLI.hpp>
#include <iostream>

#include "controller_comparison/controller_comparison.hpp"

int main(int argc, char** argv) {
  ccmkit::notebooks::ControllerComparisonSettings s;
  std::string out = "out/controller_comparison";
  CLI::App app{"MPPI vs Tube-MPPI vs RMPPI on the double-integrator circle task"};
  app.add_option("--out", out, "output folder")->capture_default_str();
  app.add_option("--seeds", s.seeds, "runs per cell")->capture_default_str();
  app.add_option("--steps", s.steps, "control steps per run")->capture_default_str();
  app.add_option("--samples", s.samples, "rollouts per iteration")->capture_default_str();
  app.add_option("--horizon", s.horizon, "rollout horizon")->capture_default_str();
  app.add_option("--candidate-samples", s.candidate_samples, "RMPPI samples per candidate")->capture_default_str();
  app.add_option("--noise-ratio", s.noise_ratio, "true / assumed control-noise variance")->capture_default_str();
  app.add_option("--kick", s.kick_std, "velocity kick std [m/s]")->capture_default_str();
  app.add_option("--threads", s.threads, "worker threads")->capture_default_str();
  app.add_option("--seed", s.seed, "base seed")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    const auto summary = ccmkit::notebooks::run_controller_comparison(s, out);
    for (const auto& line : summary.headlines) std::cout << line << "\n";
    std::cout << "report: " << summary.report.string() << "\n";
    return summary.ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_controller_comparison: " << e.what() << "\n";
    return 2;
  }
}
