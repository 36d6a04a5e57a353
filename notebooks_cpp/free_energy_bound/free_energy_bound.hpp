#pragma once
// Free-energy growth against the Lemma 3 bound (the paper's Fig. 1 a-d): RMPPI with CCM feedback and
// with iLQG feedback on Manchester-3 (true control-noise variance 150 times what RMPPI assumes) and on
// the double integrator (100 times). Per step: the measured growth F_MC(x_{t+1}) - F_MC(x_t) of the
// real system's free energy and the right-hand side of Lemma 3 at step t.

#include <filesystem>
#include <string>

#include "program_summary.hpp"

namespace ccmkit::notebooks {

struct FreeEnergyBoundSettings {
  int steps = 200;              // control steps per case
  int samples = 256;            // rollouts per iteration (CPU default; CCM runs a geodesic per rollout step)
  int horizon = 30;             // steps per rollout
  int candidate_samples = 32;   // RMPPI samples per candidate
  double noise_ratio_manchester = 150;  // true / assumed control-noise variance (paper)
  double noise_ratio_double_integrator = 100;
  std::string manchester_metric;  // empty: the committed offline/metrics/manchester3.json
  std::string double_integrator_metric;  // empty: the committed offline/metrics/double_integrator.json
  int threads = 2;
  unsigned seed = 1;
};

ProgramSummary run_free_energy_bound(const FreeEnergyBoundSettings& settings, const std::filesystem::path& out_dir);

}  // namespace ccmkit::notebooks
