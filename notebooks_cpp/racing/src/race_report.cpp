// ccmkit_racing: records -> results table -> CSV tables and the report (race_records.hpp). The
// report renderer is a pure function of the settings, the context run_racing computed and the
// table: every number and constant it prints comes from those (no retyped constants), so
// `--report-only` re-renders a finished or merged campaign exactly.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "campaign.hpp"
#include "ccmkit/racing/plot.hpp"
#include "ccmkit/systems/atomic_file.hpp"
#include "race_loop.hpp"
#include "race_records.hpp"
#include "statistics.hpp"

namespace ccmkit::racing::detail {

namespace campaign = notebooks::campaign;
namespace fs = std::filesystem;

std::vector<RaceCase> case_list(const RacingSettings& o) {
  std::vector<RaceCase> cases;
  for (double v : o.speeds)
    for (const auto& c : o.controllers) cases.push_back({v, c});
  return cases;
}

RunRecord summarize_run(const RunResult& r, int warmup) {
  RunRecord rec;
  rec.crashes = r.crashes;
  rec.crashes_timed = r.crashes_timed;
  rec.finished = r.finished;
  rec.nominal_resets = r.nominal_resets;
  rec.sim_time = r.sim_time;
  rec.solve_ms_mean = r.solve_ms_mean;
  rec.solve_ms_max = r.solve_ms_max;
  for (const auto& l : r.laps) {
    if (l.index <= warmup) continue;
    rec.lap_times.push_back(l.time);
    rec.lap_crashes.push_back(l.crashes);
    rec.speed_samples += l.samples;
    rec.speed_sum += l.mean_speed * l.samples;
    rec.speed_sq_sum += (l.speed_std * l.speed_std + l.mean_speed * l.mean_speed) * l.samples;
    rec.top_speed = std::max(rec.top_speed, l.top_speed);
    rec.max_slip = std::max(rec.max_slip, l.max_slip);
  }
  rec.timed_laps = static_cast<int>(rec.lap_times.size());
  return rec;
}

std::string encode_seed(const std::vector<RunRecord>& runs) {
  std::ostringstream os;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const RunRecord& r = runs[k];
    os << (k ? " " : "") << r.timed_laps << " " << r.crashes_timed << " " << r.crashes << " " << int(r.finished) << " "
       << r.nominal_resets;
    for (double v : {r.sim_time, r.solve_ms_mean, r.solve_ms_max, r.speed_samples, r.speed_sum, r.speed_sq_sum, r.top_speed, r.max_slip})
      os << " " << campaign::exact(v);
    for (int i = 0; i < r.timed_laps; ++i) os << " " << campaign::exact(r.lap_times[static_cast<std::size_t>(i)]) << " " << r.lap_crashes[static_cast<std::size_t>(i)];
  }
  return os.str();
}

std::vector<RunRecord> decode_seed(const std::string& text, std::size_t n_cases, long long seed) {
  const std::vector<std::string> f = campaign::fields_of(text);
  std::size_t i = 0;
  auto next = [&]() -> const std::string& {
    if (i >= f.size())
      throw std::runtime_error("racing: the record of seed " + std::to_string(seed) + " ends after " + std::to_string(f.size()) +
                               " fields; expected " + std::to_string(n_cases) + " runs");
    return f[i++];
  };
  auto integer = [&]() { return static_cast<int>(campaign::parse_integer(next())); };
  std::vector<RunRecord> runs(n_cases);
  for (auto& r : runs) {
    r.timed_laps = integer();
    r.crashes_timed = integer();
    r.crashes = integer();
    r.finished = integer() != 0;
    r.nominal_resets = integer();
    for (double* v : {&r.sim_time, &r.solve_ms_mean, &r.solve_ms_max, &r.speed_samples, &r.speed_sum, &r.speed_sq_sum, &r.top_speed,
                      &r.max_slip})
      *v = campaign::parse_double(next());
    if (r.timed_laps < 0) throw std::runtime_error("racing: seed " + std::to_string(seed) + " has a negative lap count");
    for (int k = 0; k < r.timed_laps; ++k) {
      r.lap_times.push_back(campaign::parse_double(next()));
      r.lap_crashes.push_back(integer());
    }
  }
  if (i != f.size())
    throw std::runtime_error("racing: the record of seed " + std::to_string(seed) + " has " + std::to_string(f.size() - i) +
                             " fields too many for " + std::to_string(n_cases) + " runs");
  return runs;
}

