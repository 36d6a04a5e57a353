#pragma once
// The racing benchmark as a library function (the notebooks convention: run_<name>(settings, out)
// plus a thin command-line main, so the main job can run it with its embedded defaults).
// See ccmkit_racing.cpp / race.cpp for what it does and writes.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "program_summary.hpp"

namespace ccmkit::racing {

/// Settings of the race (defaults = the CPU default, "fewer samples"; it finishes in under 10
/// minutes on the 2-core development machine).
struct RacingSettings {
  int laps = 15;                    // timed laps per run
  int warmup_laps = 0;              // laps not counted in the table (the start is rolling)
  std::vector<double> speeds{7.0, 9.0};
  std::vector<std::string> controllers{"mppi", "tube", "rmppi"};
  std::string model = "neural";     // neural | analytic
  std::string cost = "robust";      // robust | standard
  int samples = 64;                 // CPU default ("fewer samples"; the paper used ~2000 on a GPU)
  int horizon = 40;                 // steps of 0.02 s
  int candidates = 9;
  int candidate_samples = 8;
  double lambda = 8.0;
  double alpha = 12000.0;           // above the nominal free energy at 9 m/s (~7500 with T = 40)
  double steer_std = 0.275, throttle_std = 0.3;
  double slip_limit = 0.5;
  int threads = 2;
  std::uint64_t seed = 1;
  bool disturbances = true;
  double push_rate = 0.15;          // per second
  int friction_patches = 4;
  double train_seconds = 300.0;
  int epochs = 30;
  std::string network;              // load this network instead of training (written to <out>/network.json)
  double max_time_factor = 4.0;     // give up a run after factor * (laps + warmup) * L / v seconds
  bool plots = true;                // render the PNGs with gnuplot
};

/// Validates the settings (std::invalid_argument naming the bad value), trains or loads the
/// network, races every controller at every target speed and writes CSV, PNG and
/// racing_report.md into out_dir. Headlines: one line per run.
notebooks::ProgramSummary run_racing(const RacingSettings& settings, const std::filesystem::path& out_dir);

}  // namespace ccmkit::racing
