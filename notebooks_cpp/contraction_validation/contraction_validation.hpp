#pragma once
// "Validating the contraction assumption" (the paper's eq. exptracking, ||x_t - x*_t|| <= gamma^t
// ||x_0 - x*_0||): closed-loop tracking from many random initial offsets with CCM feedback (certified
// metric) and with iLQG tracking gains, on Manchester-3 and on the planar double integrator, with
// and without input saturation and disturbances. Measures the Riemannian distance d_t = sqrt(E_t)
// (geodesic energy of the certified metric) and the Euclidean error, against gamma^t with
// gamma = exp(-lambda dt) from the certified lambda.

#include <filesystem>
#include <string>

#include "campaign.hpp"
#include "program_summary.hpp"

namespace ccmkit::notebooks {

struct ContractionValidationSettings {
  int trials = 100;              // random initial offsets per (system, condition, controller): trial indices
  long long first_trial = 0;     // first_trial .. first_trial + trials - 1 (trial i's offsets follow from (seed, i))
  double duration = 4.0;         // [s] simulated per trial
  double dt = 0.01;              // [s] control period; RK4 step with the control held (zero-order hold)
  double offset = 0.4;           // initial offsets uniform in [-offset, offset] per coordinate
  double disturbance_std = 0.2;  // additive disturbance on the actuated states, std per sqrt(s)
  double saturation_margin = 0.5;  // saturated case: u clamped to [min u* - margin, max u* + margin] per channel
  double tolerance = 0.02;       // relative slack on the bounds (geodesic accuracy and ZOH; see report)
  double rate_fit_window = 1.0;  // [s] from t = 0 used to fit the empirical contraction rate
  std::string manchester_metric;  // metric file; empty: the committed offline/metrics/manchester3.json
  std::string double_integrator_metric;  // empty: the committed offline/metrics/double_integrator.json
  unsigned seed = 1;
  int threads = 2;
  /// How the trials run (one process, MPI ranks, --shard, --merge, --resume, -q): docs/campaigns.md.
  /// Records per trial in <out>/campaign; the outputs are the same bytes for any partition.
  campaign::RunControl run;
};

/// Validates the settings (std::invalid_argument naming the bad value), runs the trials as a campaign
/// (records in <out>/campaign) and, in the process that writes the outputs, writes CSV, PNG,
/// report.md and spec.txt (the resolved specification).
ProgramSummary run_contraction_validation(const ContractionValidationSettings& settings,
                                          const std::filesystem::path& out_dir);

/// --report-only: re-renders the outputs of the finished (or merged) campaign in `dir` from
/// dir/spec.txt and the records in dir/campaign, running nothing (no metric file needed).
/// std::runtime_error naming the file when spec.txt is missing or malformed, or a trial has no record.
ProgramSummary render_contraction_validation_report(const std::filesystem::path& dir);

}  // namespace ccmkit::notebooks
