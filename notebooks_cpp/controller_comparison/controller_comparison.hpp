#pragma once
// MPPI vs Tube-MPPI vs RMPPI under disturbances, RMPPI with two tracking feedbacks (iLQG gains
// recomputed along the nominal each step, and CCM feedback with a certified metric through
// rmppi::FixedFeedback), on two tasks:
//  - the double-integrator circle task (REFERENCE.md: track a circle of radius 2, fail when leaving
//    the annulus [1.675, 2.325]; dt 0.02, horizon 50, 1024 rollouts), with the standard and the
//    robust cost, plus a harder setting (larger true noise and kicks); CCM: the committed
//    offline/metrics/double_integrator.json (constant metric, lambda 0.8);
//  - Manchester-3 regulation to the origin from random initial states (RK4, dt 0.05), control noise
//    much larger than the controllers assume plus state kicks; CCM: the committed
//    offline/metrics/manchester3.json (certified on |x_i| <= 10). A run fails when it leaves the
//    certified region or when its mean |x| over the last second exceeds the goal radius.
// Reports failure counts over seeds, mean speed (circle) or final distance and regulation time
// (Manchester-3), free-energy spikes (steps where the real state's free energy exceeds alpha) and
// RMPPI's histogram of chosen nominal candidates (the paper's Fig. 2 observation).

#include <filesystem>
#include <string>

#include "program_summary.hpp"

namespace ccmkit::notebooks {

struct ControllerComparisonSettings {
  int seeds = 20;                // closed-loop runs per (task, setting, controller)
  int threads = 2;               // seeds run in parallel on this many threads (one controller each)
  unsigned seed = 1;

  // Double-integrator circle task.
  bool double_integrator = true;  // run this part
  int steps = 150;               // control steps per run (dt = 0.02 s: 3 s, about half a lap at 2 m/s)
  int samples = 256;             // rollouts per iteration (the authors' test used 1024; the CCM law
                                 // costs about 1.2 us per rollout step, and 1024 takes about 13
                                 // CPU-minutes instead of the program's 3-minute budget on 2 cores)
  int horizon = 50;              // steps per rollout
  int candidate_samples = 64;    // RMPPI samples per candidate
  double noise_ratio = 100;      // true control-noise variance / the variance the controllers assume
  double kick_std = 0.5;         // velocity kick std [m/s] every kick_period steps
  int kick_period = 50;
  double harder_noise_ratio = 200;  // harder setting
  double harder_kick_std = 1.0;
  std::string double_integrator_metric;  // empty: the committed offline/metrics/double_integrator.json

  // Manchester-3 regulation to the origin.
  bool manchester = true;        // run this part
  int m3_steps = 100;            // control steps per run (dt = 0.05 s: 5 s)
  int m3_samples = 256;          // rollouts per iteration (CCM solves a geodesic per rollout step)
  int m3_horizon = 30;
  int m3_candidate_samples = 32;
  double m3_sigma = 0.1;          // control-noise variance the controllers assume (Sigma = m3_sigma)
  double m3_initial_box = 3;     // initial states uniform in [-box, box]^3
  double m3_goal_radius = 1.5;   // regulated: mean |x| over the last second <= this
  double m3_noise_ratio = 150;   // true / assumed control-noise variance (the paper's value)
  double m3_kick_std = 1;        // state kick std per coordinate every m3_kick_period steps
  int m3_kick_period = 40;
  double m3_harder_noise_ratio = 300;
  double m3_harder_kick_std = 2;
  std::string manchester_metric;  // empty: the committed offline/metrics/manchester3.json
};

ProgramSummary run_controller_comparison(const ControllerComparisonSettings& settings, const std::filesystem::path& out_dir);

}  // namespace ccmkit::notebooks
