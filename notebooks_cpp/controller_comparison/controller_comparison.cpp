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

#include <Eigen/Cholesky>

#include "ccmkit/rmppi/rmppi.hpp"
#include "ccmkit/systems/systems.hpp"
#include "report.hpp"
#include "rmppi_setups.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed metric files are read from the source tree)"
#endif

namespace ccmkit::notebooks {

namespace {

constexpr int kCandidates = 9;  // RMPPI's R (0 = x*_{t-1}, 4 = propagated x*_t, 8 = x_t)

enum class Kind { kMppi, kTube, kRmppiIlqg, kRmppiCcm };
constexpr std::array<Kind, 4> kKinds{Kind::kMppi, Kind::kTube, Kind::kRmppiIlqg, Kind::kRmppiCcm};
const char* name_of(Kind k) {
  switch (k) {
    case Kind::kMppi: return "MPPI";
    case Kind::kTube: return "Tube-MPPI";
    case Kind::kRmppiIlqg: return "RMPPI-iLQG";
    case Kind::kRmppiCcm: return "RMPPI-CCM";
  }
  return "?";
}

struct Disturbance {
  double noise_ratio = 0;  // true control-noise covariance = noise_ratio * Sigma
  double kick_std = 0;     // kick std per kicked coordinate
  int kick_period = 0;     // a kick at steps k with k % period == period / 2 (0: none)
};

struct Setting {
  std::string name;
  bool robust = false;  // circle task: the robust (Lipschitz) cost
  Disturbance disturbance;
};

struct RunResult {
  bool failed = false;
  int crashed_steps = 0;         // circle: steps outside the annulus
  bool left_region = false;      // Manchester-3: left the certified region (the run stops there)
  bool not_regulated = false;    // Manchester-3: mean |x| over the last second above the goal radius
  double performance = 0;        // circle: mean tangential speed; Manchester-3: mean |x| over the last second
  double regulation_time = 0;    // Manchester-3: first time |x| <= goal radius (the duration when never)
  int spikes = 0;                // steps with F_MC(x) > alpha
  std::vector<double> free_energy;  // per step, real state
  std::vector<double> distance;     // Manchester-3: |x_t|, t = 0, 1, ...
  std::array<long, kCandidates> candidates{};
  bool finite = true;
};

// ---------------------------------------------------------------- tasks
// A task supplies the model, cost and feedbacks, the initial state and sequence, the disturbance's
// shape and the per-step evaluation; closed_loop() is shared.

struct CircleTask {
  using Sys = DoubleIntegrator<double>;
  using Model = rmppi::ControlAffineModel<Sys, ForwardEuler>;
  using Cost = rmppi::CircleCost<double>;
  using Ccm = ccm::CcmFeedback<Sys, 1>;
  using State = Model::State;
  using Control = Model::Control;

  Model model;
  Cost cost;
  Ccm ccm;
  int steps = 0;

  rmppi::IlqgTrackingFeedback<Model> ilqg() const { return double_integrator_ilqg(model); }
  State initial_state(std::mt19937_64& /*rng*/) const { return State(2.0, 0.0, 0.0, 2.0); }
  template <class Controller>
  void start(Controller& ctrl, int horizon, const State& /*x0*/, RunResult& /*r*/) const {
    ctrl.set_control_sequence(circle_initial_sequence(horizon, model.dt));
  }
  Control standard_normal(std::normal_distribution<double>& g, std::mt19937_64& rng) const { return Control(g(rng), g(rng)); }
  void kick(State& x, double std, std::normal_distribution<double>& g, std::mt19937_64& rng) const {
    x.tail<2>() += std * Control(g(rng), g(rng));  // velocity
  }
  bool observe(const State& x, RunResult& r) const {
    if (cost.crashed(x)) {
      ++r.crashed_steps;
      r.failed = true;
    }
    r.performance += cost.tangential_speed(x);
    return true;
  }
  void finish(RunResult& r) const { r.performance /= steps; }
};

struct RegulationTask {
  using Sys = Manchester3<double>;
  using Model = rmppi::ControlAffineModel<Sys, RungeKutta4>;
  using Cost = rmppi::QuadraticTrackingCost<double, 3>;
  using Ccm = ccm::CcmFeedback<Sys, 8>;
  using State = Model::State;
  using Control = Model::Control;

