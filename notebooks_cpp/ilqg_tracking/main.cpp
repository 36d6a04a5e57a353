// ccmkit_ilqg_tracking: the iLQG tracking demonstration on its own (see ilqg_tracking.hpp).
#include <CLI/CLI.hpp>
#include <iostream>

#include "ilqg_tracking/ilqg_tracking.hpp"

int main(int argc, char** argv) {
  ccmkit::notebooks::IlqgTrackingSettings s;
  std::string out = "out/ilqg_tracking";
  CLI::App app{"iLQG tracking demonstration on PVTOL"};
  app.add_option("--out", out, "output folder")->capture_default_str();
  app.add_option("--dt", s.dt, "time step [s]")->capture_default_str();
  app.add_option("--horizon", s.horizon, "steps of the manoeuvre")->capture_default_str();
  app.add_option("--trials", s.trials, "closed-loop runs")->capture_default_str();
  app.add_option("--offset", s.initial_offset, "max initial offset per coordinate")->capture_default_str();
  app.add_option("--disturbance", s.disturbance_std, "velocity disturbance std per sqrt(s)")->capture_default_str();
  app.add_option("--seed", s.seed, "random seed")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    const auto summary = ccmkit::notebooks::run_ilqg_tracking(s, out);
    for (const auto& line : summary.headlines) std::cout << line << "\n";
    std::cout << "report: " << summary.report.string() << "\n";
    return summary.ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_ilqg_tracking: " << e.what() << "\n";
    return 2;
  }
}
