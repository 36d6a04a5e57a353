#include "controller_comparison/controller_comparison.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "ccmkit/rmppi/rmppi.hpp"
#include "ccmkit/systems/systems.hpp"
#include "backend.hpp"
#include "controller_comparison/comparison_loop.hpp"
#include "report.hpp"
#include "rmppi_setups.hpp"
#include "spec_file.hpp"
#include "statistics.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed metric files are read from the source tree)"
#endif

// The program as a pipeline:
//   ControllerComparisonSettings --resolve_spec--> Spec (every constant of the experiment, once)
//   Spec --build_experiment--> Experiment (tasks, sampler settings; fills the Spec's derived facts)
//   (Experiment, seed) --run_seed_record--> one campaign record (typed: SeedRuns, encode/decode)
//   records --decode_outcomes--> Outcomes --*_table--> ResultsTables (typed columns)
//   (Spec, Outcomes) --render_outputs--> report.md, CSV, PNG (prints only the Spec's and the tables' numbers)
// The Spec is written to <out>/spec.txt; --report-only DIR reads it and the records back and renders.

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

constexpr const char* kProgram = "controller_comparison";
constexpr int kBootstrapResamples = 2000;  // the report's bootstrap intervals (means, paired differences)

// ================================================================ specification

/// The experiment: what the settings choose, the back end, and the tasks' constants. The constants
/// with a value here are defined here only; the others (marked "resolved") are read by
/// build_experiment() from the objects the run builds (the sampler settings, the iLQG gains of
/// rmppi_setups.hpp, rmppi::CircleCost, the metric files), so the report cannot drift from the run.
struct Spec {
  // Seeds.
  int seeds = 0;
  long long first_seed = 0;
  unsigned seed = 1;
  // Back end (chosen by resolve_spec; a --report-only re-render takes it from spec.txt).
  bool gpu = false;
  std::string executor, device, backend_reason;
  ComparisonSizes z;
  // Circle task.
  bool circle = true;
  std::vector<std::string> circle_settings;
  int steps = 0, kick_period = 0;
  double noise_ratio = 0, kick_std = 0, harder_noise_ratio = 0, harder_kick_std = 0;
  double di_dt = 0.02;       // [s], forward Euler
  double di_lambda = 5;      // MPPI temperature
  double di_sigma = 0.5;     // Sigma = di_sigma I
  double di_u_max = 5;       // |u_i| <= di_u_max
  double di_alpha = 2000;    // free-energy threshold: above the task's steady-state free energy (about 300-1500)
  double di_speed_bound = 6, di_r_min = 1;  // Lemma 3: the robust cost is Lipschitz on |v| <= speed_bound, r >= r_min
  std::string di_metric_path, di_metric_shown, di_metric_hash;  // resolved
  double di_metric_lambda = 0, di_metric_cond = 0, di_beta = 0, di_radius = 0, di_half_width = 0, di_speed = 0,
         di_ilqg_r = 0;  // resolved
  int candidates = 0;    // resolved: RMPPI's nominal candidates
  std::vector<double> di_ilqg_q;  // resolved: diagonal of Q
  // Manchester-3 regulation.
  bool manchester = true;
  std::vector<std::string> m3_settings;
  int m3_steps = 0, m3_kick_period = 0;
  double m3_sigma = 0, m3_initial_box = 0, m3_goal_radius = 0, m3_noise_ratio = 0, m3_kick_std = 0, m3_harder_noise_ratio = 0,
         m3_harder_kick_std = 0;
  double m3_dt = 0.05;           // [s], RK4
  double m3_lambda = 1;          // with Sigma = m3_sigma, the control penalty lambda / (2 Sigma) u^2 balances the state cost
  double m3_u_max = 20;          // |u| <= m3_u_max
  double m3_alpha = 500;         // free-energy threshold
  double m3_state_weight = 10;   // q = phi = (m3_state_weight / 2) |x|^2
  double m3_window = 1;          // [s]: "regulated" and the final distance look at the last m3_window seconds
  double m3_geodesic_tolerance = 1e-6;  // relative energy error of the geodesics (they dominate the run time)
  std::string m3_metric_path, m3_metric_shown, m3_metric_hash;  // resolved
  double m3_metric_lambda = 0, m3_metric_cond = 0, m3_box = 0, m3_beta = 0, m3_ilqg_r = 0;  // resolved
  std::vector<double> m3_ilqg_q;  // resolved: diagonal of Q
};