namespace {

constexpr int kResamples = 2000;  // bootstrap resamples of every interval
constexpr double kLevel = 0.95;   // level of every interval

std::string fmt_interval(const notebooks::Interval& i, int prec) { return "[" + fmt(i.lo, prec) + ", " + fmt(i.hi, prec) + "]"; }
std::string pct(double v) { return fmt(100 * v, 1) + "%"; }

double mean_of(const std::vector<double>& v) { return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / double(v.size()); }
double std_of(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  const double m = mean_of(v);
  double q = 0;
  for (double a : v) q += (a - m) * (a - m);
  return std::sqrt(q / double(v.size() - 1));
}

/// Mean lap time of one run's timed laps (NaN without laps).
double run_lap_mean(const RunRecord& r) { return r.lap_times.empty() ? std::nan("") : mean_of(r.lap_times); }

/// The laps of the rows' runs, resampled by seed (a cluster bootstrap of the mean lap time: the
/// laps of one run share its seed).
notebooks::Interval lap_interval(const std::vector<const RunRecord*>& runs) {
  std::vector<std::vector<double>> groups;
  for (const RunRecord* r : runs)
    if (!r->lap_times.empty()) groups.push_back(r->lap_times);
  if (groups.empty()) return {std::nan(""), std::nan("")};
  // Per-seed means weighted by laps: with one lap per run (the default) this is the plain bootstrap.
  std::vector<double> means;
  for (const auto& g : groups) means.push_back(mean_of(g));
  return notebooks::bootstrap_mean_interval(means, kResamples, 1, kLevel);
}

TableRow tabulate_row(const RaceCase& cell, const std::vector<const RunRecord*>& runs) {
  TableRow row;
  row.cell = cell;
  row.runs = static_cast<long>(runs.size());
  std::vector<double> laps, clean;
  double n = 0, sum = 0, sq = 0, solve = 0;
  row.fastest = std::numeric_limits<double>::infinity();
  for (const RunRecord* r : runs) {
    row.failures += r->failed() ? 1 : 0;
    row.unfinished += r->finished ? 0 : 1;
    row.crashes += r->crashes_timed;
    row.nominal_resets += r->nominal_resets;
    row.sim_time += r->sim_time;
    for (std::size_t k = 0; k < r->lap_times.size(); ++k) {
      laps.push_back(r->lap_times[k]);
      row.laps_with_crash += r->lap_crashes[k] > 0 ? 1 : 0;
      if (r->lap_crashes[k] == 0) clean.push_back(r->lap_times[k]);
      row.fastest = std::min(row.fastest, r->lap_times[k]);
    }
    n += r->speed_samples;
    sum += r->speed_sum;
    sq += r->speed_sq_sum;
    row.top_speed = std::max(row.top_speed, r->top_speed);
    row.max_slip = std::max(row.max_slip, r->max_slip);
    solve += r->solve_ms_mean;
    row.solve_ms_max = std::max(row.solve_ms_max, r->solve_ms_max);
  }
  row.failure_interval = notebooks::wilson_interval(row.failures, row.runs);
  row.laps = static_cast<long>(laps.size());
  if (row.laps > 0) row.lap_crash_interval = notebooks::wilson_interval(row.laps_with_crash, row.laps);
  row.lap_mean = mean_of(laps);
  row.lap_std = std_of(laps);
  row.lap_interval = lap_interval(runs);
  row.clean_laps = static_cast<long>(clean.size());
  row.clean_lap_mean = mean_of(clean);
  if (!(row.fastest < std::numeric_limits<double>::infinity())) row.fastest = 0;
  row.speed_mean = n > 0 ? sum / n : 0.0;
  row.speed_std = n > 0 ? std::sqrt(std::max(0.0, sq / n - row.speed_mean * row.speed_mean)) : 0.0;
  row.solve_ms_mean = runs.empty() ? 0.0 : solve / double(runs.size());
  return row;
}

ComparisonRow compare(double speed, const std::string& a, const std::string& b, const std::vector<const RunRecord*>& ra,
                      const std::vector<const RunRecord*>& rb) {
  ComparisonRow c;
  c.speed = speed;
  c.a = a;
  c.b = b;
  std::vector<bool> fa, fb;
  std::vector<double> la, lb;
  for (std::size_t k = 0; k < ra.size(); ++k) {
    fa.push_back(ra[k]->failed());
    fb.push_back(rb[k]->failed());
    if (!ra[k]->lap_times.empty() && !rb[k]->lap_times.empty()) {
      la.push_back(run_lap_mean(*ra[k]));
      lb.push_back(run_lap_mean(*rb[k]));
    }
  }
  c.failures = notebooks::paired_failure_comparison(fa, fb, kResamples, 1, kLevel);
  c.lap_pairs = static_cast<long>(la.size());
  if (!la.empty()) {
    c.lap_difference = mean_of(la) - mean_of(lb);
    c.lap_difference_interval = notebooks::paired_bootstrap_mean_difference(la, lb, kResamples, 1, kLevel);
  } else {
    c.lap_difference = std::nan("");
    c.lap_difference_interval = {std::nan(""), std::nan("")};
  }
  return c;
}

}  // namespace

