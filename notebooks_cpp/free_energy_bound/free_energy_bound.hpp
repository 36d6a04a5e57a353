#pragma once
// Free-energy growth against the Lemma 3 bound (the paper's Fig. 1 a-d): RMPPI with CCM feedback and
// with iLQG feedback on Manchester-3 (true control-noise variance 150 times what RMPPI assumes) and on
// the double integrator (100 times). Per step: the measured growth F_MC(x_{t+1}) - F_MC(x_t) of the
// real system's free energy and the right-hand side of Lemma 3 at step t in every form that applies
// (docs/lemma3.md): CCM in the Euclidean norm and in the contraction metric; iLQG with the empirical
// and with a sampled estimate of the worst-case rate (both without a guarantee). `seeds` runs per case give intervals.
//
// The seeds run as a campaign (docs/campaigns.md): seed index i (first_seed .. first_seed + seeds - 1)
// runs the four cases with the seed value seed + i, so its results depend on the index alone and
// the seeds can be split over MPI ranks or the parts of a job array (`run`); one record per
// finished seed in <out>/campaign, the outputs computed from the records in index order.
//
// Back ends (`backend`): auto (default) runs RMPPI on the GPU (rmppi::cuda::GpuRmppi in float,
// free_energy_bound_gpu.cu) when the build has CUDA and a device is present at run time, else on
// the CPU (rmppi::Rmppi in double); cpu or gpu force one (gpu throws std::runtime_error when no GPU
// can be used). The plant and its noise are simulated in double on the host by both. The sampler
// sizes default per back end (kFreeEnergyBoundCpuDefaults / kFreeEnergyBoundGpuDefaults; a size set
// in the settings wins):
//                      CPU   GPU
//   samples            256  2048   rollouts per iteration
//   horizon             30    30   steps per rollout (Manchester-3 dt 0.05 s, double integrator 0.02 s)
//   candidate_samples   32   128   RMPPI samples per candidate free energy

#include <filesystem>
#include <optional>
#include <string>

#include "campaign.hpp"
#include "program_summary.hpp"

namespace ccmkit::notebooks {

/// The sampler sizes that depend on the back end (FreeEnergyBoundSettings leaves them unset).
struct FreeEnergyBoundSizes {
  int samples = 0;            // rollouts per iteration
  int horizon = 0;            // steps per rollout
  int candidate_samples = 0;  // RMPPI samples per candidate
};
/// CPU default: the whole program in about 5 s on 2 cores (CCM solves a geodesic per rollout step).
inline constexpr FreeEnergyBoundSizes kFreeEnergyBoundCpuDefaults{256, 30, 32};
/// GPU default: 8x the rollouts (smaller Monte-Carlo errors E_M^V in the bound) and 4x the candidate
/// samples; the horizon stays 30. Free energies are sums over the horizon and the thresholds alpha
/// (Manchester-3 200, double integrator 2000) are tuned for T = 30. Measured on the CPU (the RMPPI-CCM
/// case, 256 samples, 200 steps): Manchester-3's F_MC(x) has median 53 at T = 30 (above alpha on 31%
/// of the steps) but 243 at T = 50 (57%), and RMPPI chooses the candidate x*_{t-1} on 98 steps
/// instead of 37; with 2048 samples and 128 per candidate at T = 30: median 56, 31%, 38 steps. A
/// longer horizon would change the experiment, more samples do not.
inline constexpr FreeEnergyBoundSizes kFreeEnergyBoundGpuDefaults{2048, 30, 128};

struct FreeEnergyBoundSettings {
  int steps = 200;              // control steps per case
  /// auto: the GPU when this build has the CUDA back end and a device is present at run time, the
  /// CPU otherwise; cpu; gpu (std::runtime_error when no GPU can be used).
  std::string backend = "auto";
  /// The CPU back end's executor: simd (default where the build has xsimd: rmppi::BatchedRmppi in
  /// float, rmppi/batched.hpp) or scalar (the reference executor, rmppi::Rmppi in double).
#if defined(CCMKIT_HAVE_XSIMD)
  std::string executor = "simd";
#else
  std::string executor = "scalar";
#endif
  // Sampler sizes, unset: the chosen back end's default (kFreeEnergyBoundCpuDefaults / kFreeEnergyBoundGpuDefaults).
  std::optional<int> samples;            // rollouts per iteration [CPU 256, GPU 2048]
  std::optional<int> horizon;            // steps per rollout [30]
  std::optional<int> candidate_samples;  // RMPPI samples per candidate [CPU 32, GPU 128]
  double noise_ratio_manchester = 150;  // true / assumed control-noise variance (paper)
  double noise_ratio_double_integrator = 100;
  std::string manchester_metric;  // empty: the committed offline/metrics/manchester3.json
  std::string double_integrator_metric;  // empty: the committed offline/metrics/double_integrator.json
  int threads = 2;               // CPU back end: worker threads per controller
  unsigned seed = 1;             // base seed: seed index i uses seed + i (controller noise and plant noise)
  /// Runs per case, seed indices first_seed .. first_seed + seeds - 1 (seed values seed + index); the
  /// summary pools them and gives intervals. The default 1 keeps the main job short; the recorded
  /// study uses --seeds 20 (README).
  int seeds = 1;
  long long first_seed = 0;
  /// How the seeds run (one process, MPI ranks, --shard, --merge, --resume, -q): docs/campaigns.md.
  /// Threads: seeds run one after the other in a process, each controller with `threads` threads.
  campaign::RunControl run;
};

/// The sampler sizes a run uses: the settings where set, else the back end's defaults.
FreeEnergyBoundSizes free_energy_bound_sizes(const FreeEnergyBoundSettings& settings, bool gpu);

/// True when run_free_energy_bound can use the GPU back end: this build has it (CCMKIT_ENABLE_CUDA)
/// and a CUDA device is present; otherwise `why` (if given) says why not.
bool free_energy_bound_gpu_available(std::string* why = nullptr);

/// Validates the settings (std::invalid_argument naming the bad value), chooses the back end
/// (std::runtime_error when "gpu" is asked for and none can be used), runs the four cases for this
/// process's seeds (records in <out>/campaign) and, in the process that merges (rank 0, a --merge,
/// a plain run), writes CSV, PNG and report.md (which names the back end, why it was chosen, and
/// the sizes). A --shard part or another rank returns a summary whose report is <out>/campaign.
/// The outputs also include spec.txt (the resolved specification) and terms.csv (the measured terms).
ProgramSummary run_free_energy_bound(const FreeEnergyBoundSettings& settings, const std::filesystem::path& out_dir);

/// --report-only: re-renders the outputs of the finished (or merged) campaign in `dir` from
/// dir/spec.txt and the records in dir/campaign, running nothing (no metric file or device needed).
/// std::runtime_error naming the file when spec.txt is missing or malformed, or a seed has no record.
ProgramSummary render_free_energy_bound_report(const std::filesystem::path& dir);

}  // namespace ccmkit::notebooks
