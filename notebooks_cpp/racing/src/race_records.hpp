#pragma once
// The race as a campaign (notebooks_cpp/common/campaign.hpp): the per-seed record of ccmkit_racing
// and the results table built from the records (race.cpp writes records, race_report.cpp turns them
// into tables and the report). Private to the racing program; host code only.
//
// A seed's record holds one RunRecord per case, the cases in the order of case_list(): every target
// speed (settings order), every controller (settings order) within it.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "campaign.hpp"
#include "ccmkit/racing/disturbances.hpp"
#include "ccmkit/racing/race.hpp"
#include "ccmkit/racing/track.hpp"
#include "statistics.hpp"

namespace ccmkit::racing::detail {

struct RunResult;
struct Sample;

/// One (speed, controller) cell of the campaign.
struct RaceCase {
  double speed = 0;
  std::string controller;
};
std::vector<RaceCase> case_list(const RacingSettings& o);

/// The disturbances of seed `index` (friction patches, lateral pushes; race.cpp). The report prints
/// their settings.
DisturbanceSettings disturbance_settings(const RacingSettings& o, long long index);

/// What a seed's run of one case leaves in the record (the timed laps only, warm-up excluded).
struct RunRecord {
  int timed_laps = 0;
  int crashes_timed = 0;  // crashes during the timed laps
  int crashes = 0;        // crashes of the whole run (warm-up included)
  bool finished = false;  // every lap done within the time limit
  int nominal_resets = 0;
  double sim_time = 0;    // [s]
  double solve_ms_mean = 0, solve_ms_max = 0;
  // Speed over every timed sample (pooled: count, sum, sum of squares), top speed, max |slip|.
  double speed_samples = 0, speed_sum = 0, speed_sq_sum = 0, top_speed = 0, max_slip = 0;
  std::vector<double> lap_times;  // [s], timed laps
  std::vector<int> lap_crashes;   // crashes during each timed lap
  /// A failure of the run: a crash in a timed lap, or not finishing the laps in time.
  bool failed() const { return crashes_timed > 0 || !finished; }
};

/// The RunRecord of a RunResult (warmup: laps to leave out).
RunRecord summarize_run(const RunResult& r, int warmup);
/// Record text of a seed (campaign::exact numbers: the stored doubles read back bit for bit).
std::string encode_seed(const std::vector<RunRecord>& runs);
/// Parses a record written by encode_seed for `n_cases` cases; std::runtime_error naming the seed
/// and the field otherwise.
std::vector<RunRecord> decode_seed(const std::string& text, std::size_t n_cases, long long seed);

// ---------------------------------------------------------------- the results table

/// One row of Table I: a controller at a speed over every seed of the campaign.
struct TableRow {
  RaceCase cell;
  long runs = 0, failures = 0, unfinished = 0;
  notebooks::Interval failure_interval;  // Wilson 95%
  long laps = 0, laps_with_crash = 0, crashes = 0;
  notebooks::Interval lap_crash_interval;  // Wilson 95% of laps_with_crash / laps
  double lap_mean = 0, lap_std = 0, fastest = 0;
  notebooks::Interval lap_interval;  // bootstrap 95% of the mean lap time (laps resampled by seed)
  long clean_laps = 0;
  double clean_lap_mean = 0;         // laps without a crash
  double speed_mean = 0, speed_std = 0, top_speed = 0, max_slip = 0;
  double solve_ms_mean = 0, solve_ms_max = 0;
  long nominal_resets = 0;  // steps where Tube-MPPI / RMPPI put the nominal state on the real one
  double sim_time = 0;      // simulated seconds of every run [s]
};

/// Two controllers at one speed on the same seeds.
struct ComparisonRow {
  double speed = 0;
  std::string a, b;
  notebooks::PairedFailureComparison failures;  // exact McNemar, paired bootstrap of the difference
  long lap_pairs = 0;                 // seeds where both completed timed laps
  double lap_difference = 0;          // mean over those seeds of (mean lap time of a - that of b) [s]
  notebooks::Interval lap_difference_interval;  // paired bootstrap 95%
};

struct RaceTable {
  std::vector<TableRow> rows;              // case_list order
  std::vector<ComparisonRow> comparisons;  // per speed: every pair of controllers (settings order)
  long long first_seed = 0, seeds = 0;
};

/// The table of the records (records[k]: seed first_seed + k, runs in case_list order).
RaceTable tabulate(const RacingSettings& o, const std::vector<std::vector<RunRecord>>& records, long long first_seed);

/// What the report says besides the table (all of it computed by run_racing, none retyped).
struct ReportContext {
  std::string backend_note, model_note, executor_note;
  SamplerSizes sizes;
  double track_length = 0, track_width = 0, min_radius = 0, dt = 0;
  std::vector<std::string> pngs;  // images in the output directory to show
  long long computed = 0, reused = 0;
  double wall_seconds = 0;
};

/// Writes racing_runs.csv (every seed's run), racing_table.csv, racing_comparisons.csv.
void write_tables(const RacingSettings& o, const RaceTable& table, const std::vector<std::vector<RunRecord>>& records,
                  const std::filesystem::path& out);
/// The markdown report: a pure function of the settings, the context and the table.
std::string render_report(const RacingSettings& o, const ReportContext& ctx, const RaceTable& table);
/// The headline of a row (the main job's index).
std::string headline(const TableRow& row, const ReportContext& ctx);

/// The first seed's time series (racing_<ctrl>_<speed>.csv) and plots (track lines per speed, free
/// energies per run) in out; returns the PNG names written.
std::vector<std::string> write_traces(const std::vector<RunResult>& runs, const Track& track, const RacingSettings& o,
                                      const std::filesystem::path& out);
/// The PNG names write_traces writes for these settings (the report links those present).
std::vector<std::string> trace_pngs(const RacingSettings& o);

}  // namespace ccmkit::racing::detail