RaceTable tabulate(const RacingSettings& o, const std::vector<std::vector<RunRecord>>& records, long long first_seed) {
  RaceTable t;
  t.first_seed = first_seed;
  t.seeds = static_cast<long long>(records.size());
  if (records.empty()) throw std::runtime_error("racing: no records to tabulate");
  const std::vector<RaceCase> cases = case_list(o);
  std::vector<std::vector<const RunRecord*>> by_case(cases.size());
  for (const auto& seed : records)
    for (std::size_t k = 0; k < cases.size(); ++k) by_case[k].push_back(&seed[k]);
  for (std::size_t k = 0; k < cases.size(); ++k) t.rows.push_back(tabulate_row(cases[k], by_case[k]));
  const std::size_t nc = o.controllers.size();
  for (std::size_t si = 0; si < o.speeds.size(); ++si)
    for (std::size_t i = 0; i < nc; ++i)
      for (std::size_t j = i + 1; j < nc; ++j)
        t.comparisons.push_back(compare(o.speeds[si], o.controllers[j], o.controllers[i], by_case[si * nc + j], by_case[si * nc + i]));
  return t;
}

void write_tables(const RacingSettings& o, const RaceTable& table, const std::vector<std::vector<RunRecord>>& records,
                  const fs::path& out) {
  const std::vector<RaceCase> cases = case_list(o);
  std::ostringstream runs;
  runs << "seed,target_speed,controller,failed,finished,timed_laps,crashes_timed,crashes,mean_lap_time,nominal_resets,solve_ms_mean,"
          "solve_ms_max\n";
  for (std::size_t s = 0; s < records.size(); ++s)
    for (std::size_t k = 0; k < cases.size(); ++k) {
      const RunRecord& r = records[s][k];
      runs << table.first_seed + static_cast<long long>(s) << ',' << cases[k].speed << ',' << cases[k].controller << ','
           << int(r.failed()) << ',' << int(r.finished) << ',' << r.timed_laps << ',' << r.crashes_timed << ',' << r.crashes << ','
           << campaign::exact(run_lap_mean(r)) << ',' << r.nominal_resets << ',' << r.solve_ms_mean << ',' << r.solve_ms_max << '\n';
    }
  campaign::write_output(out / "racing_runs.csv", runs.str());
  std::ostringstream t;
  t << "controller,target_speed,runs,failures,failure_rate,failure_lo,failure_hi,unfinished,laps,laps_with_crash,crashes,"
       "lap_crash_lo,lap_crash_hi,mean_lap_time,lap_time_std,lap_time_lo,lap_time_hi,clean_laps,clean_mean_lap_time,fastest_lap,"
       "mean_speed,speed_std,top_speed,max_slip,nominal_resets,solve_ms_mean,solve_ms_max\n";
  for (const auto& r : table.rows)
    t << r.cell.controller << ',' << r.cell.speed << ',' << r.runs << ',' << r.failures << ',' << double(r.failures) / double(r.runs)
      << ',' << r.failure_interval.lo << ',' << r.failure_interval.hi << ',' << r.unfinished << ',' << r.laps << ','
      << r.laps_with_crash << ',' << r.crashes << ',' << r.lap_crash_interval.lo << ',' << r.lap_crash_interval.hi << ','
      << r.lap_mean << ',' << r.lap_std << ',' << r.lap_interval.lo << ',' << r.lap_interval.hi << ',' << r.clean_laps << ','
      << r.clean_lap_mean << ',' << r.fastest << ',' << r.speed_mean << ',' << r.speed_std << ',' << r.top_speed << ','
      << r.max_slip << ',' << r.nominal_resets << ',' << r.solve_ms_mean << ',' << r.solve_ms_max << '\n';
  campaign::write_output(out / "racing_table.csv", t.str());
  std::ostringstream c;
  c << "target_speed,controller_a,controller_b,seeds,failures_a,failures_b,only_a,only_b,difference,difference_lo,difference_hi,"
       "mcnemar_p,lap_pairs,lap_difference,lap_difference_lo,lap_difference_hi\n";
  for (const auto& r : table.comparisons)
    c << r.speed << ',' << r.a << ',' << r.b << ',' << r.failures.seeds << ',' << r.failures.failures_a << ','
      << r.failures.failures_b << ',' << r.failures.only_a << ',' << r.failures.only_b << ',' << r.failures.difference << ','
      << r.failures.difference_interval.lo << ',' << r.failures.difference_interval.hi << ',' << r.failures.p_value << ','
      << r.lap_pairs << ',' << r.lap_difference << ',' << r.lap_difference_interval.lo << ',' << r.lap_difference_interval.hi << '\n';
  campaign::write_output(out / "racing_comparisons.csv", c.str());
}

