#include "controller_comparison/controller_comparison.hpp"

#include <array>
#include <chrono>
#include <cmath>
#include <exception>
#include <iostream>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <utility>

#include "ccmkit/rmppi/rmppi.hpp"
#include "ccmkit/systems/systems.hpp"
#include "backend.hpp"
#include "controller_comparison/comparison_loop.hpp"
#include "report.hpp"
#include "rmppi_setups.hpp"
#include "statistics.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed metric files are read from the source tree)"
#endif

namespace ccmkit::notebooks {

namespace {

using comparison::Cell;
using comparison::CircleTask;
using comparison::Disturbance;
using comparison::Kind;
using comparison::kCandidates;
using comparison::kKinds;
using comparison::name_of;
using comparison::RegulationTask;
using comparison::RunResult;
using comparison::Setting;

// ---------------------------------------------------------------- back ends

// The CPU back end: rmppi::Mppi / TubeMppi / Rmppi in double, one thread each.
template <class Task>
RunResult run_cpu_controller(Kind kind, const Task& task, const rmppi::Settings<double, Task::Model::kNU>& s,
                             const Disturbance& d, std::uint64_t seed) {
  using Model = typename Task::Model;
  using Cost = typename Task::Cost;
  using Ilqg = rmppi::IlqgTrackingFeedback<Model>;
  if (kind == Kind::kMppi) {
    rmppi::Mppi<Model, Cost> c(task.model, task.cost, s);
    return comparison::closed_loop(task, c, s, d, seed);
  }
  if (kind == Kind::kTube) {
    rmppi::TubeMppi<Model, Cost, Ilqg> c(task.model, task.cost, s, task.ilqg());
    return comparison::closed_loop(task, c, s, d, seed);
  }
  if (kind == Kind::kRmppiIlqg) {
    rmppi::Rmppi<Model, Cost, Ilqg> c(task.model, task.cost, s, task.ilqg());
    return comparison::closed_loop(task, c, s, d, seed);
  }
  auto sc = s;
  set_ccm_lemma3(sc, task.ccm.metric(), task.model.dt);  // certified gamma for the Lemma 3 terms
  rmppi::Rmppi<Model, Cost, rmppi::FixedFeedback<typename Task::Ccm>> c(task.model, task.cost, sc,
                                                                        rmppi::FixedFeedback<typename Task::Ccm>{task.ccm});
  return comparison::closed_loop(task, c, sc, d, seed);
}

GpuProbe probe_gpu_backend() {
#if defined(CCMKIT_NOTEBOOK_CUDA)
  constexpr std::size_t host_layout = comparison::layout_signature();
  if (comparison::gpu_layout_signature() != host_layout) {
    // A build problem (the host compiler and nvcc disagree on the layout of the shared types).
    GpuProbe p;
    p.built = true;
    p.why = "controller_comparison.cpp and controller_comparison_gpu.cu were compiled with different layouts of the shared types";
    return p;
  }
  return comparison::gpu_probe();
#else
  return no_gpu_build();
#endif
}

// ---------------------------------------------------------------- outputs

// Per setting: the seed-0 trace of every controller (padded with its last value after a stop).
void write_traces(const std::vector<Cell>& cells, const std::vector<Setting>& settings, bool distance, double dt,
                  const std::string& prefix, const std::string& title, const std::string& ylabel, bool log_y,
                  const std::filesystem::path& out, MarkdownReport& report) {
  for (const Setting& st : settings) {
    std::vector<std::string> cols{"t"};
    std::vector<const std::vector<double>*> series;
    for (const auto& c : cells)
      if (c.setting == st.name) {
        cols.push_back(c.controller);
        series.push_back(distance ? &c.distance : &c.free_energy);
      }
    std::size_t len = 0;
    for (const auto* s : series) len = std::max(len, s->size());
    CsvTable t(cols);
    for (std::size_t k = 0; k < len; ++k) {
      std::vector<double> row{double(k) * dt};
      for (const auto* s : series) row.push_back(s->empty() ? 0.0 : (*s)[std::min(k, s->size() - 1)]);
      t.add_row(row);
    }
    const std::string base = prefix + st.name;
    const auto csv = out / (base + ".csv");
    t.write(csv);
    std::vector<PlotSeries> ps;
    for (std::size_t i = 1; i < cols.size(); ++i) ps.push_back({csv, 1, int(i) + 1, cols[i], "lines"});
    if (plot_png(out / (base + ".png"), ps, {title + ", " + st.name + " (seed 0)", "t [s]", ylabel, log_y}))
      report.image(title + " " + st.name, base + ".png");
  }
}

// The RMPPI candidate histograms (one column per setting and RMPPI variant).
bool write_histogram(const std::vector<Cell>& cells, const std::filesystem::path& csv, const std::filesystem::path& png,
                     const std::string& title) {
  std::vector<std::string> cols{"candidate"};
  std::vector<const Cell*> rm;
  for (const auto& c : cells)
    if (c.controller == std::string(name_of(Kind::kRmppiIlqg)) || c.controller == std::string(name_of(Kind::kRmppiCcm))) {
      cols.push_back(c.setting + (c.controller == std::string(name_of(Kind::kRmppiCcm)) ? "_ccm" : "_ilqg"));
      rm.push_back(&c);
    }
  CsvTable h(cols);
  for (int i = 0; i < kCandidates; ++i) {
    std::vector<double> row{double(i)};
    for (const auto* c : rm) row.push_back(double(c->candidates[static_cast<std::size_t>(i)]));
    h.add_row(row);
  }
  h.write(csv);
  std::vector<PlotSeries> ps;
  for (std::size_t i = 1; i < cols.size(); ++i) ps.push_back({csv, 1, int(i) + 1, cols[i], "linespoints"});
  return plot_png(png, ps,
                  {title + ": chosen nominal candidate (0 = x*_{t-1}, 4 = propagated x*_t, 8 = x_t)", "candidate",
                   "count over all steps and seeds", false});
}

std::string disturbance_label(const Setting& st, const char* kick_unit) {
  return st.name + " (noise x" + format_number(st.disturbance.noise_ratio, 3) + ", kicks " +
         format_number(st.disturbance.kick_std, 2) + kick_unit + ")";
}

// The metric file as the report names it: the committed one relative to the source tree.
std::string shown_metric(const std::string& override_path, const std::string& file_name) {
  return override_path.empty() ? "offline/metrics/" + file_name + " (committed)" : override_path;
}

int failures_of(const std::vector<Cell>& cells, const std::string& setting, Kind kind) {
  for (const auto& c : cells)
    if (c.setting == setting && c.controller == std::string(name_of(kind))) return c.failures;
  return -1;
}

void check(const ControllerComparisonSettings& s) {
  const auto bad = [](const std::string& name, double v, const char* expected) {
    throw std::invalid_argument("controller_comparison: " + name + " = " + format_number(v) + "; expected " + expected);
  };
  if (s.seeds < 1) bad("seeds", s.seeds, ">= 1");
  if (s.executor != "simd" && s.executor != "scalar")
    throw std::invalid_argument("controller_comparison: executor = '" + s.executor + "'; expected simd or scalar");
#if !defined(CCMKIT_HAVE_XSIMD)
  if (s.executor == "simd")
    throw std::invalid_argument("controller_comparison: executor = 'simd', but this build has no xsimd (the batched "
                                "executor); use --executor scalar or install libxsimd-dev");
#endif
  if (s.threads < 1) bad("threads", s.threads, ">= 1");
  if (!s.double_integrator && !s.manchester) bad("double_integrator + manchester (parts run)", 0, "at least one part");
  if (s.steps < 1) bad("steps", s.steps, ">= 1");
  if (!(s.noise_ratio >= 0)) bad("noise_ratio", s.noise_ratio, ">= 0");
  if (!(s.harder_noise_ratio >= 0)) bad("harder_noise_ratio", s.harder_noise_ratio, ">= 0");
  if (!(s.kick_std >= 0)) bad("kick_std", s.kick_std, ">= 0");
  if (!(s.harder_kick_std >= 0)) bad("harder_kick_std", s.harder_kick_std, ">= 0");
  if (s.kick_period < 0) bad("kick_period", s.kick_period, ">= 0");
  if (s.m3_steps < 1) bad("m3_steps", s.m3_steps, ">= 1");
  if (!(s.m3_initial_box > 0)) bad("m3_initial_box", s.m3_initial_box, "> 0");  // and inside the region: checked on load
  if (!(s.m3_sigma > 0)) bad("m3_sigma", s.m3_sigma, "> 0");
  if (!(s.m3_goal_radius > 0)) bad("m3_goal_radius", s.m3_goal_radius, "> 0");
  if (!(s.m3_noise_ratio >= 0)) bad("m3_noise_ratio", s.m3_noise_ratio, ">= 0");
  if (!(s.m3_harder_noise_ratio >= 0)) bad("m3_harder_noise_ratio", s.m3_harder_noise_ratio, ">= 0");
  if (!(s.m3_kick_std >= 0)) bad("m3_kick_std", s.m3_kick_std, ">= 0");
  if (!(s.m3_harder_kick_std >= 0)) bad("m3_harder_kick_std", s.m3_harder_kick_std, ">= 0");
  if (s.m3_kick_period < 0) bad("m3_kick_period", s.m3_kick_period, ">= 0");
  // samples, horizon and candidate_samples (both parts) are validated by rmppi::validate().
}

const std::vector<std::string> kFailureHeader{"task", "setting", "MPPI", "Tube-MPPI", "RMPPI-iLQG", "RMPPI-CCM"};

std::string percent(double v) { return format_number(100 * v, 3) + "%"; }
std::string percent_points(double v) { return format_number(100 * v, 3) + " pp"; }
// (ostringstream rather than "[" + std::string: GCC 12's -Wrestrict false positive on the latter.)
std::string bracket(const std::string& lo, const std::string& hi) {
  std::ostringstream o;
  o << '[' << lo << ", " << hi << ']';
  return o.str();
}
std::string bracket(const Interval& i, int digits) { return bracket(format_number(i.lo, digits), format_number(i.hi, digits)); }
// "3 / 20 (15%, [5.24%, 36%])"
std::string failures_with_interval(int failures, int seeds) {
  const Interval w = wilson_interval(failures, seeds);
  std::ostringstream o;
  o << failures << " / " << seeds << " (" << percent(double(failures) / seeds) << ", " << bracket(percent(w.lo), percent(w.hi)) << ")";
  return o.str();
}
// Bootstrap interval of the mean of the finite values (nan when there are none).
Interval finite_mean_interval(const std::vector<double>& values, std::uint64_t seed) {
  std::vector<double> v;
  for (double x : values)
    if (std::isfinite(x)) v.push_back(x);
  if (v.empty()) return {std::nan(""), std::nan("")};
  return bootstrap_mean_interval(v, 2000, seed);
}

std::string names_of(const std::vector<Setting>& settings) {
  std::string s;
  for (std::size_t i = 0; i < settings.size(); ++i) s += (i ? ", " : "") + std::to_string(i) + " = " + settings[i].name;
  return s;
}

// The settings of `all` named in `names` (in the order of `all`).
std::vector<Setting> select_settings(const std::vector<Setting>& all, const std::vector<std::string>& names, const char* what) {
  if (names.empty()) throw std::invalid_argument(std::string("controller_comparison: ") + what + " is empty; expected at least one setting");
  for (const auto& n : names) {
    bool known = false;
    for (const auto& st : all) known = known || st.name == n;
    if (!known) {
      std::string list;
      for (const auto& st : all) list += (list.empty() ? "" : ", ") + st.name;
      throw std::invalid_argument(std::string("controller_comparison: ") + what + " names '" + n + "'; expected some of " + list);
    }
  }
  std::vector<Setting> out;
  for (const auto& st : all)
    if (std::find(names.begin(), names.end(), st.name) != names.end()) out.push_back(st);
  return out;
}

// Hash of a file's bytes (the metric a campaign's records were computed with).
std::string file_hash(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("controller_comparison: cannot read '" + path + "'");
  std::uint64_t h = 1469598103934665603ull;
  for (char c; in.get(c);) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return std::to_string(h);
}

// ---------------------------------------------------------------- per-seed records
// A seed's record: for every run (cells' order) its 16 scalar results; seed 0 adds every run's traces
// (length, then values). Doubles exactly (campaign::exact), so decoding gives the same bits.
constexpr std::size_t kRunFields = 8 + kCandidates;

std::string encode_seed(const std::vector<RunResult>& runs, bool traces) {
  std::string s;
  const auto put = [&s](const std::string& f) {
    if (!s.empty()) s += ' ';
    s += f;
  };
  for (const auto& r : runs) {
    put(std::to_string(int(r.failed)));
    put(std::to_string(r.crashed_steps));
    put(std::to_string(int(r.left_region)));
    put(std::to_string(int(r.not_regulated)));
    put(campaign::exact(r.performance));
    put(campaign::exact(r.regulation_time));
    put(std::to_string(r.spikes));
    put(std::to_string(int(r.finite)));
    for (long c : r.candidates) put(std::to_string(c));
  }
  if (traces)
    for (const auto& r : runs)
      for (const auto* v : {&r.free_energy, &r.distance}) {
        put(std::to_string(v->size()));
        for (double x : *v) put(campaign::exact(x));
      }
  return s;
}

std::vector<RunResult> decode_seed(const std::string& text, std::size_t n_runs, bool traces, long long seed) {
  const auto f = campaign::fields_of(text);
  std::size_t i = 0;
  const auto need = [&](std::size_t k) {
    if (i + k > f.size())
      throw std::runtime_error("controller_comparison: the record of seed " + std::to_string(seed) + " has " +
                               std::to_string(f.size()) + " fields; expected more (a record of other settings?)");
  };
  const auto integer = [&]() { return campaign::parse_integer(f[i++]); };
  const auto real = [&]() { return campaign::parse_double(f[i++]); };
  std::vector<RunResult> runs(n_runs);
  need(n_runs * kRunFields);
  for (auto& r : runs) {
    r.failed = integer() != 0;
    r.crashed_steps = static_cast<int>(integer());
    r.left_region = integer() != 0;
    r.not_regulated = integer() != 0;
    r.performance = real();
    r.regulation_time = real();
    r.spikes = static_cast<int>(integer());
    r.finite = integer() != 0;
    for (long& c : r.candidates) c = static_cast<long>(integer());
  }
  if (traces)
    for (auto& r : runs)
      for (auto* v : {&r.free_energy, &r.distance}) {
        need(1);
        const auto len = static_cast<std::size_t>(integer());
        need(len);
        for (std::size_t k = 0; k < len; ++k) v->push_back(real());
      }
  if (i != f.size())
    throw std::runtime_error("controller_comparison: the record of seed " + std::to_string(seed) + " has " +
                             std::to_string(f.size()) + " fields; expected " + std::to_string(i));
  return runs;
}

void add_failure_rows(const std::string& task, const std::vector<Cell>& cells, const std::vector<Setting>& settings,
                      std::vector<std::vector<std::string>>& rows) {
  for (const Setting& st : settings) {
    std::vector<std::string> row{task, st.name};
    for (Kind k : kKinds) row.push_back(failures_with_interval(failures_of(cells, st.name, k), cells.front().seeds));
    rows.push_back(row);
  }
}

}  // namespace

ComparisonSizes comparison_sizes(const ControllerComparisonSettings& s, bool gpu) {
  ComparisonSizes z = gpu ? kComparisonGpuDefaults : kComparisonCpuDefaults;
  if (s.samples) z.samples = *s.samples;
  if (s.horizon) z.horizon = *s.horizon;
  if (s.candidate_samples) z.candidate_samples = *s.candidate_samples;
  if (s.m3_samples) z.m3_samples = *s.m3_samples;
  if (s.m3_horizon) z.m3_horizon = *s.m3_horizon;
  if (s.m3_candidate_samples) z.m3_candidate_samples = *s.m3_candidate_samples;
  return z;
}

bool controller_comparison_gpu_available(std::string* why) {
  const GpuProbe p = probe_gpu_backend();
  if (!p.available && why) *why = p.why;
  return p.available;
}

ProgramSummary run_controller_comparison(const ControllerComparisonSettings& cs, const std::filesystem::path& out) {
  check(cs);
  const campaign::Communicator& comm = cs.run.comm ? *cs.run.comm : campaign::single_process();
  const bool talk = comm.rank() == 0;  // -q silences the progress line only
  const Backend backend = choose_backend("controller_comparison", cs.backend, probe_gpu_backend());
#if defined(CCMKIT_HAVE_XSIMD)
  if (!backend.gpu && cs.executor == "simd" && comparison::simd_layout_signature() != comparison::layout_signature())
    throw std::logic_error("controller_comparison: controller_comparison.cpp and controller_comparison_simd.cpp were "
                           "compiled with different layouts of the shared types (Eigen's alignment settings)");
#endif
  const ComparisonSizes z = comparison_sizes(cs, backend.gpu);
  const std::string backend_note =
      backend.gpu ? "GPU, " + backend.device +
                        " (rmppi::cuda::GpuMppi / GpuTubeMppi / GpuRmppi in float; iLQG gains recomputed on the device; "
                        "host threads run seeds in parallel)"
                  : cs.executor == "simd"
                      ? "CPU, batched SIMD executor (rmppi::BatchedMppi / BatchedTubeMppi / BatchedRmppi in float, two SIMD "
                        "batches of samples per rollout call, one thread per controller; threads and processes run seeds in parallel)"
                      : "CPU, scalar executor (rmppi::Mppi / TubeMppi / Rmppi in double, one thread per controller; "
                        "threads and processes run seeds in parallel)";
  if (talk)
    std::cout << "ccmkit_controller_comparison: back end " << backend_note << "; chosen by " << backend.reason << "\n"
              << "ccmkit_controller_comparison: circle " << z.samples << " samples x " << z.horizon << " steps, RMPPI 9 x "
              << z.candidate_samples << "; Manchester-3 " << z.m3_samples << " samples x " << z.m3_horizon
              << " steps, RMPPI 9 x " << z.m3_candidate_samples << "; " << cs.threads << " thread(s) per process, "
              << comm.size() << " process(es)\n";

  // ---------------------------------------------------------------- the two tasks
  std::vector<Setting> di_settings, m3_settings;
  std::vector<CircleTask> di_tasks;
  std::vector<RegulationTask> m3_tasks;
  rmppi::Settings<double, 2> di_s0;
  rmppi::Settings<double, 1> m3_s0;
  std::string di_path, m3_path;
  double di_lambda = 0, di_cond = 0, m3_lambda = 0, m3_cond = 0, box = 0;
  CircleTask::Model di_model;
  di_model.dt = 0.02;
  RegulationTask::Model m3_model;
  m3_model.dt = 0.05;
  if (cs.double_integrator) {
    di_settings = select_settings({{"standard", false, {cs.noise_ratio, cs.kick_std, cs.kick_period}},
                                   {"robust", true, {cs.noise_ratio, cs.kick_std, cs.kick_period}},
                                   {"robust_harder", true, {cs.harder_noise_ratio, cs.harder_kick_std, cs.kick_period}}},
                                  cs.circle_settings, "circle_settings");
    di_path = metric_path(CCMKIT_SOURCE_DIR, cs.double_integrator_metric, "double_integrator.json");
    const auto metric = load_metric<CircleTask::Sys, 1>(di_path);
    // Constant metric: the geodesic is the straight line and the two-node Clenshaw-Curtis rule
    // integrates its constant speed exactly, so degree 1 with 2 nodes is exact (and the cheapest).
    if (!metric.is_constant()) throw std::invalid_argument("controller_comparison: the double-integrator metric " + di_path +
                                                            " is not constant; this program expects a constant metric");
    di_lambda = double(metric.lambda);
    di_cond = double(metric.w_upper / metric.w_lower);
    ccm::GeodesicSettings straight;
    straight.degree = 1;
    straight.nodes = 2;
    const auto ccm_fb = unsaturated_ccm_feedback<CircleTask::Sys, 1>(metric, straight);
    rmppi::CircleCost<double> cost0;
    cost0.robust = true;
    di_s0 = sampler_settings<2>(z.samples, z.horizon, z.candidate_samples, 5.0, 0.5, 5.0, 1);
    di_s0.alpha = 2000.0;  // above the steady-state free energy of this task (about 300-1500 with these weights)
    di_s0.lemma3.lipschitz_running = cost0.robust_lipschitz_bound(6.0, 1.0);
    di_s0.lemma3.lipschitz_terminal = cost0.terminal_weight * di_s0.lemma3.lipschitz_running;
    rmppi::validate(di_s0);
    for (const Setting& st : di_settings) {
      CircleTask t{di_model, rmppi::CircleCost<double>{}, ccm_fb, cs.steps, di_path, straight};
      t.cost.robust = st.robust;
      di_tasks.push_back(t);
    }
  }
  const double state_weight = 10.0;
  if (cs.manchester) {
    m3_settings = select_settings({{"standard", false, {cs.m3_noise_ratio, cs.m3_kick_std, cs.m3_kick_period}},
                                   {"harder", false, {cs.m3_harder_noise_ratio, cs.m3_harder_kick_std, cs.m3_kick_period}}},
                                  cs.m3_settings, "m3_settings");
    m3_path = metric_path(CCMKIT_SOURCE_DIR, cs.manchester_metric, "manchester3.json");
    const auto metric = load_metric<RegulationTask::Sys, 8>(m3_path);
    m3_lambda = double(metric.lambda);
    m3_cond = double(metric.w_upper / metric.w_lower);
    RegulationTask::Cost cost;
    // q = phi = 5 |x|^2 with lambda = 1 and Sigma = m3_sigma: the sampling's control penalty
    // lambda / (2 Sigma) u^2 (5 u^2 at Sigma = 0.1) balances the state cost; with lambda = 10 and Q = I
    // the control penalty dominated and every controller stayed near u = 0.
    cost.Q = state_weight * Mat<double, 3, 3>::Identity();
    cost.Qf = cost.Q;
    m3_s0 = sampler_settings<1>(z.m3_samples, z.m3_horizon, z.m3_candidate_samples, 1.0, cs.m3_sigma, 20.0, 1);
    m3_s0.alpha = 500.0;
    // L_q = L_phi: |grad q| = |Q e| <= 10 sqrt(3) * 10 on the certified box |x_i| <= 10.
    box = std::min(-metric.region_lower.maxCoeff(), metric.region_upper.minCoeff());
    if (!(cs.m3_initial_box < box))
      throw std::invalid_argument("controller_comparison: m3_initial_box = " + format_number(cs.m3_initial_box) +
                                  "; expected < " + format_number(box) + ", the certified region of " + m3_path);
    m3_s0.lemma3.lipschitz_running = state_weight * std::sqrt(3.0) * box;
    m3_s0.lemma3.lipschitz_terminal = m3_s0.lemma3.lipschitz_running;
    rmppi::validate(m3_s0);
    // Geodesic to a relative energy error of about 1e-6 (one Newton step fewer than the default
    // 1e-12; the correction k changes by about 0.2%): the geodesics dominate the run time.
    ccm::GeodesicSettings geodesic;
    geodesic.tolerance = 1e-6;
    const RegulationTask task0{m3_model,     cost, unsaturated_ccm_feedback<RegulationTask::Sys, 8>(metric, geodesic),
                               cs.m3_steps,  cs.m3_initial_box, cs.m3_goal_radius,
                               std::max(1, static_cast<int>(std::lround(1.0 / m3_model.dt))), m3_path, geodesic};
    m3_tasks.assign(m3_settings.size(), task0);
  }

  // ---------------------------------------------------------------- the campaign over seeds
  // Every setting that changes a seed's runs (not the seed range, threads or processes).
  std::ostringstream fp;
  fp << "controller_comparison v1 backend " << (backend.gpu ? "gpu " + backend.device : "cpu " + cs.executor) << " seed " << cs.seed
     << " sizes " << z.samples << " " << z.horizon << " " << z.candidate_samples << " " << z.m3_samples << " " << z.m3_horizon
     << " " << z.m3_candidate_samples;
  if (cs.double_integrator) {
    fp << " circle " << cs.steps << " metric " << file_hash(di_path);
    for (const auto& st : di_settings)
      fp << " " << st.name << " " << campaign::exact(st.disturbance.noise_ratio) << " " << campaign::exact(st.disturbance.kick_std)
         << " " << st.disturbance.kick_period;
  }
  if (cs.manchester) {
    fp << " m3 " << cs.m3_steps << " metric " << file_hash(m3_path) << " " << campaign::exact(cs.m3_sigma) << " "
       << campaign::exact(cs.m3_initial_box) << " " << campaign::exact(cs.m3_goal_radius);
    for (const auto& st : m3_settings)
      fp << " " << st.name << " " << campaign::exact(st.disturbance.noise_ratio) << " " << campaign::exact(st.disturbance.kick_std)
         << " " << st.disturbance.kick_period;
  }
  const auto runner = [&](Kind kind, const auto& task, const auto& s, const Disturbance& d, std::uint64_t seed) {
#if defined(CCMKIT_NOTEBOOK_CUDA)
    if (backend.gpu) return comparison::run_one_gpu(kind, task, s, d, seed);
#endif
    if (backend.gpu) throw std::logic_error("controller_comparison: GPU back end chosen in a build without it");
#if defined(CCMKIT_HAVE_XSIMD)
    if (cs.executor == "simd") return comparison::run_one_simd(kind, task, s, d, seed);
#endif
    return run_cpu_controller(kind, task, s, d, seed);
  };
  // One seed: every selected setting x controller of both tasks (in the order of the cells), then
  // for seed 0 the traces of every run.
  const auto work = [&](long long seed) {
    std::vector<RunResult> runs;
    for (std::size_t si = 0; si < di_settings.size(); ++si)
      for (Kind kind : kKinds)
        runs.push_back(comparison::run_seed(kind, di_tasks[si], di_s0, di_settings[si].disturbance, cs.seed, seed, runner));
    for (std::size_t si = 0; si < m3_settings.size(); ++si)
      for (Kind kind : kKinds)
        runs.push_back(comparison::run_seed(kind, m3_tasks[si], m3_s0, m3_settings[si].disturbance, cs.seed, seed, runner));
    return encode_seed(runs, seed == 0);
  };
  campaign::CampaignSettings camp;
  camp.seeds = {cs.first_seed, cs.first_seed + cs.seeds};
  camp.threads = cs.threads;
  camp.control = cs.run;
  const auto t0 = std::chrono::steady_clock::now();
  const campaign::CampaignResult result = campaign::run_campaign(camp, out / "campaign", "controller_comparison", fp.str(), work);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ProgramSummary sum;
  sum.name = "controller_comparison";
  if (!result.writes_outputs) {
    sum.report = out / "campaign";
    sum.headlines.push_back("controller_comparison " +
                            (cs.run.shard ? "shard " + std::to_string(cs.run.shard->index) + "/" + std::to_string(cs.run.shard->count)
                                          : "rank " + std::to_string(comm.rank())) +
                            ": " + std::to_string(result.computed) + " seed(s) run, " + std::to_string(result.reused) +
                            " from records, in " + format_number(wall, 3) + " s; records in " + (out / "campaign").string());
    return sum;
  }
  const std::size_t n_runs = (di_settings.size() + m3_settings.size()) * kKinds.size();
  std::vector<std::vector<RunResult>> by_run(n_runs);  // [run index][seed position]
  const RunResult* none = nullptr;
  std::vector<RunResult> seed0;
  for (const auto& rec : result.records) {
    auto runs = decode_seed(rec.text, n_runs, rec.seed == 0, rec.seed);
    for (std::size_t k = 0; k < n_runs; ++k) by_run[k].push_back(runs[k]);
    if (rec.seed == 0) seed0 = std::move(runs);
  }
  const auto cells_of = [&](std::size_t first_run, const std::vector<Setting>& settings, bool inside_only) {
    std::vector<Cell> cells;
    for (std::size_t si = 0; si < settings.size(); ++si)
      for (std::size_t ki = 0; ki < kKinds.size(); ++ki) {
        const std::size_t k = first_run + si * kKinds.size() + ki;
        cells.push_back(comparison::aggregate_cell(settings[si].name, kKinds[ki], by_run[k], inside_only,
                                                   seed0.empty() ? none : &seed0[k]));
      }
    return cells;
  };
  const std::vector<Cell> di_cells = cells_of(0, di_settings, false);
  const std::vector<Cell> m3_cells = cells_of(di_settings.size() * kKinds.size(), m3_settings, true);
  if (talk)
    std::cout << "ccmkit_controller_comparison: " << result.records.size() << " seeds (" << result.computed << " run here, "
              << result.reused << " from records) in " << format_number(wall, 4) << " s\n";

  // ---------------------------------------------------------------- outputs
  std::filesystem::create_directories(out);
  MarkdownReport report("MPPI vs Tube-MPPI vs RMPPI (iLQG and CCM feedback): circle task and Manchester-3 regulation");
  report.paragraph("Back end: " + backend_note + "; chosen by " + backend.reason +
                   ". The plant, its noise and kicks and every measurement are simulated in double on the host.");
  const std::string seeds_text = std::to_string(cs.seeds) + " seeds (indices " + std::to_string(camp.seeds.begin) + " to " +
                                 std::to_string(camp.seeds.end - 1) + ", base seed " + std::to_string(cs.seed) + ")";
  report.paragraph("Every controller runs " + seeds_text +
                   " per setting, the same seeds for every controller. Tube-MPPI and RMPPI-iLQG use iLQG tracking gains "
                   "recomputed along the nominal every step; RMPPI-CCM uses the min-norm CCM law of the committed "
                   "certified metric (through rmppi::FixedFeedback; the geodesic is solved in every rollout step). A "
                   "free-energy spike is a step where the free energy F_MC of the real state exceeds the threshold alpha "
                   "(the same alpha that drives the Tube-MPPI reset and the RMPPI candidate choice).");
  report.paragraph("Statistics: failure rates with 95% Wilson score intervals; mean speed and final distance with 95% "
                   "percentile bootstrap intervals (2000 resamples of the seeds); controllers compared on the same seeds "
                   "by the exact McNemar test (two-sided, on the seeds where exactly one of the two failed) and a 95% "
                   "paired bootstrap interval of the difference of the failure rates (comparisons.csv). The intervals are "
                   "per cell, not corrected for the number of comparisons. Per-seed results: runs.csv.");
  std::vector<std::vector<std::string>> failure_rows;
  bool finite = true;
  std::ostringstream runs_csv, comparisons_csv;
  runs_csv << "task,setting,controller,seed,failed,crashed_steps,left_region,not_regulated,performance,regulation_time,spikes,finite\n";
  comparisons_csv << "task,setting,controller_a,controller_b,seeds,failures_a,failures_b,only_a,only_b,difference,difference_lo,"
                     "difference_hi,mcnemar_p\n";
  const auto add_runs = [&](int task, std::size_t first_run, const std::vector<Setting>& settings) {
    for (std::size_t si = 0; si < settings.size(); ++si)
      for (std::size_t ki = 0; ki < kKinds.size(); ++ki) {
        const auto& runs = by_run[first_run + si * kKinds.size() + ki];
        for (std::size_t j = 0; j < runs.size(); ++j) {
          const RunResult& r = runs[j];
          runs_csv << task << "," << si << "," << ki << "," << result.records[j].seed << "," << int(r.failed) << ","
                   << r.crashed_steps << "," << int(r.left_region) << "," << int(r.not_regulated) << ","
                   << campaign::exact(r.performance) << "," << campaign::exact(r.regulation_time) << "," << r.spikes << ","
                   << int(r.finite) << "\n";
        }
      }
  };
  // The paired comparisons of one task: every controller against MPPI, and RMPPI-CCM against RMPPI-iLQG.
  const auto add_comparisons = [&](int task, const std::string& task_name, std::size_t first_run,
                                   const std::vector<Setting>& settings, MarkdownReport& rep) {
    const std::array<std::pair<std::size_t, std::size_t>, 4> pairs{{{1, 0}, {2, 0}, {3, 0}, {3, 2}}};
    std::vector<std::vector<std::string>> rows;
    for (std::size_t si = 0; si < settings.size(); ++si)
      for (const auto& [a, b] : pairs) {
        const auto failed = [&](std::size_t ki) {
          std::vector<bool> f;
          for (const auto& r : by_run[first_run + si * kKinds.size() + ki]) f.push_back(r.failed);
          return f;
        };
        const auto c = paired_failure_comparison(failed(a), failed(b), 2000, 1 + 7919ull * si + 31 * a + b);
        comparisons_csv << task << "," << si << "," << a << "," << b << "," << c.seeds << "," << c.failures_a << ","
                        << c.failures_b << "," << c.only_a << "," << c.only_b << "," << campaign::exact(c.difference) << ","
                        << campaign::exact(c.difference_interval.lo) << "," << campaign::exact(c.difference_interval.hi) << ","
                        << campaign::exact(c.p_value) << "\n";
        rows.push_back({settings[si].name, std::string(name_of(kKinds[a])) + " - " + name_of(kKinds[b]),
                        std::to_string(c.failures_a) + " / " + std::to_string(c.failures_b),
                        std::to_string(c.only_a) + " / " + std::to_string(c.only_b), percent_points(c.difference),
                        bracket(percent_points(c.difference_interval.lo), percent_points(c.difference_interval.hi)),
                        format_number(c.p_value, 3)});
      }
    rep.heading("Paired comparisons, " + task_name, 3);
    rep.table({"setting", "A - B", "failures A / B", "only A failed / only B failed", "failure-rate difference",
               "95% paired bootstrap", "exact McNemar p"},
              rows);
  };

  // ================================================================ double-integrator circle task
  if (cs.double_integrator) {
    report.heading("Double-integrator circle task");
    report.paragraph("Double integrator (Euler, dt = 0.02 s) tracking a circle of radius 2 m counter-clockwise at 2 m/s; a "
                     "run fails when it leaves the annulus [1.675, 2.325] m at any step. Each controller: " +
                     std::to_string(z.samples) + " rollouts x " + std::to_string(z.horizon) +
                     " steps, lambda = 5, Sigma = 0.5 I, beta = 0.1, alpha = 2000 (above the steady-state free energy), "
                     "initial sequence the circle's centripetal acceleration, |u_i| <= 5; RMPPI with 9 candidates x " +
                     std::to_string(z.candidate_samples) + " samples. iLQG gains: Q = diag(20, 20, 2, 2), R = 0.2 I. "
                     "CCM: " + shown_metric(cs.double_integrator_metric, "double_integrator.json") + " (constant metric, lambda = " + format_number(di_lambda, 3) +
                     ", w_upper / w_lower = " + format_number(di_cond, 3) +
                     "). The plant adds control noise whose variance is the stated multiple of Sigma and velocity kicks "
                     "every " + std::to_string(cs.kick_period) + " steps. " + std::to_string(cs.seeds) + " seeds x " +
                     std::to_string(cs.steps) + " steps per cell.");
    std::vector<std::vector<std::string>> rows;
    CsvTable summary({"setting", "controller", "failures", "seeds", "crashed_steps_mean", "mean_speed", "spikes_mean",
                      "failure_rate_lo", "failure_rate_hi", "mean_speed_lo", "mean_speed_hi"});
    for (std::size_t i = 0; i < di_cells.size(); ++i) {
      const Cell& c = di_cells[i];
      const std::size_t si = i / kKinds.size(), ki = i % kKinds.size();
      finite = finite && c.finite;
      const Interval w = wilson_interval(c.failures, c.seeds);
      std::vector<double> speeds;
      for (const auto& r : by_run[i]) speeds.push_back(r.performance);
      const Interval sp = finite_mean_interval(speeds, 11 + i);
      summary.add_row({double(si), double(ki), double(c.failures), double(c.seeds), c.crashed_steps, c.performance, c.spikes,
                       w.lo, w.hi, sp.lo, sp.hi});
      rows.push_back({disturbance_label(di_settings[si], " m/s"), c.controller, failures_with_interval(c.failures, c.seeds),
                      format_number(c.crashed_steps, 3), format_number(c.performance, 3) + " " + bracket(sp, 3),
                      format_number(c.spikes, 3), c.finite ? "yes" : "NO"});
    }
    summary.write(out / "summary.csv");
    report.table({"setting", "controller", "runs that left the annulus [95% Wilson]", "crashed steps per run",
                  "mean speed [m/s] [95% bootstrap]", "steps with F_MC > alpha per run", "all finite"},
                 rows);
    report.paragraph("summary.csv: setting = index in the settings run (" + names_of(di_settings) +
                     "); controller 0-3 = MPPI, Tube-MPPI, RMPPI-iLQG, RMPPI-CCM.");
    add_comparisons(0, "circle task", 0, di_settings, report);
    if (write_histogram(di_cells, out / "candidates.csv", out / "candidates.png", "circle task"))
      report.image("candidate histogram, circle task", "candidates.png");
    if (!seed0.empty())
      write_traces(di_cells, di_settings, false, di_model.dt, "free_energy_", "Free energy F_MC of the real state", "F_MC", true,
                   out, report);
    add_failure_rows("circle", di_cells, di_settings, failure_rows);
    add_runs(0, 0, di_settings);
    const auto fails = [&](const char* st, Kind k) {
      const int f = failures_of(di_cells, st, k);
      return f < 0 ? std::string("-") : std::to_string(f);
    };
    sum.headlines.push_back("circle task, robust cost: " + fails("robust", Kind::kMppi) + " MPPI vs " +
                            fails("robust", Kind::kRmppiIlqg) + " RMPPI-iLQG vs " + fails("robust", Kind::kRmppiCcm) +
                            " RMPPI-CCM failures out of " + std::to_string(cs.seeds) + " runs");
  }

  // ================================================================ Manchester-3 regulation
  if (cs.manchester) {
    report.heading("Manchester-3 regulation");
    report.paragraph(
        "Manchester-3 (RK4, dt = 0.05 s) regulated to the origin from initial states uniform in [-" +
        format_number(cs.m3_initial_box, 3) + ", " + format_number(cs.m3_initial_box, 3) + "]^3 (seed-dependent, the same "
        "for every controller), " + std::to_string(cs.m3_steps) + " steps (" + format_number(cs.m3_steps * m3_model.dt, 3) +
        " s). Cost q = phi = 5 |x|^2; each controller: " + std::to_string(z.m3_samples) + " rollouts x " +
        std::to_string(z.m3_horizon) + " steps, lambda = 1, Sigma = " + format_number(cs.m3_sigma, 3) +
        ", beta = 0.1, alpha = 500, |u| <= 20, initial sequence 0; RMPPI with 9 candidates x " + std::to_string(z.m3_candidate_samples) + " samples. iLQG gains: Q = 10 I, "
        "R = 1. CCM: " + shown_metric(cs.manchester_metric, "manchester3.json") + " (lambda = " + format_number(m3_lambda, 3) + ", w_upper / w_lower = " +
        format_number(m3_cond, 4) + ", certified on |x_i| <= " + format_number(box, 3) +
        "). The plant adds control noise whose variance is the stated multiple of Sigma and kicks every " +
        std::to_string(cs.m3_kick_period) + " steps that add N(0, kick^2) to every coordinate (actuated or not).");
    report.paragraph("**Failure**: the run leaves the metric's certified region |x_i| <= " + format_number(box, 3) +
                     " at any step (the run stops there), or it is not regulated: its mean |x| over the last second is "
                     "above the goal radius " + format_number(cs.m3_goal_radius, 3) +
                     ". **Final distance**: mean |x| over the last second, averaged over the runs that stayed in the region. "
                     "**Regulation time**: first time |x| <= the goal radius, averaged over all runs; a run that never gets "
                     "there counts the full duration.");
    std::vector<std::vector<std::string>> rows;
    CsvTable summary({"setting", "controller", "failures", "left_region", "not_regulated", "seeds", "final_distance_mean",
                      "regulation_time_mean", "spikes_mean", "failure_rate_lo", "failure_rate_hi", "final_distance_lo",
                      "final_distance_hi"});
    const std::size_t first_run = di_settings.size() * kKinds.size();
    for (std::size_t i = 0; i < m3_cells.size(); ++i) {
      const Cell& c = m3_cells[i];
      const std::size_t si = i / kKinds.size(), ki = i % kKinds.size();
      finite = finite && c.finite;
      const Interval w = wilson_interval(c.failures, c.seeds);
      std::vector<double> distances;
      for (const auto& r : by_run[first_run + i])
        if (!r.left_region) distances.push_back(r.performance);
      const Interval fd = finite_mean_interval(distances, 23 + i);
      // A cell where every run left the region has no final distance: written as -1 (finite CSV).
      summary.add_row({double(si), double(ki), double(c.failures), double(c.left_region), double(c.not_regulated), double(c.seeds),
                       c.performance_runs > 0 ? c.performance : -1.0, c.regulation_time, c.spikes, w.lo, w.hi,
                       distances.empty() ? -1.0 : fd.lo, distances.empty() ? -1.0 : fd.hi});
      rows.push_back({disturbance_label(m3_settings[si], ""), c.controller, failures_with_interval(c.failures, c.seeds),
                      std::to_string(c.left_region) + " / " + std::to_string(c.not_regulated),
                      format_number(c.performance, 3) + (distances.empty() ? std::string() : " " + bracket(fd, 3)),
                      format_number(c.regulation_time, 3), format_number(c.spikes, 3), c.finite ? "yes" : "NO"});
    }
    summary.write(out / "manchester3_summary.csv");
    report.table({"setting", "controller", "failed runs [95% Wilson]", "left region / not regulated",
                  "final distance [95% bootstrap]", "regulation time [s]", "steps with F_MC > alpha per run", "all finite"},
                 rows);
    report.paragraph("manchester3_summary.csv: setting = index in the settings run (" + names_of(m3_settings) +
                     "); controller 0-3 = MPPI, Tube-MPPI, RMPPI-iLQG, RMPPI-CCM; final distance -1 where every run left "
                     "the region.");
    add_comparisons(1, "Manchester-3", first_run, m3_settings, report);
    if (write_histogram(m3_cells, out / "manchester3_candidates.csv", out / "manchester3_candidates.png", "Manchester-3"))
      report.image("candidate histogram, Manchester-3", "manchester3_candidates.png");
    if (!seed0.empty()) {
      write_traces(m3_cells, m3_settings, true, m3_model.dt, "manchester3_distance_", "Manchester-3 |x|", "|x|", false, out, report);
      write_traces(m3_cells, m3_settings, false, m3_model.dt, "manchester3_free_energy_",
                   "Manchester-3 free energy F_MC of the real state", "F_MC", true, out, report);
    }
    add_failure_rows("Manchester-3", m3_cells, m3_settings, failure_rows);
    add_runs(1, first_run, m3_settings);
    const std::string st = m3_settings[0].name;
    sum.headlines.push_back("Manchester-3 regulation (" + st + "): failures MPPI " +
                            std::to_string(failures_of(m3_cells, st, Kind::kMppi)) + ", Tube-MPPI " +
                            std::to_string(failures_of(m3_cells, st, Kind::kTube)) + ", RMPPI-iLQG " +
                            std::to_string(failures_of(m3_cells, st, Kind::kRmppiIlqg)) + ", RMPPI-CCM " +
                            std::to_string(failures_of(m3_cells, st, Kind::kRmppiCcm)) + " of " + std::to_string(cs.seeds));
  }
  if (seed0.empty()) report.paragraph("Seed 0 is not in this campaign's range: no per-step traces.");

  report.heading("Failures per controller [95% Wilson interval of the failure rate]");
  report.table(kFailureHeader, failure_rows);
  campaign::write_output(out / "runs.csv", runs_csv.str());
  campaign::write_output(out / "comparisons.csv", comparisons_csv.str());
  sum.report = out / "report.md";
  campaign::write_output(sum.report, report.text());
  sum.headlines.push_back(std::string("back end: ") + backend.name() + (backend.gpu ? ", " + backend.device : std::string()) +
                          " (" + backend.reason + "); circle " + std::to_string(z.samples) + " samples, Manchester-3 " +
                          std::to_string(z.m3_samples) + " samples");
  sum.ok = finite;
  return sum;
}

}  // namespace ccmkit::notebooks
