#pragma once
// MPPI vs Tube-MPPI vs RMPPI under disturbances, RMPPI with two tracking feedbacks (iLQG gains
// recomputed along the nominal each step, and CCM feedback with a certified metric through
// rmppi::FixedFeedback), on two tasks:
//  - the double-integrator circle task (docs/models.md: track a circle of radius 2, fail when leaving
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
//
// Back ends (`backend`): auto (default) runs the controllers on the GPU (rmppi::cuda::GpuMppi /
// GpuTubeMppi / GpuRmppi in float, controller_comparison_gpu.cu) when the build has CUDA and a device
// is present at run time, else on the CPU (`executor`: simd, the default, runs rmppi::BatchedMppi /
// BatchedTubeMppi / BatchedRmppi in float; scalar runs rmppi::Mppi / TubeMppi / Rmppi in double); cpu or gpu
// force one (gpu throws std::runtime_error when no GPU can be used). The plant, its noise and kicks
// and every measurement are simulated in double on the host by both. The sampler sizes default per
// back end (kComparisonCpuDefaults / kComparisonGpuDefaults; a size set in the settings wins):
//                          CPU   GPU
//   samples                256  1024   circle rollouts (the authors' test: 1024)
//   horizon                 50    50   circle rollout steps (dt 0.02 s: 1 s)
//   candidate_samples       64    64   circle RMPPI samples per candidate
//   m3_samples             256  1024   Manchester-3 rollouts
//   m3_horizon              30    30   Manchester-3 rollout steps (dt 0.05 s: 1.5 s)
//   m3_candidate_samples    32    64   Manchester-3 RMPPI samples per candidate
// The CPU defaults keep the whole program under 3 minutes on 2 cores (71 s with the batched executor,
// 136 s with the scalar one); the horizons are the
// same on both, so that the free energies (sums over the horizon) and the thresholds alpha keep
// their meaning.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "campaign.hpp"
#include "program_summary.hpp"

namespace ccmkit::notebooks {

/// The sampler sizes that depend on the back end (ControllerComparisonSettings leaves them unset).
struct ComparisonSizes {
  int samples = 0;               // circle: rollouts per iteration
  int horizon = 0;               // circle: steps per rollout
  int candidate_samples = 0;     // circle: RMPPI samples per candidate
  int m3_samples = 0;            // Manchester-3: rollouts per iteration
  int m3_horizon = 0;            // Manchester-3: steps per rollout
  int m3_candidate_samples = 0;  // Manchester-3: RMPPI samples per candidate
};
/// CPU default: the circle task with 256 rollouts (the authors' test used 1024; the CCM law costs
/// about 1.2 us per rollout step, and 1024 takes about 13 CPU-minutes instead of the program's
/// 3-minute budget on 2 cores), Manchester-3 with 256 (CCM solves a geodesic per rollout step).
inline constexpr ComparisonSizes kComparisonCpuDefaults{256, 50, 64, 256, 30, 32};
/// GPU default: the authors' circle test (1024 rollouts, horizon 50; docs/models.md sec. 1) and 1024
/// Manchester-3 rollouts with 64 samples per RMPPI candidate; horizons as on the CPU, so that the
/// free energies (sums over the horizon) and the thresholds alpha keep their meaning.
inline constexpr ComparisonSizes kComparisonGpuDefaults{1024, 50, 64, 1024, 30, 64};

struct ControllerComparisonSettings {
  int seeds = 20;                // closed-loop runs per (task, setting, controller): seed indices
  long long first_seed = 0;      // first_seed .. first_seed + seeds - 1
  int threads = 2;               // seeds run in parallel on this many threads (one controller each)
  unsigned seed = 1;             // base seed: run i's sampler and plant seeds follow from (seed, i)
  /// How the seeds run (one process, MPI ranks, a --shard of a job array, a --merge; --resume, -q):
  /// docs/campaigns.md. Records per seed in <out>/campaign.
  campaign::RunControl run;
  /// auto: the GPU when this build has the CUDA back end and a device is present at run time, the
  /// CPU otherwise; cpu; gpu (std::runtime_error when no GPU can be used).
  std::string backend = "auto";
  /// The CPU back end's executor: simd (default where the build has xsimd: the batched SIMD
  /// executor, controllers in float, rmppi/batched.hpp) or scalar (the reference executor, double).
#if defined(CCMKIT_HAVE_XSIMD)
  std::string executor = "simd";
#else
  std::string executor = "scalar";
#endif