namespace {

std::string settings_paragraph(const RacingSettings& o, const ReportContext& ctx) {
  const SamplerSizes& z = ctx.sizes;
  const DisturbanceSettings ds = disturbance_settings(o, 0);
  std::ostringstream md;
  md << "Plant: dynamic single-track car with Pacejka tyres and roll (`notebooks_cpp/racing/include/ccmkit/racing/autorally_plant.hpp`), "
     << fmt(1.0 / ctx.dt, 0) << " Hz. Controller model: " << ctx.model_note << ". Track: " << fmt(ctx.track_length, 1)
     << " m centre line, " << fmt(ctx.track_width, 1) << " m wide, tightest radius " << fmt(ctx.min_radius, 1) << " m. Cost: "
     << o.cost << " (slip limit " << o.slip_limit << " rad). Disturbances (drawn per seed): ";
  if (o.disturbances)
    md << ds.friction_patches << " friction patches of radius " << fmt(ds.patch_radius, 1) << " m (friction x " << ds.friction_min
       << " to " << ds.friction_max << "), lateral pushes of " << ds.push_accel_min << " to " << ds.push_accel_max << " m/s^2 for "
       << ds.push_duration << " s at " << fmt(ds.push_rate, 3) << " per second (Poisson)";
  else
    md << "none";
  md << ". Tube-MPPI and RMPPI use LQR (iLQG-style) tracking gains recomputed along the nominal trajectory every step.\n\n";
  md << "Back end: " << ctx.backend_note << ".\n\n";
  md << "Settings: " << z.samples << " samples, horizon " << z.horizon << " steps (" << fmt(z.horizon * ctx.dt, 2) << " s), lambda "
     << o.lambda << ", noise std (steering, throttle) = (" << o.steer_std << ", " << o.throttle_std << "), alpha " << z.alpha
     << ", RMPPI " << o.candidates << " candidates x " << z.candidate_samples << " samples, base seed " << o.seed << ".\n\n";
  const MarshalRules& m = kMarshal;
  md << "Campaign: seeds " << o.first_seed << " to " << o.first_seed + o.seeds - 1 << " (" << o.seeds
     << "); each seed draws its own disturbances and sampling noise, the same for every controller, and every controller "
        "drives "
     << o.warmup_laps << " warm-up lap(s) and " << o.laps << " timed lap(s) at each target speed from a rolling start. A run "
     << "fails when it crashes in a timed lap or does not finish within " << o.max_time_factor
     << " times the ideal time. Crash = leaving the track (cost map >= " << m.boundary << "), |roll| > " << m.roll_limit
     << " rad, or stranded (slower than " << m.slow_speed << " m/s for " << m.slow_time << " s, or more than "
     << fmt(m.wrong_way_angle * 180 / 3.141592653589793, 0) << " degrees off the driving direction for " << m.wrong_way_time
     << " s); the car is then put back on the centre line at " << m.reset_speed << " m/s and the lap goes on.\n\n";
  return md.str();
}

std::string table_one(const RaceTable& t, double dt) {
  std::ostringstream md;
  const int level = static_cast<int>(std::lround(100 * kLevel));
  md << "| Controller | Target (m/s) | Runs | Failed runs (" << level << "% Wilson) | Laps with a crash / laps | Mean lap time (s, "
     << level << "% CI) | Clean laps: mean (s) | Fastest (s) | Mean speed (m/s) | Top speed | Max slip (rad) | Nominal = real state "
     << "(% of steps) | Solve (ms, mean / max) |\n";
  md << "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : t.rows) {
    md << "| " << label(r.cell.controller) << " | " << fmt(r.cell.speed, 0) << " | " << r.runs << " | " << r.failures << " ("
       << pct(double(r.failures) / double(r.runs)) << ", " << "[" << pct(r.failure_interval.lo) << ", " << pct(r.failure_interval.hi)
       << "]) | " << r.laps_with_crash << " / " << r.laps << " | ";
    if (r.laps > 0)
      md << fmt(r.lap_mean) << " " << fmt_interval(r.lap_interval, 2) << " | " << (r.clean_laps ? fmt(r.clean_lap_mean) : "-")
         << " (" << r.clean_laps << ") | " << fmt(r.fastest) << " | " << fmt(r.speed_mean) << " ± " << fmt(r.speed_std) << " | "
         << fmt(r.top_speed) << " | " << fmt(r.max_slip);
    else
      md << "- | - | - | - | - | -";
    md << " | " << (r.cell.controller == "mppi" ? std::string("-") : pct(double(r.nominal_resets) * dt / std::max(r.sim_time, dt)))
       << " | " << fmt(r.solve_ms_mean) << " / " << fmt(r.solve_ms_max, 1) << " |\n";
  }
  return md.str();
}

