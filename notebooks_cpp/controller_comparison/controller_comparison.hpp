#pragma once
// MPPI vs Tube-MPPI vs RMPPI under disturbances on the double-integrator circle task (REFERENCE.md:
// track a circle of radius 2, fail when leaving the annulus [1.675, 2.325]; dt 0.02, horizon 50,
// 1024 rollouts), with the standard and the robust cost, plus a harder setting (larger true noise
// and kicks). Tube-MPPI and RMPPI use iLQG tracking gains recomputed along the nominal each step.
// Reports failure counts over seeds, mean speed, free-energy spikes and RMPPI's histogram of chosen
// nominal candidates (the paper's Fig. 2 observation: candidates 0-3 are never chosen).

#include <filesystem>

#include "program_summary.hpp"

namespace ccmkit::notebooks {

struct ControllerComparisonSettings {
  int seeds = 20;                // closed-loop runs per (setting, cost, controller)
  int steps = 150;               // control steps per run (dt = 0.02 s: 3 s, about half a lap at 2 m/s; the
                                 // default keeps the program within 3 minutes on 2 cores)
  int samples = 1024;            // rollouts per iteration
  int horizon = 50;              // steps per rollout
  int candidate_samples = 64;    // RMPPI samples per candidate
  double noise_ratio = 100;      // true control-noise variance / the variance the controllers assume
  double kick_std = 0.5;         // velocity kick std [m/s] every kick_period steps
  int kick_period = 50;
  double harder_noise_ratio = 200;  // harder setting
  double harder_kick_std = 1.0;
  int threads = 2;
  unsigned seed = 1;
};

ProgramSummary run_controller_comparison(const ControllerComparisonSettings& settings, const std::filesystem::path& out_dir);

}  // namespace ccmkit::notebooks
