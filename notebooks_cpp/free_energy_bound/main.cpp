// ccmkit_free_energy_bound: RMPPI free-energy growth vs the Lemma 3 bound, CCM vs iLQG (see the header).
#include <CLI/CLI.hpp>
#include <iostream>

#include "free_energy_bound/free_energy_bound.hpp"

int main(int argc, char** argv) {
  ccmkit::notebooks::FreeEnergyBoundSettings s;
  std::string out = "out/free_energy_bound";
  CLI::App app{"RMPPI free-energy growth against the Lemma 3 bound, CCM vs iLQG feedback"};
  app.add_option("--out", out, "output folder")->capture_default_str();
  app.add_option("--steps", s.steps, "closed-loop steps per case")->capture_default_str();
  app.add_option("--samples", s.samples, "rollouts per iteration")->capture_default_str();
  app.add_option("--horizon", s.horizon, "rollout horizon")->capture_default_str();
  app.add_option("--candidate-samples", s.candidate_samples, "samples per candidate")->capture_default_str();
  app.add_option("--metric", s.manchester_metric, "Manchester-3 metric file (default: the committed one)");
  app.add_option("--di-metric", s.double_integrator_metric, "double-integrator metric file (default: the committed one)");
  app.add_option("--threads", s.threads, "worker threads")->capture_default_str();
  app.add_option("--seed", s.seed, "seed")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    const auto summary = ccmkit::notebooks::run_free_energy_bound(s, out);
    for (const auto& line : summary.headlines) std::cout << line << "\n";
    std::cout << "report: " << summary.report.string() << "\n";
    return summary.ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_free_energy_bound: " << e.what() << "\n";
    return 2;
  }
}