std::string comparison_table(const RaceTable& t) {
  std::ostringstream md;
  md << "| Target (m/s) | A vs B | Failed runs A / B | Only A / only B failed | Difference of failure rates (A - B, CI) | "
        "Exact McNemar p | Seeds with laps | Mean lap time A - B (s, CI) |\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& c : t.comparisons) {
    md << "| " << fmt(c.speed, 0) << " | " << label(c.a) << " vs " << label(c.b) << " | " << c.failures.failures_a << " / "
       << c.failures.failures_b << " | " << c.failures.only_a << " / " << c.failures.only_b << " | " << pct(c.failures.difference)
       << " [" << pct(c.failures.difference_interval.lo) << ", " << pct(c.failures.difference_interval.hi) << "] | "
       << std::setprecision(3) << c.failures.p_value << " | " << c.lap_pairs << " | ";
    if (c.lap_pairs > 0)
      md << fmt(c.lap_difference, 2) << " " << fmt_interval(c.lap_difference_interval, 2);
    else
      md << "-";
    md << " |\n";
  }
  return md.str();
}

}  // namespace

std::string render_report(const RacingSettings& o, const ReportContext& ctx, const RaceTable& t) {
  std::ostringstream md;
  md << "# AutoRally-style racing (the paper's Table I in simulation) as a campaign\n\n";
  md << settings_paragraph(o, ctx);
  md << "## Table I\n\n" << table_one(t, ctx.dt) << "\n";
  const int level = static_cast<int>(std::lround(100 * kLevel));
  md << "Failed runs: runs with a crash in a timed lap or unfinished, with " << level
     << "% Wilson score intervals. Mean lap time over every timed lap (crash laps included: their time contains the reset), "
        "with a "
     << level << "% percentile bootstrap interval (" << kResamples
     << " resamples of the seeds' mean lap times); clean laps are the laps without a crash. Mean speed and its std over all "
        "timed samples (as in the paper). Nominal = real state: the share of steps in which Tube-MPPI reset its nominal "
        "state to the measured one, or RMPPI chose the real-state candidate (free energy at the real state within alpha = "
     << fmt(ctx.sizes.alpha, 0) << "); in those steps the controller samples as MPPI does.\n\n";
  md << "## Paired comparisons (the same seeds)\n\n" << comparison_table(t) << "\n";
  md << "Exact McNemar test (two-sided) on the seeds where exactly one of the two controllers failed; the difference of the "
        "failure rates with a "
     << level << "% paired bootstrap interval; mean lap time differences over the seeds where both completed timed laps, "
     << level << "% paired bootstrap. Not corrected for the number of comparisons. Per-run results: racing_runs.csv; tables: "
        "racing_table.csv, racing_comparisons.csv.\n\n";
  md << "Seeds: " << t.seeds << " in the records (" << ctx.computed << " raced by this process, " << ctx.reused
     << " read from <out>/campaign). Wall time of this process: " << fmt(ctx.wall_seconds, 1) << " s.\n\n";
  for (const auto& p : ctx.pngs) md << "![" << p << "](" << p << ")\n\n";
  return md.str();
}