  Model model;
  Cost cost;
  Ccm ccm;
  int steps = 0;
  double initial_box = 0, goal_radius = 0;
  int window = 1;  // steps in the last second

  rmppi::IlqgTrackingFeedback<Model> ilqg() const { return manchester3_ilqg(model); }
  State initial_state(std::mt19937_64& rng) const {
    std::uniform_real_distribution<double> U(-initial_box, initial_box);
    State x;
    for (int i = 0; i < 3; ++i) x(i) = U(rng);
    return x;
  }
  template <class Controller>
  void start(Controller& /*ctrl*/, int /*horizon*/, const State& x0, RunResult& r) const {
    r.distance.push_back(x0.norm());
  }
  Control standard_normal(std::normal_distribution<double>& g, std::mt19937_64& rng) const { return Control::Constant(g(rng)); }
  void kick(State& x, double std, std::normal_distribution<double>& g, std::mt19937_64& rng) const {
    for (int i = 0; i < 3; ++i) x(i) += std * g(rng);  // every coordinate, actuated or not
  }
  bool observe(const State& x, RunResult& r) const {
    r.distance.push_back(x.norm());
    if (!ccm.metric().in_region(x)) {
      r.left_region = true;
      r.failed = true;
      return false;  // outside the certificate (and soon unbounded): stop
    }
    return true;
  }
  void finish(RunResult& r) const {
    const std::size_t n = r.distance.size();
    const std::size_t w = std::min<std::size_t>(n, static_cast<std::size_t>(window));
    double sum = 0;
    for (std::size_t i = n - w; i < n; ++i) sum += r.distance[i];
    r.performance = sum / double(w);
    r.regulation_time = steps * model.dt;
    for (std::size_t i = 0; i < n; ++i)
      if (r.distance[i] <= goal_radius) {
        r.regulation_time = double(i) * model.dt;
        break;
      }
    r.not_regulated = !r.left_region && r.performance > goal_radius;
    r.failed = r.failed || r.not_regulated;
  }
};

// ---------------------------------------------------------------- closed loop

template <class Task, class Controller>
RunResult closed_loop(const Task& task, Controller& ctrl, const rmppi::Settings<double, Task::Model::kNU>& s,
                      const Disturbance& d, std::uint64_t seed) {
  using State = typename Task::State;
  using Control = typename Task::Control;
  RunResult r;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const Mat<double, Task::Model::kNU, Task::Model::kNU> L_true = (d.noise_ratio * s.sigma).llt().matrixL();
  State x = task.initial_state(rng);
  task.start(ctrl, s.horizon, x, r);
  for (int k = 0; k < task.steps; ++k) {
    const auto rep = ctrl.step(x);
    if (!rep.u_applied.allFinite() || !std::isfinite(rep.free_energy_real)) r.finite = false;
    r.free_energy.push_back(rep.free_energy_real);
    if (rep.free_energy_real > s.alpha) ++r.spikes;
    if (rep.candidate >= 0 && rep.candidate < kCandidates) ++r.candidates[static_cast<std::size_t>(rep.candidate)];
    const Control eps_true = L_true * task.standard_normal(g, rng);
    x = task.model.step(x, clamp_control(task.model.system, Control(rep.u_applied + eps_true)));
    if (d.kick_period > 0 && k % d.kick_period == d.kick_period / 2) task.kick(x, d.kick_std, g, rng);
    if (!x.allFinite()) {
      r.finite = false;
      break;
    }
    if (!task.observe(x, r)) break;
  }
  task.finish(r);
  return r;
}

template <class Task>
RunResult run_controller(Kind kind, const Task& task, const rmppi::Settings<double, Task::Model::kNU>& s, const Disturbance& d,
                         std::uint64_t seed) {
  using Model = typename Task::Model;
  using Cost = typename Task::Cost;
  using Ilqg = rmppi::IlqgTrackingFeedback<Model>;
  if (kind == Kind::kMppi) {
    rmppi::Mppi<Model, Cost> c(task.model, task.cost, s);
    return closed_loop(task, c, s, d, seed);
  }
  if (kind == Kind::kTube) {
    rmppi::TubeMppi<Model, Cost, Ilqg> c(task.model, task.cost, s, task.ilqg());
    return closed_loop(task, c, s, d, seed);
  }
  if (kind == Kind::kRmppiIlqg) {
    rmppi::Rmppi<Model, Cost, Ilqg> c(task.model, task.cost, s, task.ilqg());
    return closed_loop(task, c, s, d, seed);
  }
  auto sc = s;
  set_ccm_lemma3(sc, task.ccm.metric(), task.model.dt);  // certified gamma for the Lemma 3 terms
  rmppi::Rmppi<Model, Cost, rmppi::FixedFeedback<typename Task::Ccm>> c(task.model, task.cost, sc,
                                                                        rmppi::FixedFeedback<typename Task::Ccm>{task.ccm});
  return closed_loop(task, c, sc, d, seed);
}

// ---------------------------------------------------------------- one task: all settings x controllers x seeds

struct Cell {
  std::string setting, controller;
  int failures = 0, left_region = 0, not_regulated = 0, seeds = 0;
  double crashed_steps = 0, performance = 0, regulation_time = 0, spikes = 0;  // means over seeds
  int performance_runs = 0;  // runs that entered the mean performance (Manchester-3: those inside the region)
  bool finite = true;
  std::array<long, kCandidates> candidates{};
  std::vector<double> free_energy, distance;  // seed 0
};

struct StudyOptions {
  std::string log_name;
  int seeds = 1, threads = 1;
  unsigned seed = 1;
  bool performance_inside_region_only = false;
};

// Runs every seed of one (setting, controller) cell, `threads` seeds at a time (each controller
// single-threaded, so results do not depend on the thread count). Exceptions are rethrown here.
template <class Task>
std::vector<RunResult> run_seeds(Kind kind, const Task& task, const rmppi::Settings<double, Task::Model::kNU>& s0,
                                 const Disturbance& d, const StudyOptions& o) {
  std::vector<RunResult> runs(static_cast<std::size_t>(o.seeds));
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(o.threads));
  std::vector<std::thread> pool;
  for (int th = 0; th < o.threads; ++th)
    pool.emplace_back([&, th] {
      try {
        for (int i = th; i < o.seeds; i += o.threads) {
          auto s = s0;
          s.threads = 1;
          s.seed = o.seed * 7919ull + std::uint64_t(i);
          runs[static_cast<std::size_t>(i)] = run_controller(kind, task, s, d, o.seed * 104729ull + std::uint64_t(i));
        }
      } catch (...) {
        errors[static_cast<std::size_t>(th)] = std::current_exception();
      }
    });
  for (auto& t : pool) t.join();
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  return runs;
}

template <class Task, class MakeTask>
std::vector<Cell> run_study(const std::vector<Setting>& settings, const MakeTask& make_task,
                            const rmppi::Settings<double, Task::Model::kNU>& s0, const StudyOptions& o) {
  rmppi::validate(s0);  // configuration errors surface here, before any thread starts
  std::vector<Cell> cells;
  const auto t0 = std::chrono::steady_clock::now();
  for (const Setting& st : settings) {
    const Task task = make_task(st);
    for (Kind kind : kKinds) {
      const auto runs = run_seeds(kind, task, s0, st.disturbance, o);
      Cell c;
      c.setting = st.name;
      c.controller = name_of(kind);
      c.seeds = o.seeds;
      for (const auto& r : runs) {
        c.failures += r.failed ? 1 : 0;
        c.left_region += r.left_region ? 1 : 0;
        c.not_regulated += r.not_regulated ? 1 : 0;
        c.crashed_steps += r.crashed_steps;
        c.regulation_time += r.regulation_time;
        c.spikes += r.spikes;
        c.finite = c.finite && r.finite;
        if (!(o.performance_inside_region_only && r.left_region)) {
          c.performance += r.performance;
          ++c.performance_runs;
        }
        for (std::size_t i = 0; i < c.candidates.size(); ++i) c.candidates[i] += r.candidates[i];
      }
      const double n = o.seeds;
      c.crashed_steps /= n;
      c.regulation_time /= n;
      c.spikes /= n;
      c.performance = c.performance_runs > 0 ? c.performance / c.performance_runs : std::nan("");
      c.free_energy = runs[0].free_energy;
      c.distance = runs[0].distance;
      cells.push_back(c);
      std::cerr << "[controller_comparison] " << o.log_name << " " << st.name << " / " << c.controller << ": " << c.failures
                << " of " << o.seeds << " runs failed ("
                << format_number(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 3) << " s)\n";
    }
  }
  return cells;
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

void add_failure_rows(const std::string& task, const std::vector<Cell>& cells, const std::vector<Setting>& settings,
                      std::vector<std::vector<std::string>>& rows) {
  for (const Setting& st : settings) {
    std::vector<std::string> row{task, st.name};
    for (Kind k : kKinds) row.push_back(std::to_string(failures_of(cells, st.name, k)) + " / " + std::to_string(cells.front().seeds));
    rows.push_back(row);
  }
}

}  // namespace

ProgramSummary run_controller_comparison(const ControllerComparisonSettings& cs, const std::filesystem::path& out) {
  check(cs);
  std::filesystem::create_directories(out);
  MarkdownReport report("MPPI vs Tube-MPPI vs RMPPI (iLQG and CCM feedback): circle task and Manchester-3 regulation");
  report.paragraph("Every controller runs " + std::to_string(cs.seeds) +
                   " seeds per setting. Tube-MPPI and RMPPI-iLQG use iLQG tracking gains recomputed along the nominal "
                   "every step; RMPPI-CCM uses the min-norm CCM law of the committed certified metric (through "
                   "rmppi::FixedFeedback; the geodesic is solved in every rollout step). A free-energy spike is a step "
                   "where the free energy F_MC of the real state exceeds the threshold alpha (the same alpha that drives "
                   "the Tube-MPPI reset and the RMPPI candidate choice).");
  std::vector<std::vector<std::string>> failure_rows;
  ProgramSummary sum;
  sum.name = "controller_comparison";
  sum.report = out / "report.md";
  bool finite = true;
  const StudyOptions base{"", cs.seeds, cs.threads, cs.seed, false};

  // ================================================================ double-integrator circle task
  std::vector<Cell> di_cells;
  std::vector<Setting> di_settings;
  if (cs.double_integrator) {
    di_settings = {{"standard", false, {cs.noise_ratio, cs.kick_std, cs.kick_period}},
                   {"robust", true, {cs.noise_ratio, cs.kick_std, cs.kick_period}},
                   {"robust_harder", true, {cs.harder_noise_ratio, cs.harder_kick_std, cs.kick_period}}};
    const std::string path = metric_path(CCMKIT_SOURCE_DIR, cs.double_integrator_metric, "double_integrator.json");
    const auto metric = load_metric<CircleTask::Sys, 1>(path);
    // Constant metric: the geodesic is the straight line and the two-node Clenshaw-Curtis rule
    // integrates its constant speed exactly, so degree 1 with 2 nodes is exact (and the cheapest).
    if (!metric.is_constant()) throw std::invalid_argument("controller_comparison: the double-integrator metric " + path +
                                                            " is not constant; this program expects a constant metric");
    ccm::GeodesicSettings straight;
    straight.degree = 1;
    straight.nodes = 2;
    const auto ccm_fb = unsaturated_ccm_feedback<CircleTask::Sys, 1>(metric, straight);
    CircleTask::Model model;
    model.dt = 0.02;
    rmppi::CircleCost<double> cost0;
    cost0.robust = true;
    auto s0 = sampler_settings<2>(cs.samples, cs.horizon, cs.candidate_samples, 5.0, 0.5, 5.0, 1);
    s0.alpha = 2000.0;  // above the steady-state free energy of this task (about 300-1500 with these weights)
    s0.lemma3.lipschitz_running = cost0.robust_lipschitz_bound(6.0, 1.0);
    s0.lemma3.lipschitz_terminal = cost0.terminal_weight * s0.lemma3.lipschitz_running;
    auto o = base;
    o.log_name = "circle";
    di_cells = run_study<CircleTask>(
        di_settings,
        [&](const Setting& st) {
          CircleTask t{model, rmppi::CircleCost<double>{}, ccm_fb, cs.steps};
          t.cost.robust = st.robust;
          return t;
        },
        s0, o);

    report.heading("Double-integrator circle task");
    report.paragraph("Double integrator (Euler, dt = 0.02 s) tracking a circle of radius 2 m counter-clockwise at 2 m/s; a "
                     "run fails when it leaves the annulus [1.675, 2.325] m at any step. Each controller: " +
                     std::to_string(cs.samples) + " rollouts x " + std::to_string(cs.horizon) +
                     " steps, lambda = 5, Sigma = 0.5 I, beta = 0.1, alpha = 2000 (above the steady-state free energy), "
                     "initial sequence the circle's centripetal acceleration, |u_i| <= 5; RMPPI with 9 candidates x " +
                     std::to_string(cs.candidate_samples) + " samples. iLQG gains: Q = diag(20, 20, 2, 2), R = 0.2 I. "
                     "CCM: " + shown_metric(cs.double_integrator_metric, "double_integrator.json") + " (constant metric, lambda = " + format_number(double(metric.lambda), 3) +
                     ", w_upper / w_lower = " + format_number(double(metric.w_upper / metric.w_lower), 3) +
                     "). The plant adds control noise whose variance is the stated multiple of Sigma and velocity kicks "
                     "every " + std::to_string(cs.kick_period) + " steps. " + std::to_string(cs.seeds) + " seeds x " +
                     std::to_string(cs.steps) + " steps per cell.");
    std::vector<std::vector<std::string>> rows;
    CsvTable summary({"setting", "controller", "failures", "seeds", "crashed_steps_mean", "mean_speed", "spikes_mean"});
    for (std::size_t i = 0; i < di_cells.size(); ++i) {
      const Cell& c = di_cells[i];
      const std::size_t si = i / kKinds.size(), ki = i % kKinds.size();
      finite = finite && c.finite;
      summary.add_row({double(si), double(ki), double(c.failures), double(c.seeds), c.crashed_steps, c.performance, c.spikes});
      rows.push_back({disturbance_label(di_settings[si], " m/s"), c.controller,
                      std::to_string(c.failures) + " / " + std::to_string(c.seeds), format_number(c.crashed_steps, 3),
                      format_number(c.performance, 3), format_number(c.spikes, 3), c.finite ? "yes" : "NO"});
    }
    summary.write(out / "summary.csv");
    report.table({"setting", "controller", "runs that left the annulus", "crashed steps per run", "mean speed [m/s]",
                  "steps with F_MC > alpha per run", "all finite"},
                 rows);
    report.paragraph("summary.csv: setting 0-2 = standard, robust, robust_harder; controller 0-3 = MPPI, Tube-MPPI, "
                     "RMPPI-iLQG, RMPPI-CCM.");
    if (write_histogram(di_cells, out / "candidates.csv", out / "candidates.png", "circle task"))
      report.image("candidate histogram, circle task", "candidates.png");
    write_traces(di_cells, di_settings, false, model.dt, "free_energy_", "Free energy F_MC of the real state", "F_MC", true, out,
                 report);
    add_failure_rows("circle", di_cells, di_settings, failure_rows);
    sum.headlines.push_back("circle task, robust cost: " + std::to_string(failures_of(di_cells, "robust", Kind::kMppi)) +
                            " MPPI vs " + std::to_string(failures_of(di_cells, "robust", Kind::kRmppiIlqg)) + " RMPPI-iLQG vs " +
                            std::to_string(failures_of(di_cells, "robust", Kind::kRmppiCcm)) + " RMPPI-CCM failures out of " +
                            std::to_string(cs.seeds) + " runs");
  }

  // ================================================================ Manchester-3 regulation
  std::vector<Cell> m3_cells;
  std::vector<Setting> m3_settings;
  if (cs.manchester) {
    m3_settings = {{"standard", false, {cs.m3_noise_ratio, cs.m3_kick_std, cs.m3_kick_period}},
                   {"harder", false, {cs.m3_harder_noise_ratio, cs.m3_harder_kick_std, cs.m3_kick_period}}};
    const std::string path = metric_path(CCMKIT_SOURCE_DIR, cs.manchester_metric, "manchester3.json");
    const auto metric = load_metric<RegulationTask::Sys, 8>(path);
    RegulationTask::Model model;
    model.dt = 0.05;
    RegulationTask::Cost cost;
    // q = phi = 5 |x|^2 with lambda = 1 and Sigma = m3_sigma: the sampling's control penalty
    // lambda / (2 Sigma) u^2 (5 u^2 at Sigma = 0.1) balances the state cost; with lambda = 10 and Q = I
    // the control penalty dominated and every controller stayed near u = 0.
    const double state_weight = 10.0;
    cost.Q = state_weight * Mat<double, 3, 3>::Identity();
    cost.Qf = cost.Q;
    auto s0 = sampler_settings<1>(cs.m3_samples, cs.m3_horizon, cs.m3_candidate_samples, 1.0, cs.m3_sigma, 20.0, 1);
    s0.alpha = 500.0;
    // L_q = L_phi: |grad q| = |Q e| <= 10 sqrt(3) * 10 on the certified box |x_i| <= 10.
    const double box = std::min(-metric.region_lower.maxCoeff(), metric.region_upper.minCoeff());
    if (!(cs.m3_initial_box < box))
      throw std::invalid_argument("controller_comparison: m3_initial_box = " + format_number(cs.m3_initial_box) +
                                  "; expected < " + format_number(box) + ", the certified region of " + path);
    s0.lemma3.lipschitz_running = state_weight * std::sqrt(3.0) * box;
    s0.lemma3.lipschitz_terminal = s0.lemma3.lipschitz_running;
    // Geodesic to a relative energy error of about 1e-6 (one Newton step fewer than the default
    // 1e-12; the correction k changes by about 0.2%): the geodesics dominate the run time.
    ccm::GeodesicSettings geodesic;
    geodesic.tolerance = 1e-6;
    const RegulationTask task0{model,         cost, unsaturated_ccm_feedback<RegulationTask::Sys, 8>(metric, geodesic),
                               cs.m3_steps,   cs.m3_initial_box, cs.m3_goal_radius,
                               std::max(1, static_cast<int>(std::lround(1.0 / model.dt)))};
    auto o = base;
    o.log_name = "manchester3";
    o.performance_inside_region_only = true;
    m3_cells = run_study<RegulationTask>(m3_settings, [&](const Setting&) { return task0; }, s0, o);

    report.heading("Manchester-3 regulation");
    report.paragraph(
        "Manchester-3 (RK4, dt = 0.05 s) regulated to the origin from initial states uniform in [-" +
        format_number(cs.m3_initial_box, 3) + ", " + format_number(cs.m3_initial_box, 3) + "]^3 (seed-dependent, the same "
        "for every controller), " + std::to_string(cs.m3_steps) + " steps (" + format_number(cs.m3_steps * model.dt, 3) +
        " s). Cost q = phi = 5 |x|^2; each controller: " + std::to_string(cs.m3_samples) + " rollouts x " +
        std::to_string(cs.m3_horizon) + " steps, lambda = 1, Sigma = " + format_number(cs.m3_sigma, 3) +
        ", beta = 0.1, alpha = 500, |u| <= 20, initial sequence 0; RMPPI with 9 candidates x " + std::to_string(cs.m3_candidate_samples) + " samples. iLQG gains: Q = 10 I, "
        "R = 1. CCM: " + shown_metric(cs.manchester_metric, "manchester3.json") + " (lambda = " + format_number(double(metric.lambda), 3) + ", w_upper / w_lower = " +
        format_number(double(metric.w_upper / metric.w_lower), 4) + ", certified on |x_i| <= " + format_number(box, 3) +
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
                      "regulation_time_mean", "spikes_mean"});
    for (std::size_t i = 0; i < m3_cells.size(); ++i) {
      const Cell& c = m3_cells[i];
      const std::size_t si = i / kKinds.size(), ki = i % kKinds.size();
      finite = finite && c.finite;
      // A cell where every run left the region has no final distance: written as -1 (finite CSV).
      summary.add_row({double(si), double(ki), double(c.failures), double(c.left_region), double(c.not_regulated), double(c.seeds),
                       c.performance_runs > 0 ? c.performance : -1.0, c.regulation_time, c.spikes});
      rows.push_back({disturbance_label(m3_settings[si], ""), c.controller,
                      std::to_string(c.failures) + " / " + std::to_string(c.seeds),
                      std::to_string(c.left_region) + " / " + std::to_string(c.not_regulated), format_number(c.performance, 3),
                      format_number(c.regulation_time, 3), format_number(c.spikes, 3), c.finite ? "yes" : "NO"});
    }
    summary.write(out / "manchester3_summary.csv");
    report.table({"setting", "controller", "failed runs", "left region / not regulated", "final distance",
                  "regulation time [s]", "steps with F_MC > alpha per run", "all finite"},
                 rows);
    report.paragraph("manchester3_summary.csv: setting 0-1 = standard, harder; controller 0-3 = MPPI, Tube-MPPI, "
                     "RMPPI-iLQG, RMPPI-CCM; final_distance_mean = -1 where every run left the region.");
    if (write_histogram(m3_cells, out / "manchester3_candidates.csv", out / "manchester3_candidates.png", "Manchester-3"))
      report.image("candidate histogram, Manchester-3", "manchester3_candidates.png");
    write_traces(m3_cells, m3_settings, true, model.dt, "manchester3_distance_", "Manchester-3 |x|", "|x|", false, out, report);
    write_traces(m3_cells, m3_settings, false, model.dt, "manchester3_free_energy_", "Manchester-3 free energy F_MC of the real state",
                 "F_MC", true, out, report);
    add_failure_rows("Manchester-3", m3_cells, m3_settings, failure_rows);
    const std::string st = m3_settings[0].name;
    sum.headlines.push_back("Manchester-3 regulation (" + st + "): failures MPPI " +
                            std::to_string(failures_of(m3_cells, st, Kind::kMppi)) + ", Tube-MPPI " +
                            std::to_string(failures_of(m3_cells, st, Kind::kTube)) + ", RMPPI-iLQG " +
                            std::to_string(failures_of(m3_cells, st, Kind::kRmppiIlqg)) + ", RMPPI-CCM " +
                            std::to_string(failures_of(m3_cells, st, Kind::kRmppiCcm)) + " of " + std::to_string(cs.seeds));
  }

  report.heading("Failures per controller");
  report.table(kFailureHeader, failure_rows);
  report.write(out / "report.md");
  sum.ok = finite;
  return sum;
}

}  // namespace ccmkit::notebooks