/// Every field of the Spec, once (spec.txt; spec_file.hpp).
template <class S, class Visit>
void visit_fields(S& s, Visit&& v) {
  v("seeds", s.seeds), v("first_seed", s.first_seed), v("seed", s.seed);
  v("gpu", s.gpu), v("executor", s.executor), v("device", s.device), v("backend_reason", s.backend_reason);
  v("samples", s.z.samples), v("horizon", s.z.horizon), v("candidate_samples", s.z.candidate_samples);
  v("m3_samples", s.z.m3_samples), v("m3_horizon", s.z.m3_horizon), v("m3_candidate_samples", s.z.m3_candidate_samples);
  v("circle", s.circle), v("circle_settings", s.circle_settings), v("steps", s.steps), v("kick_period", s.kick_period);
  v("noise_ratio", s.noise_ratio), v("kick_std", s.kick_std), v("harder_noise_ratio", s.harder_noise_ratio);
  v("harder_kick_std", s.harder_kick_std), v("di_dt", s.di_dt), v("di_lambda", s.di_lambda), v("di_sigma", s.di_sigma);
  v("di_u_max", s.di_u_max), v("di_alpha", s.di_alpha), v("di_speed_bound", s.di_speed_bound);
  v("di_r_min", s.di_r_min), v("di_metric_path", s.di_metric_path), v("di_metric_shown", s.di_metric_shown);
  v("di_metric_hash", s.di_metric_hash), v("di_metric_lambda", s.di_metric_lambda), v("di_metric_cond", s.di_metric_cond);
  v("di_beta", s.di_beta), v("di_radius", s.di_radius), v("di_half_width", s.di_half_width), v("di_speed", s.di_speed);
  v("di_ilqg_r", s.di_ilqg_r), v("candidates", s.candidates), v("di_ilqg_q", s.di_ilqg_q);
  v("manchester", s.manchester), v("m3_settings", s.m3_settings), v("m3_steps", s.m3_steps);
  v("m3_kick_period", s.m3_kick_period), v("m3_sigma", s.m3_sigma), v("m3_initial_box", s.m3_initial_box);
  v("m3_goal_radius", s.m3_goal_radius), v("m3_noise_ratio", s.m3_noise_ratio), v("m3_kick_std", s.m3_kick_std);
  v("m3_harder_noise_ratio", s.m3_harder_noise_ratio), v("m3_harder_kick_std", s.m3_harder_kick_std);
  v("m3_dt", s.m3_dt), v("m3_lambda", s.m3_lambda), v("m3_u_max", s.m3_u_max), v("m3_alpha", s.m3_alpha);
  v("m3_state_weight", s.m3_state_weight), v("m3_window", s.m3_window), v("m3_geodesic_tolerance", s.m3_geodesic_tolerance);
  v("m3_metric_path", s.m3_metric_path), v("m3_metric_shown", s.m3_metric_shown), v("m3_metric_hash", s.m3_metric_hash);
  v("m3_metric_lambda", s.m3_metric_lambda), v("m3_metric_cond", s.m3_metric_cond), v("m3_box", s.m3_box);
  v("m3_beta", s.m3_beta), v("m3_ilqg_r", s.m3_ilqg_r), v("m3_ilqg_q", s.m3_ilqg_q);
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

// Hash of a file's bytes (the metric a campaign's records were computed with).
std::string file_hash(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("controller_comparison: cannot read '" + path + "'");
  std::uint64_t h = 1469598103934665603ull;
  for (char c; in.get(c);) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return std::to_string(h);
}

// The metric file as the report names it: the committed one relative to the source tree.
std::string shown_metric(const std::string& override_path, const std::string& file_name) {
  return override_path.empty() ? "offline/metrics/" + file_name + " (committed)" : override_path;
}

/// The settings as a Spec: validated, the back end chosen (std::runtime_error when "gpu" is asked
/// for and none can be used), the sizes resolved, the metric files found and hashed.
Spec resolve_spec(const ControllerComparisonSettings& cs) {
  check(cs);
  Spec s;
  s.seeds = cs.seeds, s.first_seed = cs.first_seed, s.seed = cs.seed;
  const Backend backend = choose_backend(kProgram, cs.backend, probe_gpu_backend());
#if defined(CCMKIT_HAVE_XSIMD)
  if (!backend.gpu && cs.executor == "simd" && comparison::simd_layout_signature() != comparison::layout_signature())
    throw std::logic_error("controller_comparison: controller_comparison.cpp and controller_comparison_simd.cpp were "
                           "compiled with different layouts of the shared types (Eigen's alignment settings)");
#endif
  s.gpu = backend.gpu, s.executor = cs.executor, s.device = backend.device, s.backend_reason = backend.reason;
  s.z = comparison_sizes(cs, backend.gpu);
  s.circle = cs.double_integrator, s.circle_settings = cs.circle_settings, s.steps = cs.steps;
  s.noise_ratio = cs.noise_ratio, s.kick_std = cs.kick_std, s.kick_period = cs.kick_period;
  s.harder_noise_ratio = cs.harder_noise_ratio, s.harder_kick_std = cs.harder_kick_std;
  s.manchester = cs.manchester, s.m3_settings = cs.m3_settings, s.m3_steps = cs.m3_steps, s.m3_sigma = cs.m3_sigma;
  s.m3_initial_box = cs.m3_initial_box, s.m3_goal_radius = cs.m3_goal_radius, s.m3_noise_ratio = cs.m3_noise_ratio;
  s.m3_kick_std = cs.m3_kick_std, s.m3_kick_period = cs.m3_kick_period, s.m3_harder_noise_ratio = cs.m3_harder_noise_ratio;
  s.m3_harder_kick_std = cs.m3_harder_kick_std;
  if (s.circle) {
    s.di_metric_path = metric_path(CCMKIT_SOURCE_DIR, cs.double_integrator_metric, "double_integrator.json");
    s.di_metric_shown = shown_metric(cs.double_integrator_metric, "double_integrator.json");
    s.di_metric_hash = file_hash(s.di_metric_path);
  }
  if (s.manchester) {
    s.m3_metric_path = metric_path(CCMKIT_SOURCE_DIR, cs.manchester_metric, "manchester3.json");
    s.m3_metric_shown = shown_metric(cs.manchester_metric, "manchester3.json");
    s.m3_metric_hash = file_hash(s.m3_metric_path);
  }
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

/// The disturbance settings run (in their fixed order; none when the part is off).
std::vector<Setting> circle_settings_of(const Spec& s) {
  if (!s.circle) return {};
  return select_settings({{"standard", false, {s.noise_ratio, s.kick_std, s.kick_period}},
                          {"robust", true, {s.noise_ratio, s.kick_std, s.kick_period}},
                          {"robust_harder", true, {s.harder_noise_ratio, s.harder_kick_std, s.kick_period}}},
                         s.circle_settings, "circle_settings");
}
std::vector<Setting> m3_settings_of(const Spec& s) {
  if (!s.manchester) return {};
  return select_settings({{"standard", false, {s.m3_noise_ratio, s.m3_kick_std, s.m3_kick_period}},
                          {"harder", false, {s.m3_harder_noise_ratio, s.m3_harder_kick_std, s.m3_kick_period}}},
                         s.m3_settings, "m3_settings");
}

/// Every setting that changes a seed's runs (not the seed range, threads or processes). The text of
/// the program before its pipeline form, so that campaigns recorded then still resume and merge.
std::string fingerprint(const Spec& s) {
  std::ostringstream fp;
  const ComparisonSizes& z = s.z;
  fp << "controller_comparison v1 backend " << (s.gpu ? "gpu " + s.device : "cpu " + s.executor) << " seed " << s.seed
     << " sizes " << z.samples << " " << z.horizon << " " << z.candidate_samples << " " << z.m3_samples << " " << z.m3_horizon
     << " " << z.m3_candidate_samples;
  const auto disturbances = [&fp](const std::vector<Setting>& settings) {
    for (const auto& st : settings)
      fp << " " << st.name << " " << campaign::exact(st.disturbance.noise_ratio) << " " << campaign::exact(st.disturbance.kick_std)
         << " " << st.disturbance.kick_period;
  };
  if (s.circle) {
    fp << " circle " << s.steps << " metric " << s.di_metric_hash;
    disturbances(circle_settings_of(s));
  }
  if (s.manchester) {
    fp << " m3 " << s.m3_steps << " metric " << s.m3_metric_hash << " " << campaign::exact(s.m3_sigma) << " "
       << campaign::exact(s.m3_initial_box) << " " << campaign::exact(s.m3_goal_radius);
    disturbances(m3_settings_of(s));
  }
  return fp.str();
}

// ================================================================ the experiment built from the Spec

struct Experiment {
  std::vector<Setting> di_settings, m3_settings;
  std::vector<CircleTask> di_tasks;  // one per setting
  std::vector<RegulationTask> m3_tasks;
  rmppi::Settings<double, 2> di_s0;
  rmppi::Settings<double, 1> m3_s0;
};

template <class Fb>
std::vector<double> diagonal_of(const Fb& fb) {
  std::vector<double> d;
  for (int i = 0; i < fb.Q.rows(); ++i) d.push_back(fb.Q(i, i));
  return d;
}

/// The circle task's tasks and sampler settings; writes the resolved facts into `s`.
void build_circle(Spec& s, Experiment& ex) {
  ex.di_settings = circle_settings_of(s);
  const auto metric = load_metric<CircleTask::Sys, 1>(s.di_metric_path);
  // Constant metric: the geodesic is the straight line and the two-node Clenshaw-Curtis rule
  // integrates its constant speed exactly, so degree 1 with 2 nodes is exact (and the cheapest).
  if (!metric.is_constant())
    throw std::invalid_argument("controller_comparison: the double-integrator metric " + s.di_metric_path +
                                " is not constant; this program expects a constant metric");
  s.di_metric_lambda = double(metric.lambda);
  s.di_metric_cond = double(metric.w_upper / metric.w_lower);
  ccm::GeodesicSettings straight;
  straight.degree = 1;
  straight.nodes = 2;
  const auto ccm_fb = unsaturated_ccm_feedback<CircleTask::Sys, 1>(metric, straight);
  rmppi::CircleCost<double> cost0;
  cost0.robust = true;
  auto& s0 = ex.di_s0;
  s0 = sampler_settings<2>(s.z.samples, s.z.horizon, s.z.candidate_samples, s.di_lambda, s.di_sigma, s.di_u_max, 1);
  s0.alpha = s.di_alpha;
  s0.lemma3.lipschitz_running = cost0.robust_lipschitz_bound(s.di_speed_bound, s.di_r_min);
  s0.lemma3.lipschitz_terminal = cost0.terminal_weight * s0.lemma3.lipschitz_running;
  rmppi::validate(s0);
  CircleTask::Model model;
  model.dt = s.di_dt;
  for (const Setting& st : ex.di_settings) {
    CircleTask t{model, rmppi::CircleCost<double>{}, ccm_fb, s.steps, s.di_metric_path, straight};
    t.cost.robust = st.robust;
    ex.di_tasks.push_back(t);
  }
  s.di_beta = s0.beta, s.candidates = s0.candidates;
  s.di_radius = cost0.radius, s.di_half_width = cost0.half_width, s.di_speed = cost0.target_speed;
  const auto ilqg = double_integrator_ilqg(model);
  s.di_ilqg_q = diagonal_of(ilqg), s.di_ilqg_r = ilqg.R(0, 0);
}

/// The Manchester-3 tasks and sampler settings; writes the resolved facts into `s`.
void build_manchester(Spec& s, Experiment& ex) {
  ex.m3_settings = m3_settings_of(s);
  const auto metric = load_metric<RegulationTask::Sys, 8>(s.m3_metric_path);
  s.m3_metric_lambda = double(metric.lambda);
  s.m3_metric_cond = double(metric.w_upper / metric.w_lower);
  RegulationTask::Cost cost;
  // q = phi = 5 |x|^2 with lambda = 1 and Sigma = m3_sigma: the sampling's control penalty
  // lambda / (2 Sigma) u^2 (5 u^2 at Sigma = 0.1) balances the state cost; with lambda = 10 and Q = I
  // the control penalty dominated and every controller stayed near u = 0.
  cost.Q = s.m3_state_weight * Mat<double, 3, 3>::Identity();
  cost.Qf = cost.Q;
  auto& s0 = ex.m3_s0;
  s0 = sampler_settings<1>(s.z.m3_samples, s.z.m3_horizon, s.z.m3_candidate_samples, s.m3_lambda, s.m3_sigma, s.m3_u_max, 1);
  s0.alpha = s.m3_alpha;
  s.m3_box = std::min(-metric.region_lower.maxCoeff(), metric.region_upper.minCoeff());
  if (!(s.m3_initial_box < s.m3_box))
    throw std::invalid_argument("controller_comparison: m3_initial_box = " + format_number(s.m3_initial_box) + "; expected < " +
                                format_number(s.m3_box) + ", the certified region of " + s.m3_metric_path);
  // L_q = L_phi: |grad q| = |Q e| <= weight sqrt(3) box on the certified box.
  s0.lemma3.lipschitz_running = s.m3_state_weight * std::sqrt(3.0) * s.m3_box;
  s0.lemma3.lipschitz_terminal = s0.lemma3.lipschitz_running;
  rmppi::validate(s0);
  ccm::GeodesicSettings geodesic;
  geodesic.tolerance = s.m3_geodesic_tolerance;
  RegulationTask::Model model;
  model.dt = s.m3_dt;
  const RegulationTask task0{model,        cost, unsaturated_ccm_feedback<RegulationTask::Sys, 8>(metric, geodesic),
                             s.m3_steps,   s.m3_initial_box, s.m3_goal_radius,
                             std::max(1, static_cast<int>(std::lround(s.m3_window / model.dt))), s.m3_metric_path, geodesic};
  ex.m3_tasks.assign(ex.m3_settings.size(), task0);
  s.m3_beta = s0.beta, s.candidates = s0.candidates;
  const auto ilqg = manchester3_ilqg(model);
  s.m3_ilqg_q = diagonal_of(ilqg), s.m3_ilqg_r = ilqg.R(0, 0);
}

Experiment build_experiment(Spec& s) {
  Experiment ex;
  if (s.circle) build_circle(s, ex);
  if (s.manchester) build_manchester(s, ex);
  if (s.candidates != kCandidates)
    throw std::logic_error("controller_comparison: the sampler settings have " + std::to_string(s.candidates) +
                           " RMPPI candidates; the histograms expect " + std::to_string(kCandidates));
  return ex;
}

// ================================================================ one seed

// The CPU back end with the scalar executor: rmppi::Mppi / TubeMppi / Rmppi in double, one thread each.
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

/// One closed-loop run on the Spec's back end.
struct Runner {
  const Spec& spec;
  template <class Task>
  RunResult operator()(Kind kind, const Task& task, const rmppi::Settings<double, Task::Model::kNU>& s, const Disturbance& d,
                       std::uint64_t seed) const {
#if defined(CCMKIT_NOTEBOOK_CUDA)
    if (spec.gpu) return comparison::run_one_gpu(kind, task, s, d, seed);
#endif
    if (spec.gpu) throw std::logic_error("controller_comparison: GPU back end chosen in a build without it");
#if defined(CCMKIT_HAVE_XSIMD)
    if (spec.executor == "simd") return comparison::run_one_simd(kind, task, s, d, seed);
#endif
    return run_cpu_controller(kind, task, s, d, seed);
  }
};

// A seed's record: for every run (settings x controllers of the circle task, then of Manchester-3)
// its 16 scalar results; seed 0 adds every run's traces (length, then values). Doubles exactly
// (campaign::exact), so decoding gives the same bits.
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

/// Every selected setting x controller of both tasks for one seed (in the order of the record).
std::string run_seed_record(const Spec& spec, const Experiment& ex, long long seed) {
  const Runner runner{spec};
  std::vector<RunResult> runs;
  for (std::size_t si = 0; si < ex.di_settings.size(); ++si)
    for (Kind kind : kKinds)
      runs.push_back(comparison::run_seed(kind, ex.di_tasks[si], ex.di_s0, ex.di_settings[si].disturbance, spec.seed, seed, runner));
  for (std::size_t si = 0; si < ex.m3_settings.size(); ++si)
    for (Kind kind : kKinds)
      runs.push_back(comparison::run_seed(kind, ex.m3_tasks[si], ex.m3_s0, ex.m3_settings[si].disturbance, spec.seed, seed, runner));
  return encode_seed(runs, seed == 0);
}

// ================================================================ records -> outcomes -> tables

/// The runs of one task, decoded from the records.
struct TaskOutcomes {
  std::string task;  // "circle", "Manchester-3"
  std::vector<Setting> settings;
  std::vector<std::vector<RunResult>> runs;  // [setting * 4 + controller][seed position]
  std::vector<Cell> cells;                   // the same order
};
struct Outcomes {
  std::vector<long long> seeds;  // in order
  bool has_seed0 = false;        // the traces (seed 0's runs) are in the cells
  TaskOutcomes circle, m3;
};

Outcomes decode_outcomes(const Spec& spec, const std::vector<campaign::Record>& records) {
  Outcomes o;
  o.circle = {"circle", circle_settings_of(spec), {}, {}};
  o.m3 = {"Manchester-3", m3_settings_of(spec), {}, {}};
  const std::size_t n_circle = o.circle.settings.size() * kKinds.size();
  const std::size_t n_runs = n_circle + o.m3.settings.size() * kKinds.size();
  o.circle.runs.resize(n_circle);
  o.m3.runs.resize(n_runs - n_circle);
  std::vector<RunResult> seed0;
  for (const auto& rec : records) {
    auto runs = decode_seed(rec.text, n_runs, rec.seed == 0, rec.seed);
    o.seeds.push_back(rec.seed);
    for (std::size_t k = 0; k < n_runs; ++k) (k < n_circle ? o.circle.runs[k] : o.m3.runs[k - n_circle]).push_back(runs[k]);
    if (rec.seed == 0) seed0 = std::move(runs);
  }
  o.has_seed0 = !seed0.empty();
  const auto cells_of = [&](TaskOutcomes& t, std::size_t first_run, bool inside_only) {
    for (std::size_t k = 0; k < t.runs.size(); ++k)
      t.cells.push_back(comparison::aggregate_cell(t.settings[k / kKinds.size()].name, kKinds[k % kKinds.size()], t.runs[k],
                                                   inside_only, o.has_seed0 ? &seed0[first_run + k] : nullptr));
  };
  cells_of(o.circle, 0, false);
  cells_of(o.m3, n_circle, true);  // Manchester-3: the final distance of the runs that stayed in the region
  return o;
}

using Col = ResultsTable::Column;
using Type = ResultsTable::Type;
constexpr Type kInt = Type::kInteger, kReal = Type::kReal, kText = Type::kText;

/// runs.csv: one row per task, setting, controller and seed.
ResultsTable runs_table(const Outcomes& o) {
  ResultsTable t({{"task", kText}, {"setting", kText}, {"controller", kText}, {"seed", kInt}, {"failed", kInt},
                  {"crashed_steps", kInt}, {"left_region", kInt}, {"not_regulated", kInt}, {"performance", kReal},
                  {"regulation_time", kReal}, {"spikes", kInt}, {"finite", kInt}});
  for (const TaskOutcomes* task : {&o.circle, &o.m3})
    for (std::size_t k = 0; k < task->runs.size(); ++k)
      for (std::size_t j = 0; j < task->runs[k].size(); ++j) {
        const RunResult& r = task->runs[k][j];
        t.add_row({task->task, task->settings[k / kKinds.size()].name, std::string(name_of(kKinds[k % kKinds.size()])),
                   o.seeds[j], (long long)r.failed, (long long)r.crashed_steps, (long long)r.left_region,
                   (long long)r.not_regulated, r.performance, r.regulation_time, (long long)r.spikes, (long long)r.finite});
      }
  return t;
}

/// comparisons.csv: the paired comparisons on the same seeds, every controller against MPPI and
/// RMPPI-CCM against RMPPI-iLQG, per task and setting.
ResultsTable comparisons_table(const Outcomes& o) {
  ResultsTable t({{"task", kText}, {"setting", kText}, {"controller_a", kText}, {"controller_b", kText}, {"seeds", kInt},
                  {"failures_a", kInt}, {"failures_b", kInt}, {"only_a", kInt}, {"only_b", kInt}, {"difference", kReal},
                  {"difference_lo", kReal}, {"difference_hi", kReal}, {"mcnemar_p", kReal}});
  const std::array<std::pair<std::size_t, std::size_t>, 4> pairs{{{1, 0}, {2, 0}, {3, 0}, {3, 2}}};
  for (const TaskOutcomes* task : {&o.circle, &o.m3})
    for (std::size_t si = 0; si < task->settings.size(); ++si)
      for (const auto& [a, b] : pairs) {
        const auto failed = [&](std::size_t ki) {
          std::vector<bool> f;
          for (const auto& r : task->runs[si * kKinds.size() + ki]) f.push_back(r.failed);
          return f;
        };
        const auto c = paired_failure_comparison(failed(a), failed(b), kBootstrapResamples, 1 + 7919ull * si + 31 * a + b);
        t.add_row({task->task, task->settings[si].name, std::string(name_of(kKinds[a])), std::string(name_of(kKinds[b])),
                   (long long)c.seeds, (long long)c.failures_a, (long long)c.failures_b, (long long)c.only_a,
                   (long long)c.only_b, c.difference, c.difference_interval.lo, c.difference_interval.hi, c.p_value});
      }
  return t;
}

// Bootstrap interval of the mean of the finite values (nan when there are none).
Interval finite_mean_interval(const std::vector<double>& values, std::uint64_t seed) {
  std::vector<double> v;
  for (double x : values)
    if (std::isfinite(x)) v.push_back(x);
  if (v.empty()) return {std::nan(""), std::nan("")};
  return bootstrap_mean_interval(v, kBootstrapResamples, seed);
}

/// summary.csv (circle task): one row per setting and controller.
ResultsTable circle_summary_table(const TaskOutcomes& t) {
  ResultsTable table({{"setting", kText}, {"controller", kText}, {"failures", kInt}, {"seeds", kInt},
                      {"crashed_steps_mean", kReal}, {"mean_speed", kReal}, {"spikes_mean", kReal}, {"failure_rate_lo", kReal},
                      {"failure_rate_hi", kReal}, {"mean_speed_lo", kReal}, {"mean_speed_hi", kReal}, {"finite", kInt}});
  for (std::size_t i = 0; i < t.cells.size(); ++i) {
    const Cell& c = t.cells[i];
    const Interval w = wilson_interval(c.failures, c.seeds);
    std::vector<double> speeds;
    for (const auto& r : t.runs[i]) speeds.push_back(r.performance);
    const Interval sp = finite_mean_interval(speeds, 11 + i);
    table.add_row({c.setting, c.controller, (long long)c.failures, (long long)c.seeds, c.crashed_steps, c.performance, c.spikes,
                   w.lo, w.hi, sp.lo, sp.hi, (long long)c.finite});
  }
  return table;
}

/// manchester3_summary.csv: one row per setting and controller; the final distance is over the
/// final_distance_runs runs that stayed in the region (-1 where there are none: a finite CSV).
ResultsTable m3_summary_table(const TaskOutcomes& t) {
  ResultsTable table({{"setting", kText}, {"controller", kText}, {"failures", kInt}, {"left_region", kInt},
                      {"not_regulated", kInt}, {"seeds", kInt}, {"final_distance_runs", kInt}, {"final_distance_mean", kReal},
                      {"regulation_time_mean", kReal}, {"spikes_mean", kReal}, {"failure_rate_lo", kReal},
                      {"failure_rate_hi", kReal}, {"final_distance_lo", kReal}, {"final_distance_hi", kReal}, {"finite", kInt}});
  for (std::size_t i = 0; i < t.cells.size(); ++i) {
    const Cell& c = t.cells[i];
    const Interval w = wilson_interval(c.failures, c.seeds);
    std::vector<double> distances;
    for (const auto& r : t.runs[i])
      if (!r.left_region) distances.push_back(r.performance);
    const Interval fd = finite_mean_interval(distances, 23 + i);
    const bool any = !distances.empty();
    table.add_row({c.setting, c.controller, (long long)c.failures, (long long)c.left_region, (long long)c.not_regulated,
                   (long long)c.seeds, (long long)c.performance_runs, c.performance_runs > 0 ? c.performance : -1.0,
                   c.regulation_time, c.spikes, w.lo, w.hi, any ? fd.lo : -1.0, any ? fd.hi : -1.0, (long long)c.finite});
  }
  return table;
}

// ================================================================ the report (from the Spec and the tables)

std::string percent(double v) { return format_number(100 * v, 3) + "%"; }
std::string percent_points(double v) { return format_number(100 * v, 3) + " pp"; }
// (ostringstream rather than "[" + std::string: GCC 12's -Wrestrict false positive on the latter.)
std::string bracket(const std::string& lo, const std::string& hi) {
  std::ostringstream o;
  o << '[' << lo << ", " << hi << ']';
  return o.str();
}
std::string number(double v, int digits = 3) { return format_number(v, digits); }
std::string integer_text(long long v) { return std::to_string(v); }
// "3 / 20 (15%, [5.24%, 36%])" from a summary table's row.
std::string failures_text(const ResultsTable& t, std::size_t row) {
  const long long f = t.integer(row, "failures"), n = t.integer(row, "seeds");
  std::ostringstream o;
  o << f << " / " << n << " (" << percent(double(f) / double(n)) << ", "
    << bracket(percent(t.real(row, "failure_rate_lo")), percent(t.real(row, "failure_rate_hi"))) << ")";
  return o.str();
}
std::string vector_text(const std::vector<double>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + number(v[i]);
  return s;
}

std::string backend_note(const Spec& s) {
  if (s.gpu)
    return "GPU, " + s.device +
           " (rmppi::cuda::GpuMppi / GpuTubeMppi / GpuRmppi in float; iLQG gains recomputed on the device; host threads run "
           "seeds in parallel)";
  if (s.executor == "simd")
    return "CPU, batched SIMD executor (rmppi::BatchedMppi / BatchedTubeMppi / BatchedRmppi in float, two SIMD batches of "
           "samples per rollout call, one thread per controller; threads and processes run seeds in parallel)";
  return "CPU, scalar executor (rmppi::Mppi / TubeMppi / Rmppi in double, one thread per controller; threads and processes "
         "run seeds in parallel)";
}

const Setting& setting_named(const TaskOutcomes& t, const std::string& name) {
  for (const auto& st : t.settings)
    if (st.name == name) return st;
  throw std::logic_error("controller_comparison: no setting " + name);
}
std::string disturbance_label(const Setting& st, const char* kick_unit) {
  return st.name + " (noise x" + number(st.disturbance.noise_ratio) + ", kicks " + number(st.disturbance.kick_std, 2) +
         kick_unit + ")";
}

/// The failures of (setting, controller) in a summary table ("-" where that cell was not run).
std::string failures_of(const ResultsTable& t, const std::string& setting, Kind kind) {
  for (std::size_t r = 0; r < t.rows(); ++r)
    if (t.text(r, "setting") == setting && t.text(r, "controller") == name_of(kind)) return integer_text(t.integer(r, "failures"));
  return "-";
}

void render_comparisons(const ResultsTable& t, const std::string& task, const std::string& title, MarkdownReport& rep) {
  std::vector<std::vector<std::string>> rows;
  for (std::size_t r = 0; r < t.rows(); ++r) {
    if (t.text(r, "task") != task) continue;
    rows.push_back({t.text(r, "setting"), t.text(r, "controller_a") + " - " + t.text(r, "controller_b"),
                    integer_text(t.integer(r, "failures_a")) + " / " + integer_text(t.integer(r, "failures_b")),
                    integer_text(t.integer(r, "only_a")) + " / " + integer_text(t.integer(r, "only_b")),
                    percent_points(t.real(r, "difference")),
                    bracket(percent_points(t.real(r, "difference_lo")), percent_points(t.real(r, "difference_hi"))),
                    number(t.real(r, "mcnemar_p"))});
  }
  rep.heading("Paired comparisons, " + title, 3);
  rep.table({"setting", "A - B", "failures A / B", "only A failed / only B failed", "failure-rate difference",
             "95% paired bootstrap", "exact McNemar p"},
            rows);
}

// Per setting: the seed-0 trace of every controller (padded with its last value after a stop).
void write_traces(const TaskOutcomes& t, bool distance, double dt, const std::string& prefix, const std::string& title,
                  const std::string& ylabel, bool log_y, const std::filesystem::path& out, MarkdownReport& report) {
  for (const Setting& st : t.settings) {
    std::vector<std::string> cols{"t"};
    std::vector<const std::vector<double>*> series;
    for (const auto& c : t.cells)
      if (c.setting == st.name) {
        cols.push_back(c.controller);
        series.push_back(distance ? &c.distance : &c.free_energy);
      }
    std::size_t len = 0;
    for (const auto* s : series) len = std::max(len, s->size());
    CsvTable table(cols);
    for (std::size_t k = 0; k < len; ++k) {
      std::vector<double> row{double(k) * dt};
      for (const auto* s : series) row.push_back(s->empty() ? 0.0 : (*s)[std::min(k, s->size() - 1)]);
      table.add_row(row);
    }
    const std::string base = prefix + st.name;
    const auto csv = out / (base + ".csv");
    table.write(csv);
    std::vector<PlotSeries> ps;
    for (std::size_t i = 1; i < cols.size(); ++i) ps.push_back({csv, 1, int(i) + 1, cols[i], "lines"});
    if (plot_png(out / (base + ".png"), ps, {title + ", " + st.name + " (seed 0)", "t [s]", ylabel, log_y}))
      report.image(title + " " + st.name, base + ".png");
  }
}

// The RMPPI candidate histogram of a task (one column per setting and RMPPI variant): <prefix>candidates.csv/.png.
void write_histogram(const TaskOutcomes& t, const std::filesystem::path& out, const std::string& prefix, MarkdownReport& report) {
  std::vector<std::string> cols{"candidate"};
  std::vector<const Cell*> rm;
  for (const auto& c : t.cells)
    if (c.controller == name_of(Kind::kRmppiIlqg) || c.controller == name_of(Kind::kRmppiCcm)) {
      cols.push_back(c.setting + (c.controller == name_of(Kind::kRmppiCcm) ? "_ccm" : "_ilqg"));
      rm.push_back(&c);
    }
  CsvTable h(cols);
  for (int i = 0; i < kCandidates; ++i) {
    std::vector<double> row{double(i)};
    for (const auto* c : rm) row.push_back(double(c->candidates[static_cast<std::size_t>(i)]));
    h.add_row(row);
  }
  const auto csv = out / (prefix + "candidates.csv");
  h.write(csv);
  std::vector<PlotSeries> ps;
  for (std::size_t i = 1; i < cols.size(); ++i) ps.push_back({csv, 1, int(i) + 1, cols[i], "linespoints"});
  const std::string png = prefix + "candidates.png";
  if (plot_png(out / png, ps,
               {t.task + " task: chosen nominal candidate (0 = x*_{t-1}, 4 = propagated x*_t, 8 = x_t)", "candidate",
                "count over all steps and seeds", false}))
    report.image("candidate histogram, " + t.task + " task", png);
}

std::string seeds_text(const Spec& s) {
  return std::to_string(s.seeds) + " seeds (indices " + std::to_string(s.first_seed) + " to " +
         std::to_string(s.first_seed + s.seeds - 1) + ", base seed " + std::to_string(s.seed) + ")";
}

void render_intro(const Spec& s, MarkdownReport& report) {
  report.paragraph("Back end: " + backend_note(s) + "; chosen by " + s.backend_reason +
                   ". The plant, its noise and kicks and every measurement are simulated in double on the host.");
  report.paragraph("Every controller runs " + seeds_text(s) +
                   " per setting, the same seeds for every controller. Tube-MPPI and RMPPI-iLQG use iLQG tracking gains "
                   "recomputed along the nominal every step; RMPPI-CCM uses the min-norm CCM law of the committed "
                   "certified metric (through rmppi::FixedFeedback; the geodesic is solved in every rollout step). A "
                   "free-energy spike is a step where the free energy F_MC of the real state exceeds the threshold alpha "
                   "(the same alpha that drives the Tube-MPPI reset and the RMPPI candidate choice).");
  report.paragraph("Statistics: failure rates with 95% Wilson score intervals; mean speed and final distance with 95% "
                   "percentile bootstrap intervals (" + std::to_string(kBootstrapResamples) +
                   " resamples of the seeds); controllers compared on the same seeds "
                   "by the exact McNemar test (two-sided, on the seeds where exactly one of the two failed) and a 95% "
                   "paired bootstrap interval of the difference of the failure rates (comparisons.csv). The intervals are "
                   "per cell, not corrected for the number of comparisons. Per-seed results: runs.csv. The experiment's "
                   "specification: spec.txt (`--report-only` re-renders this report from it and the records).");
}

void render_circle_setup(const Spec& s, MarkdownReport& report) {
  report.heading("Double-integrator circle task");
  report.paragraph("Double integrator (Euler, dt = " + number(s.di_dt) + " s) tracking a circle of radius " +
                   number(s.di_radius) + " m counter-clockwise at " + number(s.di_speed) +
                   " m/s; a run fails when it leaves the annulus [" + number(s.di_radius - s.di_half_width, 4) + ", " +
                   number(s.di_radius + s.di_half_width, 4) + "] m at any step. Each controller: " +
                   integer_text(s.z.samples) + " rollouts x " + integer_text(s.z.horizon) + " steps, lambda = " +
                   number(s.di_lambda) + ", Sigma = " + number(s.di_sigma) + " I, beta = " + number(s.di_beta) +
                   ", alpha = " + number(s.di_alpha, 6) +
                   " (above the steady-state free energy), initial sequence the circle's centripetal acceleration, |u_i| "
                   "<= " + number(s.di_u_max) + "; RMPPI with " + integer_text(s.candidates) + " candidates x " +
                   integer_text(s.z.candidate_samples) + " samples. iLQG gains: Q = diag(" + vector_text(s.di_ilqg_q) +
                   "), R = " + number(s.di_ilqg_r) + " I. CCM: " + s.di_metric_shown + " (constant metric, lambda = " +
                   number(s.di_metric_lambda) + ", w_upper / w_lower = " + number(s.di_metric_cond) +
                   "). The plant adds control noise whose variance is the stated multiple of Sigma and velocity kicks "
                   "every " + integer_text(s.kick_period) + " steps. " + integer_text(s.seeds) + " seeds x " +
                   integer_text(s.steps) + " steps per cell.");
}

void render_circle(const Spec& s, const Outcomes& o, const ResultsTable& comparisons, const std::filesystem::path& out,
                   MarkdownReport& report, ProgramSummary& sum) {
  render_circle_setup(s, report);
  const ResultsTable t = circle_summary_table(o.circle);
  t.write(out / "summary.csv");
  std::vector<std::vector<std::string>> rows;
  for (std::size_t r = 0; r < t.rows(); ++r) {
    sum.ok = sum.ok && t.integer(r, "finite") != 0;
    rows.push_back({disturbance_label(setting_named(o.circle, t.text(r, "setting")), " m/s"), t.text(r, "controller"),
                    failures_text(t, r), number(t.real(r, "crashed_steps_mean")),
                    number(t.real(r, "mean_speed")) + " " +
                        bracket(number(t.real(r, "mean_speed_lo")), number(t.real(r, "mean_speed_hi"))),
                    number(t.real(r, "spikes_mean")), t.integer(r, "finite") ? "yes" : "NO"});
  }
  report.table({"setting", "controller", "runs that left the annulus [95% Wilson]", "crashed steps per run",
                "mean speed [m/s] [95% bootstrap]", "steps with F_MC > alpha per run", "all finite"},
               rows);
  render_comparisons(comparisons, o.circle.task, "circle task", report);
  write_histogram(o.circle, out, "", report);
  if (o.has_seed0)
    write_traces(o.circle, false, s.di_dt, "free_energy_", "Free energy F_MC of the real state", "F_MC", true, out, report);
  sum.headlines.push_back("circle task, robust cost: " + failures_of(t, "robust", Kind::kMppi) + " MPPI vs " +
                          failures_of(t, "robust", Kind::kRmppiIlqg) + " RMPPI-iLQG vs " +
                          failures_of(t, "robust", Kind::kRmppiCcm) + " RMPPI-CCM failures out of " + integer_text(s.seeds) +
                          " runs");
}

void render_m3_setup(const Spec& s, MarkdownReport& report) {
  report.heading("Manchester-3 regulation");
  const std::string box = number(s.m3_initial_box);
  report.paragraph(
      "Manchester-3 (RK4, dt = " + number(s.m3_dt) + " s) regulated to the origin from initial states uniform in [-" + box +
      ", " + box + "]^3 (seed-dependent, the same for every controller), " + integer_text(s.m3_steps) + " steps (" +
      number(s.m3_steps * s.m3_dt) + " s). Cost q = phi = " + number(s.m3_state_weight / 2) + " |x|^2; each controller: " +
      integer_text(s.z.m3_samples) + " rollouts x " + integer_text(s.z.m3_horizon) + " steps, lambda = " +
      number(s.m3_lambda) + ", Sigma = " + number(s.m3_sigma) + ", beta = " + number(s.m3_beta) + ", alpha = " +
      number(s.m3_alpha, 6) + ", |u| <= " + number(s.m3_u_max) + ", initial sequence 0; RMPPI with " +
      integer_text(s.candidates) + " candidates x " + integer_text(s.z.m3_candidate_samples) +
      " samples. iLQG gains: Q = diag(" + vector_text(s.m3_ilqg_q) + "), R = " + number(s.m3_ilqg_r) + ". CCM: " +
      s.m3_metric_shown + " (lambda = " + number(s.m3_metric_lambda) + ", w_upper / w_lower = " + number(s.m3_metric_cond, 4) +
      ", certified on |x_i| <= " + number(s.m3_box) + ", geodesics to a relative energy error of " +
      number(s.m3_geodesic_tolerance) +
      "). The plant adds control noise whose variance is the stated multiple of Sigma and kicks every " +
      integer_text(s.m3_kick_period) + " steps that add N(0, kick^2) to every coordinate (actuated or not).");
  report.paragraph("**Failure**: the run leaves the metric's certified region |x_i| <= " + number(s.m3_box) +
                   " at any step (the run stops there), or it is not regulated: its mean |x| over the last " +
                   number(s.m3_window) + " s is above the goal radius " + number(s.m3_goal_radius) +
                   ". **Final distance**: mean |x| over the last " + number(s.m3_window) +
                   " s, averaged over the runs that stayed in the region. **Regulation time**: first time |x| <= the goal "
                   "radius, averaged over all runs; a run that never gets there counts the full duration.");
}

void render_m3(const Spec& s, const Outcomes& o, const ResultsTable& comparisons, const std::filesystem::path& out,
               MarkdownReport& report, ProgramSummary& sum) {
  render_m3_setup(s, report);
  const ResultsTable t = m3_summary_table(o.m3);
  t.write(out / "manchester3_summary.csv");
  std::vector<std::vector<std::string>> rows;
  for (std::size_t r = 0; r < t.rows(); ++r) {
    sum.ok = sum.ok && t.integer(r, "finite") != 0;
    const bool any = t.integer(r, "final_distance_runs") > 0;
    rows.push_back({disturbance_label(setting_named(o.m3, t.text(r, "setting")), ""), t.text(r, "controller"),
                    failures_text(t, r),
                    integer_text(t.integer(r, "left_region")) + " / " + integer_text(t.integer(r, "not_regulated")),
                    any ? number(t.real(r, "final_distance_mean")) + " " +
                              bracket(number(t.real(r, "final_distance_lo")), number(t.real(r, "final_distance_hi")))
                        : std::string("- (every run left the region)"),
                    number(t.real(r, "regulation_time_mean")), number(t.real(r, "spikes_mean")),
                    t.integer(r, "finite") ? "yes" : "NO"});
  }
  report.table({"setting", "controller", "failed runs [95% Wilson]", "left region / not regulated",
                "final distance [95% bootstrap]", "regulation time [s]", "steps with F_MC > alpha per run", "all finite"},
               rows);
  report.paragraph("manchester3_summary.csv: final distance -1 where every run left the region (final_distance_runs = 0).");
  render_comparisons(comparisons, o.m3.task, "Manchester-3", report);
  write_histogram(o.m3, out, "manchester3_", report);
  if (o.has_seed0) {
    write_traces(o.m3, true, s.m3_dt, "manchester3_distance_", "Manchester-3 |x|", "|x|", false, out, report);
    write_traces(o.m3, false, s.m3_dt, "manchester3_free_energy_", "Manchester-3 free energy F_MC of the real state", "F_MC",
                 true, out, report);
  }
  const std::string st = o.m3.settings.front().name;
  sum.headlines.push_back("Manchester-3 regulation (" + st + "): failures MPPI " + failures_of(t, st, Kind::kMppi) +
                          ", Tube-MPPI " + failures_of(t, st, Kind::kTube) + ", RMPPI-iLQG " +
                          failures_of(t, st, Kind::kRmppiIlqg) + ", RMPPI-CCM " + failures_of(t, st, Kind::kRmppiCcm) +
                          " of " + integer_text(s.seeds));
}

/// The failure table over both tasks, from the two summary tables (read back: the renderer prints the tables' numbers).
void render_failures(const Outcomes& o, MarkdownReport& report) {
  std::vector<std::vector<std::string>> rows;
  for (const TaskOutcomes* task : {&o.circle, &o.m3}) {
    if (task->cells.empty()) continue;
    const ResultsTable t = task == &o.circle ? circle_summary_table(*task) : m3_summary_table(*task);
    for (const Setting& st : task->settings) {
      std::vector<std::string> row{task->task, st.name};
      for (std::size_t r = 0; r < t.rows(); ++r)
        if (t.text(r, "setting") == st.name) row.push_back(failures_text(t, r));
      rows.push_back(row);
    }
  }
  report.heading("Failures per controller [95% Wilson interval of the failure rate]");
  report.table({"task", "setting", "MPPI", "Tube-MPPI", "RMPPI-iLQG", "RMPPI-CCM"}, rows);
}

/// Every output of a finished campaign, from its Spec and records alone (no metric file, no device).
ProgramSummary render_outputs(const Spec& s, const std::vector<campaign::Record>& records, const std::filesystem::path& out) {
  const Outcomes o = decode_outcomes(s, records);
  std::filesystem::create_directories(out);
  ProgramSummary sum;
  sum.name = kProgram;
  MarkdownReport report("MPPI vs Tube-MPPI vs RMPPI (iLQG and CCM feedback): circle task and Manchester-3 regulation");
  render_intro(s, report);
  const ResultsTable comparisons = comparisons_table(o);
  if (s.circle) render_circle(s, o, comparisons, out, report, sum);
  if (s.manchester) render_m3(s, o, comparisons, out, report, sum);
  if (!o.has_seed0) report.paragraph("Seed 0 is not in this campaign's range: no per-step traces.");
  render_failures(o, report);
  runs_table(o).write(out / "runs.csv");
  comparisons.write(out / "comparisons.csv");
  sum.report = out / "report.md";
  campaign::write_output(sum.report, report.text());
  sum.headlines.push_back(std::string("back end: ") + (s.gpu ? "GPU, " + s.device : std::string("CPU")) + " (" +
                          s.backend_reason + "); circle " + integer_text(s.z.samples) + " samples, Manchester-3 " +
                          integer_text(s.z.m3_samples) + " samples");
  return sum;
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
  Spec spec = resolve_spec(cs);
  const Experiment ex = build_experiment(spec);
  const campaign::Communicator& comm = cs.run.comm ? *cs.run.comm : campaign::single_process();
  const bool talk = comm.rank() == 0;  // -q silences the progress line only
  const ComparisonSizes& z = spec.z;
  if (talk)
    std::cout << "ccmkit_controller_comparison: back end " << backend_note(spec) << "; chosen by " << spec.backend_reason << "\n"
              << "ccmkit_controller_comparison: circle " << z.samples << " samples x " << z.horizon << " steps, RMPPI "
              << spec.candidates << " x " << z.candidate_samples << "; Manchester-3 " << z.m3_samples << " samples x "
              << z.m3_horizon << " steps, RMPPI " << spec.candidates << " x " << z.m3_candidate_samples << "; " << cs.threads
              << " thread(s) per process, " << comm.size() << " process(es)\n";
  campaign::CampaignSettings camp;
  camp.seeds = {spec.first_seed, spec.first_seed + spec.seeds};
  camp.threads = cs.threads;
  camp.control = cs.run;
  const auto t0 = std::chrono::steady_clock::now();
  const campaign::CampaignResult result = campaign::run_campaign(
      camp, out / "campaign", kProgram, fingerprint(spec), [&](long long seed) { return run_seed_record(spec, ex, seed); });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!result.writes_outputs) {
    ProgramSummary sum;
    sum.name = kProgram;
    sum.report = out / "campaign";
    sum.headlines.push_back("controller_comparison " +
                            (cs.run.shard ? "shard " + std::to_string(cs.run.shard->index) + "/" + std::to_string(cs.run.shard->count)
                                          : "rank " + std::to_string(comm.rank())) +
                            ": " + std::to_string(result.computed) + " seed(s) run, " + std::to_string(result.reused) +
                            " from records, in " + format_number(wall, 3) + " s; records in " + (out / "campaign").string());
    return sum;
  }
  if (talk)
    std::cout << "ccmkit_controller_comparison: " << result.records.size() << " seeds (" << result.computed << " run here, "
              << result.reused << " from records) in " << format_number(wall, 4) << " s\n";
  std::filesystem::create_directories(out);
  campaign::write_output(out / "spec.txt", spec::text_of(spec, [](const Spec& s, auto& w) { visit_fields(s, w); }));
  return render_outputs(spec, result.records, out);
}

ProgramSummary render_controller_comparison_report(const std::filesystem::path& dir) {
  Spec spec;
  spec::SpecReader reader = spec::SpecReader::from_file(dir / "spec.txt");
  visit_fields(spec, reader);
  reader.finish();
  std::vector<campaign::Record> records;
  for (auto& r : campaign::read_records(dir / "campaign", kProgram, fingerprint(spec)))
    if (r.seed >= spec.first_seed && r.seed < spec.first_seed + spec.seeds) records.push_back(std::move(r));
  if (static_cast<long long>(records.size()) != spec.seeds)
    throw std::runtime_error("controller_comparison: " + (dir / "campaign").string() + " holds " +
                             std::to_string(records.size()) + " records of this specification; expected " +
                             std::to_string(spec.seeds) + " (an unfinished campaign: run it with --resume or --merge)");
  return render_outputs(spec, records, dir);
}

}  // namespace ccmkit::notebooks
