#pragma once
// iLQG tracking demonstration on PVTOL: iLQG plans a nominal manoeuvre from an offset to hover; the
// time-varying tracking gains then hold a disturbed closed loop on it, compared with open loop.

#include <filesystem>
#include <string>
#include <vector>

#include "program_summary.hpp"

namespace ccmkit::notebooks {

struct IlqgTrackingSettings {
  double dt = 0.02;              // [s], RK4
  int horizon = 150;             // steps of the manoeuvre (3 s)
  int trials = 50;               // disturbed closed-loop runs from random initial offsets
  double initial_offset = 0.2;   // max |x(0) - x*(0)| per coordinate (m, rad, m/s, rad/s)
  double disturbance_std = 0.2;  // std of the additive velocity disturbance per second (sqrt(dt) scaled)
  unsigned seed = 1;
};

/// Runs the demonstration and writes CSV, PNG and report.md into out_dir. Throws on bad settings.
ProgramSummary run_ilqg_tracking(const IlqgTrackingSettings& settings, const std::filesystem::path& out_dir);

}  // namespace ccmkit::notebooks
