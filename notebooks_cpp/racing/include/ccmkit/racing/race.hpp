#pragma once
// The racing benchmark as a library function (the notebooks convention: run_<name>(settings, out)
// plus a thin command-line main, so the main job can run it with its embedded defaults).
// See ccmkit_racing.cpp / race.cpp for what it does and writes.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "campaign.hpp"
#include "program_summary.hpp"

namespace ccmkit::racing {

/// The sampler sizes that depend on the back end (RacingSettings leaves them unset by default).
struct SamplerSizes {
  int samples = 0;            // rollouts per iteration
  int horizon = 0;            // steps of 0.02 s
  int candidate_samples = 0;  // RMPPI samples per candidate
  double alpha = 0;           // free-energy threshold (Tube-MPPI, RMPPI)
};
/// CPU default ("fewer samples"): the whole program finishes in under 10 minutes on the 2-core
/// development machine. alpha is above the nominal free energy at 9 m/s (~7500 with T = 40).
inline constexpr SamplerSizes kCpuSamplerDefaults{64, 40, 8, 12000.0};
/// GPU default: the paper's settings (about 2000 rollouts, horizon 100 = 2 s at 50 Hz; docs/models.md
/// sec. 4); alpha scaled with the horizon (costs are summed over it: 12000 x 100 / 40). Measured on
/// the CPU at T = 100 (256 samples, 9 m/s, 10 s of driving, analytic and trained network models):
/// free energies median ~6600, max ~9200, so 30000 stays above normal driving as 12000 does at T = 40.
inline constexpr SamplerSizes kGpuSamplerDefaults{2048, 100, 64, 30000.0};

/// Settings of the race: the experiment specification of the campaign (every constant the report
/// prints comes from here or from the records). A campaign races every controller at every target
/// speed once per seed: seed i fixes the disturbances (friction patches, lateral pushes) and the
/// controllers' sampling noise, the same for every controller, so the controllers are compared on
/// the same seeds (paired). A run is `warmup_laps` + `laps` laps from a rolling start.
struct RacingSettings {
  int seeds = 12;                   // seeds first_seed .. first_seed + seeds - 1 (per controller and speed)
  long long first_seed = 0;
  int seed_threads = 2;             // seeds raced in parallel (CPU; each controller uses `threads`)
  notebooks::campaign::RunControl run;  // --shard / --merge / --resume / -q; MPI ranks (campaign.hpp)
  /// Re-render the report from the records in <out>/campaign (a finished or merged campaign): no
  /// training (the neural model is read from <out>/network.json) and no racing.
  bool report_only = false;
  int laps = 1;                     // timed laps per run (per seed)
  int warmup_laps = 0;              // laps not counted in the table (the start is rolling)
  std::vector<double> speeds{7.0, 9.0};
  std::vector<std::string> controllers{"mppi", "tube", "rmppi"};
  std::string model = "neural";     // neural | analytic
  std::string cost = "robust";      // robust | standard
  /// auto: the GPU when this build has the CUDA back end and a device is present at run time, the
  /// CPU otherwise; cpu; gpu (an error when no GPU can be used).
  std::string backend = "auto";
  // Unset: the chosen back end's default (kCpuSamplerDefaults / kGpuSamplerDefaults).
  std::optional<int> samples;
  std::optional<int> horizon;
  std::optional<int> candidate_samples;
  std::optional<double> alpha;
  int candidates = 9;
  double lambda = 8.0;
  double steer_std = 0.275, throttle_std = 0.3;  // the paper's noise (both back ends)
  double slip_limit = 0.5;
  int threads = 1;                  // CPU back end: threads of each controller
  /// CPU executor: simd (rmppi's batched SIMD executor, 16 rollouts per lane block), scalar (one
  /// rollout at a time), or auto (simd when this build has it: xsimd found).
  std::string executor = "auto";
  std::uint64_t seed = 1;           // base seed (network training data, disturbances and noise of seed i)
  bool disturbances = true;
  double push_rate = 0.15;          // per second
  int friction_patches = 4;
  double train_seconds = 300.0;
  int epochs = 30;
  std::string network;              // load this network instead of training (written to <out>/network.json)
  double max_time_factor = 4.0;     // give up a run after factor * (laps + warmup) * L / v seconds
  bool traces = true;               // time series CSV and plots of the first seed's runs
  bool plots = true;                // render the PNGs with gnuplot
};

/// The sampler sizes a run uses: the settings where set, else the back end's defaults.
SamplerSizes sampler_sizes(const RacingSettings& settings, bool gpu);

/// True when this build has the batched SIMD executor for the CPU back end (xsimd).
bool racing_simd_available();

/// True when run_racing can use the GPU back end: this build has it (CCMKIT_ENABLE_CUDA) and a
/// CUDA device is present; otherwise `why` (if given) says why not.
bool racing_gpu_available(std::string* why = nullptr);

/// Validates the settings (std::invalid_argument naming the bad value), chooses the back end
/// (std::runtime_error when "gpu" is asked for and none can be used), trains or loads the network,
/// runs the campaign (records in out_dir/campaign, one line per seed) and writes the tables
/// (racing_runs.csv, racing_table.csv, racing_comparisons.csv), the first seed's traces and plots
/// and racing_report.md (Table I with intervals, paired comparisons; every number from the settings
/// and the records) into out_dir. Headlines: one line per controller and speed.
notebooks::ProgramSummary run_racing(const RacingSettings& settings, const std::filesystem::path& out_dir);

}  // namespace ccmkit::racing