std::string headline(const TableRow& r, const ReportContext& ctx) {
  const std::string lap = r.laps > 0 ? "mean lap " + fmt(r.lap_mean) + " s" : std::string("no timed laps");
  return label(r.cell.controller) + " at " + fmt(r.cell.speed, 0) + " m/s: " + std::to_string(r.failures) + " of " +
         std::to_string(r.runs) + " runs failed (" + pct(double(r.failures) / double(r.runs)) + ", 95% CI [" +
         pct(r.failure_interval.lo) + ", " + pct(r.failure_interval.hi) + "]), " + lap + " (" +
         ctx.executor_note + ", " + std::to_string(ctx.sizes.samples) + " samples, horizon " + std::to_string(ctx.sizes.horizon) +
         ")";
}

// ---------------------------------------------------------------- the first seed's traces

std::vector<std::string> trace_pngs(const RacingSettings& o) {
  std::vector<std::string> names;
  for (double v : o.speeds) names.push_back("racing_track_" + fmt(v, 0) + ".png");
  for (double v : o.speeds)
    for (const auto& c : o.controllers) names.push_back("racing_free_energy_" + c + "_" + fmt(v, 0) + ".png");
  return names;
}

namespace {

void write_series_csv(const RunResult& r, const fs::path& out) {
  AtomicOutputFile af((out / ("racing_" + r.controller + "_" + fmt(r.target_speed, 0) + ".csv")).string());
  std::ostream& f = af.stream();
  f << "t,px,py,yaw,roll,vx,vy,yaw_rate,steering,throttle,free_energy_real,free_energy_nominal,candidate,nominal_reset,crash,lap,"
       "solve_ms\n";
  f << std::setprecision(7);
  for (const auto& s : r.samples) {
    f << s.t;
    for (int i = 0; i < 7; ++i) f << ',' << s.x(i);
    f << ',' << s.u(0) << ',' << s.u(1) << ',' << s.f_real << ',' << s.f_nominal << ',' << s.candidate << ',' << int(s.nominal_reset)
      << ',' << int(s.crashed) << ',' << s.lap << ',' << s.solve_ms << '\n';
  }
  af.commit();
}

std::vector<PlotSeries> track_outline(const Track& track) {
  PlotSeries inner{"boundary", {}, {}, "lines lc rgb 'black' lw 1"}, outer{"", {}, {}, "lines lc rgb 'black' lw 1"},
      centre{"centre line", {}, {}, "lines lc rgb 'gray' dt 2"};
  for (std::size_t k = 0; k <= track.points().size(); ++k) {
    const double s = track.length() * static_cast<double>(k) / static_cast<double>(track.points().size());
    const Eigen::Vector2d p = track.position(s);
    const double h = track.heading(s);
    const Eigen::Vector2d n(-std::sin(h), std::cos(h));
    centre.x.push_back(p.x());
    centre.y.push_back(p.y());
    inner.x.push_back(p.x() + track.half_width() * n.x());
    inner.y.push_back(p.y() + track.half_width() * n.y());
    outer.x.push_back(p.x() - track.half_width() * n.x());
    outer.y.push_back(p.y() - track.half_width() * n.y());
  }
  return {inner, outer, centre};
}

}  // namespace