  // Double-integrator circle task.
  bool double_integrator = true;  // run this part
  std::vector<std::string> circle_settings{"standard", "robust", "robust_harder"};  // the settings run
  int steps = 150;               // control steps per run (dt = 0.02 s: 3 s, about half a lap at 2 m/s)
  // Sampler sizes, unset: the chosen back end's default (kComparisonCpuDefaults / kComparisonGpuDefaults).
  std::optional<int> samples;            // rollouts per iteration [CPU 256, GPU 1024]
  std::optional<int> horizon;            // steps per rollout [50]
  std::optional<int> candidate_samples;  // RMPPI samples per candidate [64]
  double noise_ratio = 100;      // true control-noise variance / the variance the controllers assume
  double kick_std = 0.5;         // velocity kick std [m/s] every kick_period steps
  int kick_period = 50;
  double harder_noise_ratio = 200;  // harder setting
  double harder_kick_std = 1.0;
  std::string double_integrator_metric;  // empty: the committed offline/metrics/double_integrator.json

  // Manchester-3 regulation to the origin.
  bool manchester = true;        // run this part
  std::vector<std::string> m3_settings{"standard", "harder"};  // the settings run
  int m3_steps = 100;            // control steps per run (dt = 0.05 s: 5 s)
  std::optional<int> m3_samples;            // rollouts per iteration [CPU 256, GPU 1024]
  std::optional<int> m3_horizon;            // steps per rollout [30]
  std::optional<int> m3_candidate_samples;  // RMPPI samples per candidate [CPU 32, GPU 64]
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

/// The sampler sizes a run uses: the settings where set, else the back end's defaults.
ComparisonSizes comparison_sizes(const ControllerComparisonSettings& settings, bool gpu);

/// True when run_controller_comparison can use the GPU back end: this build has it
/// (CCMKIT_ENABLE_CUDA) and a CUDA device is present; otherwise `why` (if given) says why not.
bool controller_comparison_gpu_available(std::string* why = nullptr);

/// Validates the settings (std::invalid_argument naming the bad value), chooses the back end
/// (std::runtime_error when "gpu" is asked for and none can be used), runs both tasks as a campaign
/// over the seeds (campaign.hpp: every seed's runs depend on the seed index alone; records in
/// <out>/campaign) and, in the process that writes the outputs, writes CSV (runs.csv per seed,
/// comparisons.csv with the paired tests), PNG and report.md (which names the back end, why it was
/// chosen, and the sizes that ran; failure rates with Wilson intervals, means with bootstrap
/// intervals, paired McNemar tests). The outputs are the same bytes for any partition of the seeds.
/// Other ranks and --shard parts return a summary without a report.
/// The outputs also include spec.txt, the experiment's resolved specification.
ProgramSummary run_controller_comparison(const ControllerComparisonSettings& settings, const std::filesystem::path& out_dir);

/// --report-only: re-renders the outputs of the finished (or merged) campaign in `dir` from
/// dir/spec.txt and the records in dir/campaign, running nothing (no metric file or device needed);
/// the same bytes as the run wrote. std::runtime_error naming the file when spec.txt is missing or
/// malformed, or when a seed of its range has no record.
ProgramSummary render_controller_comparison_report(const std::filesystem::path& dir);

}  // namespace ccmkit::notebooks