std::vector<std::string> write_traces(const std::vector<RunResult>& runs, const Track& track, const RacingSettings& o,
                                      const fs::path& out) {
  std::vector<std::string> pngs;
  for (const auto& r : runs) write_series_csv(r, out);
  if (!o.plots) return pngs;
  for (double v : o.speeds) {
    std::vector<PlotSeries> series = track_outline(track);
    for (const auto& r : runs) {
      if (r.target_speed != v) continue;
      PlotSeries line{label(r.controller), {}, {}, "lines lw 1"};
      for (std::size_t i = 0; i < r.samples.size(); i += 2) {
        line.x.push_back(r.samples[i].x(0));
        line.y.push_back(r.samples[i].x(1));
      }
      series.push_back(std::move(line));
    }
    PlotSettings ps;
    ps.title = "Driven lines of seed " + std::to_string(o.first_seed) + " at target speed " + fmt(v, 0) + " m/s";
    ps.xlabel = "x [m]";
    ps.ylabel = "y [m]";
    ps.equal_axes = true;
    const std::string png = "racing_track_" + fmt(v, 0) + ".png";
    if (write_png((out / png).string(), series, ps)) pngs.push_back(png);
  }
  for (const auto& r : runs) {
    PlotSeries real{"F_MC(real)", {}, {}, "lines lw 1"}, nom{"F_MC(nominal)", {}, {}, "lines lw 1"};
    for (const auto& s : r.samples) {
      real.x.push_back(s.t);
      real.y.push_back(s.f_real);
      nom.x.push_back(s.t);
      nom.y.push_back(s.f_nominal);
    }
    PlotSettings ps;
    ps.title = label(r.controller) + " free energy, seed " + std::to_string(o.first_seed) + ", target " + fmt(r.target_speed, 0) + " m/s";
    ps.xlabel = "t [s]";
    ps.ylabel = "free energy";
    ps.height = 500;
    const std::string png = "racing_free_energy_" + r.controller + "_" + fmt(r.target_speed, 0) + ".png";
    if (write_png((out / png).string(), {real, nom}, ps)) pngs.push_back(png);
  }
  return pngs;
}

}  // namespace ccmkit::racing::detail
