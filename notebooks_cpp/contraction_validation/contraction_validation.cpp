#include "contraction_validation/contraction_validation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <iostream>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ilqg/ilqg.hpp"
#include "ccmkit/systems/systems.hpp"
#include "campaign.hpp"
#include "report.hpp"
#include "metrics.hpp"
#include "spec_file.hpp"
#include "statistics.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed metric files are read from the source tree)"
#endif

// The program as a pipeline (as controller_comparison):
//   ContractionValidationSettings --resolve_spec--> Spec (every constant of the experiment, once)
//   Spec --build_*--> the two experiments (nominals, metrics, feedbacks; fills the Spec's derived facts)
//   (experiments, trial) --run_trial_record--> one campaign record (TrialResults, encode/decode)
//   records --decode--> trials --summary_table--> ResultsTable (typed columns)
//   (Spec, trials) --render_outputs--> report.md, CSV, PNG (prints only the Spec's and the table's numbers)
// The Spec is written to <out>/spec.txt; --report-only DIR reads it and the records back and renders.

namespace ccmkit::notebooks {

namespace {

constexpr int kMaxTerms = 16;  // metric capacity (Manchester-3, degree 2 in (x1, x2): 6 monomials)

enum class Controller { kCcm, kIlqg };
const char* label(Controller c) { return c == Controller::kCcm ? "CCM" : "iLQG"; }

struct Condition {
  const char* name;
  bool saturate;
  bool disturb;
};
constexpr std::array<Condition, 4> kConditions{{{"ideal", false, false},
                                                {"saturated", true, false},
                                                {"disturbed", false, true},
                                                {"saturated+disturbed", true, true}}};

struct TrialResult {
  std::vector<double> d_ratio, e_ratio;  // d_t / d_0 and e_t / e_0
  int riemannian_ok_steps = 0, euclid_paper_ok_steps = 0, euclid_ccm_ok_steps = 0, steps = 0;
  int saturated_steps = 0, out_of_region_steps = 0;
  double lambda_fit = 0;
  bool finite = true;
  bool left_region = false;
};


double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = q * double(v.size() - 1);
  const auto i = static_cast<std::size_t>(pos);
  const double f = pos - double(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

void check(const ContractionValidationSettings& s) {
  const auto bad = [](const std::string& name, double v, const char* expected) {
    throw std::invalid_argument("contraction_validation: " + name + " = " + format_number(v) + "; expected " + expected);
  };
  if (s.trials < 1) bad("trials", s.trials, ">= 1");
  if (!(s.dt > 0 && s.dt <= 0.1)) bad("dt", s.dt, "in (0, 0.1] s");
  if (!(s.duration >= 2 * s.dt)) bad("duration", s.duration, ">= 2 dt");
  if (!(s.offset > 0)) bad("offset", s.offset, "> 0");
  if (!(s.disturbance_std >= 0)) bad("disturbance_std", s.disturbance_std, ">= 0");
  if (!(s.saturation_margin >= 0)) bad("saturation_margin", s.saturation_margin, ">= 0");
  if (!(s.tolerance >= 0 && s.tolerance < 1)) bad("tolerance", s.tolerance, "in [0, 1)");
  if (!(s.rate_fit_window > 0)) bad("rate_fit_window", s.rate_fit_window, "> 0 s");
  if (s.threads < 1) bad("threads", s.threads, ">= 1");
}

// One system's experiment: the nominal trajectory, the two feedbacks and the certified metric.
template <ControlAffineSystem Sys>
struct Experiment {
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  using Model = DiscretizedSystem<Sys, RungeKutta4>;
  using Ccm = ccm::CcmFeedback<Sys, kMaxTerms>;
  using Metric = typename Ccm::Metric;

  std::string name;
  Sys sys;
  Metric metric;
  std::vector<State> xs;
  std::vector<Control> us;
  Control sat_lower, sat_upper;
  double condition_number = 1;
};

// Hash of a file's bytes (the metric a campaign's records were computed with).
std::string file_hash(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("contraction_validation: cannot read '" + path + "'");
  std::uint64_t h = 1469598103934665603ull;
  for (char c; in.get(c);) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return std::to_string(h);
}

constexpr const char* kProgram = "contraction_validation";

// ================================================================ specification

/// The experiment: the settings, and the constants of the two nominals and the iLQG gains (defined
/// here only); the fields marked "resolved" are read by build_* from the metric files and the
/// nominal the run computes, so the report cannot drift from the run.
struct Spec {
  int trials = 0;
  long long first_trial = 0;
  unsigned seed = 1;
  double duration = 0, dt = 0, offset = 0, disturbance_std = 0, saturation_margin = 0, tolerance = 0, rate_fit_window = 0;
  // Manchester-3 nominal: iLQG from m3_start to the origin, cost Q = I, R = m3_nominal_r, Qf = m3_nominal_qf I.
  std::vector<double> m3_start{1.0, 0.5, -0.5};
  double m3_nominal_r = 0.1, m3_nominal_qf = 10;
  int m3_nominal_iterations = 100;
  // Double-integrator nominal: a circle of this radius at angular rate omega (speed radius * omega).
  double di_radius = 2, di_omega = 0.5;
  // iLQG tracking gains along either nominal: time-varying LQR with Q = I, R = lqr_r I, Qf = lqr_qf I.
  double lqr_r = 0.1, lqr_qf = 10;
  int geodesic_degree = 0, geodesic_nodes = 0;  // resolved: ccm::GeodesicSettings' defaults
  double geodesic_tolerance = 0;                // resolved
  std::string m3_metric_path, m3_metric_hash, di_metric_path, di_metric_hash;  // resolved
  double m3_lambda = 0, m3_condition = 0, m3_box = 0, di_lambda = 0, di_condition = 0;  // resolved
  bool m3_nominal_in_region = true;  // resolved
  int steps() const { return static_cast<int>(std::lround(duration / dt)); }
};

template <class S, class Visit>
void visit_fields(S& s, Visit&& v) {
  v("trials", s.trials), v("first_trial", s.first_trial), v("seed", s.seed), v("duration", s.duration), v("dt", s.dt);
  v("offset", s.offset), v("disturbance_std", s.disturbance_std), v("saturation_margin", s.saturation_margin);
  v("tolerance", s.tolerance), v("rate_fit_window", s.rate_fit_window), v("m3_start", s.m3_start);
  v("m3_nominal_r", s.m3_nominal_r), v("m3_nominal_qf", s.m3_nominal_qf), v("m3_nominal_iterations", s.m3_nominal_iterations);
  v("di_radius", s.di_radius), v("di_omega", s.di_omega), v("lqr_r", s.lqr_r), v("lqr_qf", s.lqr_qf);
  v("geodesic_degree", s.geodesic_degree), v("geodesic_nodes", s.geodesic_nodes), v("geodesic_tolerance", s.geodesic_tolerance);
  v("m3_metric_path", s.m3_metric_path), v("m3_metric_hash", s.m3_metric_hash), v("di_metric_path", s.di_metric_path);
  v("di_metric_hash", s.di_metric_hash), v("m3_lambda", s.m3_lambda), v("m3_condition", s.m3_condition), v("m3_box", s.m3_box);
  v("di_lambda", s.di_lambda), v("di_condition", s.di_condition), v("m3_nominal_in_region", s.m3_nominal_in_region);
}

Spec resolve_spec(const ContractionValidationSettings& c) {
  check(c);
  Spec s;
  s.trials = c.trials, s.first_trial = c.first_trial, s.seed = c.seed, s.duration = c.duration, s.dt = c.dt;
  s.offset = c.offset, s.disturbance_std = c.disturbance_std, s.saturation_margin = c.saturation_margin;
  s.tolerance = c.tolerance, s.rate_fit_window = c.rate_fit_window;
  const ccm::GeodesicSettings geodesic;
  s.geodesic_degree = geodesic.degree, s.geodesic_nodes = geodesic.nodes, s.geodesic_tolerance = geodesic.tolerance;
  s.m3_metric_path = metric_path(CCMKIT_SOURCE_DIR, c.manchester_metric, "manchester3.json");
  s.di_metric_path = metric_path(CCMKIT_SOURCE_DIR, c.double_integrator_metric, "double_integrator.json");
  s.m3_metric_hash = file_hash(s.m3_metric_path);
  s.di_metric_hash = file_hash(s.di_metric_path);
  return s;
}

/// The records' fingerprint: the text of the program before its pipeline form (recorded campaigns still resume).
std::string fingerprint(const Spec& s) {
  std::ostringstream fp;
  fp << "contraction_validation v1 seed " << s.seed << " " << campaign::exact(s.duration) << " " << campaign::exact(s.dt) << " "
     << campaign::exact(s.offset) << " " << campaign::exact(s.disturbance_std) << " " << campaign::exact(s.saturation_margin) << " "
     << campaign::exact(s.tolerance) << " " << campaign::exact(s.rate_fit_window) << " metrics " << s.m3_metric_hash << " "
     << s.di_metric_hash;
  return fp.str();
}

// The saturation box of an experiment: the nominal's control range +- margin.
template <ControlAffineSystem Sys>
void set_saturation(Experiment<Sys>& ex, double margin) {
  ex.sat_lower = ex.sat_upper = ex.us[0];
  for (const auto& u : ex.us) {
    ex.sat_lower = ex.sat_lower.cwiseMin(u);
    ex.sat_upper = ex.sat_upper.cwiseMax(u);
  }
  ex.sat_lower.array() -= margin;
  ex.sat_upper.array() += margin;
}

/// Manchester-3 with the certified polynomial metric; nominal: an iLQG manoeuvre to the origin.
Experiment<Manchester3<double>> build_m3(Spec& s) {
  Experiment<Manchester3<double>> m3;
  m3.name = "manchester3";
  m3.metric = load_metric<Manchester3<double>, kMaxTerms>(s.m3_metric_path);
  m3.condition_number = double(m3.metric.w_upper) / double(m3.metric.w_lower);
  using Model = DiscretizedSystem<Manchester3<double>, RungeKutta4>;
  const Model model{m3.sys, s.dt};
  const ilqg::QuadraticTrackingCost<double, 3, 1> cost(Eigen::Matrix3d::Identity(),
                                                       Eigen::Matrix<double, 1, 1>::Identity() * s.m3_nominal_r,
                                                       Eigen::Matrix3d::Identity() * s.m3_nominal_qf, {Eigen::Vector3d::Zero()},
                                                       {Eigen::Matrix<double, 1, 1>::Zero()});
  ilqg::IlqgSolver solver(model, cost, s.steps(), model.control_lower(), model.control_upper());
  std::vector<Model::Control> us(static_cast<std::size_t>(s.steps()), Model::Control::Zero());
  std::vector<Model::State> xs;
  solver.rollout(Eigen::Vector3d(s.m3_start.at(0), s.m3_start.at(1), s.m3_start.at(2)), us, xs);
  const auto nominal = solver.solve(xs, us, s.m3_nominal_iterations);
  m3.xs = nominal.xs;
  m3.us = nominal.us;
  set_saturation(m3, s.saturation_margin);
  s.m3_lambda = double(m3.metric.lambda), s.m3_condition = m3.condition_number;
  s.m3_box = std::min(-double(m3.metric.region_lower.maxCoeff()), double(m3.metric.region_upper.minCoeff()));
  s.m3_nominal_in_region = true;
  for (const auto& x : m3.xs) s.m3_nominal_in_region = s.m3_nominal_in_region && m3.metric.in_region(x);
  return m3;
}

/// The double integrator with the committed constant metric; nominal: the circle at di_radius, di_omega.
Experiment<DoubleIntegrator<double>> build_di(Spec& s) {
  Experiment<DoubleIntegrator<double>> di;
  di.name = "double_integrator";
  di.metric = load_metric<DoubleIntegrator<double>, kMaxTerms>(s.di_metric_path);
  di.condition_number = double(di.metric.w_upper) / double(di.metric.w_lower);
  di.xs = {Eigen::Vector4d(s.di_radius, 0.0, 0.0, s.di_radius * s.di_omega)};
  for (int t = 0; t < s.steps(); ++t) {
    const Eigen::Vector2d p = di.xs.back().head<2>();
    di.us.push_back(-s.di_omega * s.di_omega * p);  // centripetal acceleration of the circle
    di.xs.push_back(RungeKutta4::step(di.sys, di.xs.back(), di.us.back(), s.dt));
  }
  set_saturation(di, s.saturation_margin);
  s.di_lambda = double(di.metric.lambda), s.di_condition = di.condition_number;
  return di;
}

// ================================================================ one trial

// The state of one closed-loop trial between steps.
template <ControlAffineSystem Sys>
struct TrialState {
  typename Sys::State x;
  typename Experiment<Sys>::Ccm::Geodesic geo, dist_geo;
  double d0 = 0, e0 = 0;
  std::vector<double> fit_t, fit_logd;
};

// Step t's Riemannian distance with the certified metric (for CCM, the feedback's own geodesic)
// and the feedback of `which`; records the distances' ratios and the bounds held in r.
template <ControlAffineSystem Sys>
typename Sys::Control measure_step(const Experiment<Sys>& ex, const typename Experiment<Sys>::Ccm& ccm_fb,
                                   const ilqg::GainScheduleFeedback<typename Experiment<Sys>::Model>& lqr, Controller which,
                                   const Spec& s, int t, TrialState<Sys>& st, TrialResult& r) {
  using Control = typename Sys::Control;
  const auto k = static_cast<std::size_t>(t);
  const auto& xn = ex.xs[k];
  const Control& un = ex.us[std::min<std::size_t>(k, ex.us.size() - 1)];
  Control kfb = Control::Zero();
  double energy = 0;
  if (which == Controller::kCcm) {
    typename Experiment<Sys>::Ccm::Result res;
    const auto warm = st.geo;
    ccm_fb.evaluate(st.x, xn, un, t > 0 ? &warm : nullptr, res, st.geo);
    energy = double(res.energy);
    kfb = res.k_unsaturated;
  } else {
    const auto warm = st.dist_geo;
    ccm_fb.solver().solve(ex.metric, xn, st.x, t > 0 ? &warm : nullptr, st.dist_geo);
    energy = double(st.dist_geo.energy);
    kfb = lqr(t, st.x, xn, un);
  }
  const double d = std::sqrt(std::max(0.0, energy)), e = (st.x - xn).norm();
  if (t == 0) {
    st.d0 = d;
    st.e0 = e;
  }
  r.d_ratio.push_back(st.d0 > 0 ? d / st.d0 : 0.0);
  r.e_ratio.push_back(st.e0 > 0 ? e / st.e0 : 0.0);
  if (!ex.metric.in_region(st.x)) {
    ++r.out_of_region_steps;
    r.left_region = true;
  }
  if (t > 0) {
    const double bound = (1 + s.tolerance) * std::exp(-double(ex.metric.lambda) * t * s.dt);
    r.riemannian_ok_steps += d <= bound * st.d0 + 1e-12 ? 1 : 0;
    r.euclid_paper_ok_steps += e <= bound * st.e0 + 1e-12 ? 1 : 0;
    r.euclid_ccm_ok_steps += e <= std::sqrt(ex.condition_number) * bound * st.e0 + 1e-12 ? 1 : 0;
    ++r.steps;
  }
  if (t * s.dt <= s.rate_fit_window + 1e-12 && d > 1e-9 * st.d0 && st.d0 > 0) {
    st.fit_t.push_back(t * s.dt);
    st.fit_logd.push_back(std::log(d / st.d0));
  }
  return un + kfb;
}

template <ControlAffineSystem Sys>
TrialResult run_trial(const Experiment<Sys>& ex, const typename Experiment<Sys>::Ccm& ccm_fb,
                      const ilqg::GainScheduleFeedback<typename Experiment<Sys>::Model>& lqr, Controller which,
                      const Condition& cond, const Spec& s, std::uint64_t trial_seed) {
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  std::mt19937_64 rng(trial_seed);
  std::uniform_real_distribution<double> U(-s.offset, s.offset);
  std::normal_distribution<double> N(0.0, 1.0);
  TrialState<Sys> st;
  st.x = ex.xs[0];
  for (int i = 0; i < Sys::kNX; ++i) st.x(i) += U(rng);
  TrialResult r;
  const int steps = static_cast<int>(ex.us.size());
  for (int t = 0; t <= steps; ++t) {
    Control u = measure_step(ex, ccm_fb, lqr, which, s, t, st, r);
    if (t == steps) break;
    if (cond.saturate) {
      const Control uc = u.cwiseMax(ex.sat_lower).cwiseMin(ex.sat_upper);
      r.saturated_steps += (uc - u).norm() > 0 ? 1 : 0;
      u = uc;
    }
    u = clamp_control(ex.sys, u);
    State w = State::Zero();
    if (cond.disturb) {
      Control n;
      for (int i = 0; i < Sys::kNU; ++i) n(i) = N(rng);
      w = ex.sys.B(st.x) * n * (s.disturbance_std * std::sqrt(s.dt));
    }
    st.x = RungeKutta4::step(ex.sys, st.x, u, typename Sys::Scalar(s.dt)) + w;
    if (!st.x.allFinite()) {
      r.finite = false;
      break;
    }
  }
  // Least-squares slope through the origin of log(d_t / d_0) against t: d_t ~ d_0 exp(-lambda_fit t).
  double stt = 0, std_ = 0;
  for (std::size_t i = 0; i < st.fit_t.size(); ++i) {
    stt += st.fit_t[i] * st.fit_t[i];
    std_ += st.fit_t[i] * st.fit_logd[i];
  }
  r.lambda_fit = stt > 0 ? -std_ / stt : std::nan("");
  return r;
}

// One system's feedbacks: iLQG tracking gains along the nominal (the feedback views them: kept in
// place) and the CCM law of the certified metric.
template <ControlAffineSystem Sys>
struct Feedbacks {
  using Model = typename Experiment<Sys>::Model;
  Feedbacks(const Experiment<Sys>& ex, const Spec& s)
      : gains(ilqg::compute_tracking_gains(Model{ex.sys, typename Sys::Scalar(s.dt)}, ex.xs, ex.us,
                                           Mat<double, Sys::kNX, Sys::kNX>::Identity(),
                                           Mat<double, Sys::kNU, Sys::kNU>::Identity() * s.lqr_r,
                                           Mat<double, Sys::kNX, Sys::kNX>::Identity() * s.lqr_qf)),
        // Saturation is the experiment's, applied identically to both controllers.
        ccm_fb(ex.sys, ex.metric, ccm::GeodesicSettings{}, unsaturated()) {}
  Feedbacks(const Feedbacks&) = delete;
  Feedbacks& operator=(const Feedbacks&) = delete;
  static ccm::CcmFeedbackSettings unsaturated() {
    ccm::CcmFeedbackSettings fs;
    fs.saturate = false;
    return fs;
  }
  ilqg::TrackingGains<Model> gains;
  typename Experiment<Sys>::Ccm ccm_fb;
};

// One trial (index i) of one system: every condition x controller, in the order of the rows.
template <ControlAffineSystem Sys>
std::vector<TrialResult> run_trials_of(const Experiment<Sys>& ex, const Feedbacks<Sys>& fb, const Spec& s, long long i) {
  std::vector<TrialResult> out;
  for (std::size_t ci = 0; ci < kConditions.size(); ++ci)
    for (Controller which : {Controller::kCcm, Controller::kIlqg})
      out.push_back(run_trial(ex, fb.ccm_fb, fb.gains.feedback(), which, kConditions[ci], s,
                              s.seed * 1000003ull + 7919ull * ci + std::uint64_t(i)));
  return out;
}

// A trial's record: per result (both systems, every condition x controller) its counts, the fitted
// rate (exactly) and the two ratio series (length, then values).
void encode_trial(const TrialResult& r, std::string& s) {
  const auto put = [&s](const std::string& f) {
    if (!s.empty()) s += ' ';
    s += f;
  };
  for (int v : {r.riemannian_ok_steps, r.euclid_paper_ok_steps, r.euclid_ccm_ok_steps, r.steps, r.saturated_steps,
                r.out_of_region_steps, int(r.finite), int(r.left_region)})
    put(std::to_string(v));
  put(campaign::exact(r.lambda_fit));
  for (const auto* v : {&r.d_ratio, &r.e_ratio}) {
    put(std::to_string(v->size()));
    for (double x : *v) put(campaign::exact(x));
  }
}
std::vector<TrialResult> decode_trials(const std::string& text, std::size_t n, long long trial) {
  const auto f = campaign::fields_of(text);
  std::size_t i = 0;
  const auto need = [&](std::size_t k) {
    if (i + k > f.size())
      throw std::runtime_error("contraction_validation: the record of trial " + std::to_string(trial) + " is too short (" +
                               std::to_string(f.size()) + " fields)");
  };
  const auto integer = [&] { return static_cast<int>(campaign::parse_integer(f[i++])); };
  std::vector<TrialResult> out(n);
  for (auto& r : out) {
    need(9);
    r.riemannian_ok_steps = integer();
    r.euclid_paper_ok_steps = integer();
    r.euclid_ccm_ok_steps = integer();
    r.steps = integer();
    r.saturated_steps = integer();
    r.out_of_region_steps = integer();
    r.finite = integer() != 0;
    r.left_region = integer() != 0;
    r.lambda_fit = campaign::parse_double(f[i++]);
    for (auto* v : {&r.d_ratio, &r.e_ratio}) {
      need(1);
      const auto len = static_cast<std::size_t>(integer());
      need(len);
      for (std::size_t k = 0; k < len; ++k) v->push_back(campaign::parse_double(f[i++]));
    }
  }
  if (i != f.size())
    throw std::runtime_error("contraction_validation: the record of trial " + std::to_string(trial) + " has " +
                             std::to_string(f.size()) + " fields; expected " + std::to_string(i));
  return out;
}


std::string pct(double v) { return format_number(100 * v, 3) + "%"; }
std::string number(double v, int digits = 4) { return format_number(v, digits); }

// ================================================================ records -> trials -> table

constexpr std::size_t kPerSystem = kConditions.size() * 2;
const std::array<std::string, 2> kSystems{"manchester3", "double_integrator"};

/// trials[system][trial][condition * 2 + controller] from the records in trial order.
std::array<std::vector<std::vector<TrialResult>>, 2> decode_all(const std::vector<campaign::Record>& records) {
  std::array<std::vector<std::vector<TrialResult>>, 2> trials;
  for (const auto& rec : records) {
    auto all = decode_trials(rec.text, 2 * kPerSystem, rec.seed);
    trials[0].emplace_back(all.begin(), all.begin() + kPerSystem);
    trials[1].emplace_back(all.begin() + kPerSystem, all.end());
  }
  return trials;
}

using Type = ResultsTable::Type;
constexpr Type kInt = Type::kInteger, kReal = Type::kReal, kText = Type::kText;

/// One row of summary.csv: a system, condition and controller over its trials.
std::vector<ResultsTable::Value> summary_row(const std::string& system, const Condition& cond, Controller which,
                                             const std::vector<TrialResult>& res, int steps, double lambda_certified) {
  long long held = 0, paper = 0, ccm_e = 0, left = 0;
  double total_steps = 0, steps_r = 0, steps_e = 0, sat = 0, oor = 0;
  bool finite = true;
  std::vector<double> lambdas;
  for (const auto& tr : res) {
    finite = finite && tr.finite;
    held += tr.riemannian_ok_steps == tr.steps ? 1 : 0;
    paper += tr.euclid_paper_ok_steps == tr.steps ? 1 : 0;
    ccm_e += tr.euclid_ccm_ok_steps == tr.steps ? 1 : 0;
    left += tr.left_region ? 1 : 0;
    steps_r += tr.riemannian_ok_steps;
    steps_e += tr.euclid_paper_ok_steps;
    total_steps += tr.steps;
    sat += tr.saturated_steps;
    oor += tr.out_of_region_steps;
    if (std::isfinite(tr.lambda_fit)) lambdas.push_back(tr.lambda_fit);
  }
  const double n = double(res.size());
  const Interval w = wilson_interval(held, static_cast<long>(res.size()));
  return {system, std::string(cond.name), std::string(label(which)), (long long)res.size(), held, w.lo, w.hi,
          double(held) / n, total_steps > 0 ? steps_r / total_steps : 0, double(paper) / n,
          total_steps > 0 ? steps_e / total_steps : 0, double(ccm_e) / n, quantile(lambdas, 0.5), lambda_certified,
          total_steps > 0 ? sat / total_steps : 0, oor / (n * (steps + 1)), double(left) / n, (long long)finite};
}

ResultsTable summary_table(const Spec& s, const std::array<std::vector<std::vector<TrialResult>>, 2>& trials) {
  ResultsTable t({{"system", kText}, {"condition", kText}, {"controller", kText}, {"trials", kInt}, {"held_riemannian", kInt},
                  {"held_lo", kReal}, {"held_hi", kReal}, {"traj_riemannian", kReal}, {"steps_riemannian", kReal},
                  {"traj_euclid_paper", kReal}, {"steps_euclid_paper", kReal}, {"traj_euclid_ccm", kReal},
                  {"lambda_fit_median", kReal}, {"lambda_certified", kReal}, {"saturated_steps", kReal},
                  {"out_of_region_steps", kReal}, {"trajectories_left_region", kReal}, {"finite", kInt}});
  for (std::size_t sys = 0; sys < 2; ++sys)
    for (std::size_t ci = 0; ci < kConditions.size(); ++ci)
      for (Controller which : {Controller::kCcm, Controller::kIlqg}) {
        const std::size_t wi = which == Controller::kCcm ? 0 : 1;
        std::vector<TrialResult> res;
        for (const auto& tr : trials[sys]) res.push_back(tr.at(ci * 2 + wi));
        t.add_row(summary_row(kSystems[sys], kConditions[ci], which, res, s.steps(), sys == 0 ? s.m3_lambda : s.di_lambda));
      }
  return t;
}

// ================================================================ the report (from the Spec and the table)

// Per-step medians and 90th percentiles of the error ratios of one system and condition, with the
// bounds (<system>_<condition>.csv), and for the ideal and the worst condition the two figures.
void write_condition(const std::string& system, double lambda, double condition, std::size_t ci,
                     const std::vector<std::vector<TrialResult>>& trials, const Spec& s, const std::filesystem::path& out,
                     MarkdownReport& report) {
  CsvTable table({"t", "ccm_d_median", "ccm_d_p90", "ilqg_d_median", "ilqg_d_p90", "bound_riemannian", "ccm_e_median",
                  "ccm_e_p90", "ilqg_e_median", "ilqg_e_p90", "bound_euclid_ccm"});
  for (int t = 0; t <= s.steps(); ++t) {
    std::array<std::vector<double>, 4> col;
    const auto k = static_cast<std::size_t>(t);
    for (std::size_t c = 0; c < 2; ++c)
      for (const auto& trial : trials)
        if (const TrialResult& tr = trial.at(ci * 2 + c); k < tr.d_ratio.size()) {
          col[2 * c].push_back(tr.d_ratio[k]);
          col[2 * c + 1].push_back(tr.e_ratio[k]);
        }
    const double b = std::exp(-lambda * t * s.dt);
    table.add_row({t * s.dt, quantile(col[0], 0.5), quantile(col[0], 0.9), quantile(col[2], 0.5), quantile(col[2], 0.9), b,
                   quantile(col[1], 0.5), quantile(col[1], 0.9), quantile(col[3], 0.5), quantile(col[3], 0.9),
                   std::sqrt(condition) * b});
  }
  const std::string cond = kConditions[ci].name;
  std::string tag = system + "_" + cond;
  std::replace(tag.begin(), tag.end(), '+', '_');
  const auto csv = out / (tag + ".csv");
  table.write(csv);
  if (ci != 0 && ci != 3) return;
  if (plot_png(out / ("riemannian_" + tag + ".png"),
               {{csv, 1, 2, "CCM, median", "lines lw 2"}, {csv, 1, 3, "CCM, 90th pct", "lines dt 2"},
                {csv, 1, 4, "iLQG, median", "lines lw 2"}, {csv, 1, 5, "iLQG, 90th pct", "lines dt 2"},
                {csv, 1, 6, "exp(-lambda t) (certified lambda)", "lines lw 2 lc rgb 'black'"}},
               {system + " (" + cond + "): Riemannian distance d_t / d_0", "t [s]", "d_t / d_0", true}))
    report.image(system + " " + cond + " Riemannian", "riemannian_" + tag + ".png");
  if (plot_png(out / ("euclidean_" + tag + ".png"),
               {{csv, 1, 7, "CCM, median", "lines lw 2"}, {csv, 1, 8, "CCM, 90th pct", "lines dt 2"},
                {csv, 1, 9, "iLQG, median", "lines lw 2"}, {csv, 1, 10, "iLQG, 90th pct", "lines dt 2"},
                {csv, 1, 6, "exp(-lambda t) (paper's eq.)", "lines lw 2 lc rgb 'black'"},
                {csv, 1, 11, "sqrt(w_upper/w_lower) exp(-lambda t)", "lines dt 3 lc rgb 'black'"}},
               {system + " (" + cond + "): Euclidean error |x - x*| / |x_0 - x*_0|", "t [s]", "e_t / e_0", true}))
    report.image(system + " " + cond + " Euclidean", "euclidean_" + tag + ".png");
}

void render_setup(const Spec& s, MarkdownReport& report) {
  report.paragraph(
      "The paper's exponential-tracking assumption is ||x_t - x*_t|| <= gamma^t ||x_0 - x*_0|| with 0 < gamma < 1. "
      "A certified CCM guarantees it in the Riemannian distance d = sqrt(E) with gamma = exp(-lambda dt) per step, "
      "and in the Euclidean norm only up to the factor sqrt(w_upper / w_lower); iLQG has no such guarantee. Each "
      "controller tracks the same nominal trajectory from " + std::to_string(s.trials) +
      " random initial offsets (uniform in +-" + number(s.offset) + " per coordinate), for " + number(s.duration) +
      " s at dt = " + number(s.dt) + " s (RK4, control held over the step, CCM feedback recomputed every step). Both "
      "distances are measured with the certified metric's geodesic (degree " + std::to_string(s.geodesic_degree) + ", " +
      std::to_string(s.geodesic_nodes) + " nodes). A bound counts as held at a step when the ratio is within (1 + " +
      number(s.tolerance) + ") of it: the geodesic energy is converged to " + number(s.geodesic_tolerance) +
      " relative, so the slack covers the zero-order hold of the continuous-time law at dt, whose per-step error is O(dt^2).");
  const auto v = [](const std::vector<double>& x) {
    std::string t;
    for (std::size_t i = 0; i < x.size(); ++i) t += (i ? ", " : "") + format_number(x[i]);
    return t;
  };
  report.paragraph("Manchester-3 metric: " + s.m3_metric_path + " (lambda = " + number(s.m3_lambda) + ", w_upper / w_lower = " +
                   number(s.m3_condition) + ", region |x_i| <= " + number(s.m3_box) + "). Nominal: iLQG from (" +
                   v(s.m3_start) + ") to the origin (cost Q = I, R = " + number(s.m3_nominal_r) + ", Qf = " +
                   number(s.m3_nominal_qf) + " I, " + std::to_string(s.m3_nominal_iterations) + " iterations)" +
                   std::string(s.m3_nominal_in_region ? " (inside the region)." : " (LEAVES the region).") +
                   " Double integrator: constant metric " + s.di_metric_path + " (lambda = " + number(s.di_lambda) +
                   ", w_upper / w_lower = " + number(s.di_condition) + "); nominal: circle of radius " + number(s.di_radius) +
                   " at " + number(s.di_radius * s.di_omega) + " m/s. iLQG gains: time-varying LQR along the nominal with "
                   "Q = I, R = " + number(s.lqr_r) + " I, Qf = " + number(s.lqr_qf) + " I. Saturated cases clamp u to the "
                   "nominal's range +- " + number(s.saturation_margin) + "; disturbed cases add noise of std " +
                   number(s.disturbance_std) + " per sqrt(s) on the actuated states.");
}

void render_summary(const Spec& s, const ResultsTable& t, MarkdownReport& report) {
  std::vector<std::vector<std::string>> cells;
  for (std::size_t r = 0; r < t.rows(); ++r) {
    std::ostringstream held;
    held << pct(t.real(r, "traj_riemannian")) << " [" << pct(t.real(r, "held_lo")) << ", " << pct(t.real(r, "held_hi")) << "]";
    cells.push_back({t.text(r, "system"), t.text(r, "condition"), t.text(r, "controller"), held.str(),
                     pct(t.real(r, "steps_riemannian")), pct(t.real(r, "traj_euclid_paper")), pct(t.real(r, "traj_euclid_ccm")),
                     format_number(t.real(r, "lambda_fit_median"), 3), format_number(t.real(r, "lambda_certified"), 3),
                     pct(t.real(r, "saturated_steps")), pct(t.real(r, "out_of_region_steps"))});
  }
  report.heading("Summary");
  report.table({"system", "condition", "controller", "trajectories within d_t <= gamma^t d_0 [95% Wilson]", "steps within",
                "trajectories within e_t <= gamma^t e_0 (paper)", "trajectories within sqrt(cond) gamma^t e_0",
                "empirical rate (median, first " + number(s.rate_fit_window) + " s) [1/s]", "certified lambda",
                "saturated steps", "steps outside region"},
               cells);
  report.paragraph("Reading the table: in the ideal case the CCM closed loop satisfies the Riemannian bound on every "
                   "trajectory if the certificate and the law are right; the Euclidean form of the paper's assumption "
                   "(no constant) need not hold for CCM either, which is why the constant sqrt(w_upper / w_lower) "
                   "matters when the bound is used in Lemma 3. Saturation and disturbances break the guarantee by design; "
                   "the table shows by how much. Where iLQG meets a bound here, that is an observation for these offsets, "
                   "gains and this nominal, not a guarantee: it has no certificate, and its contraction rate in Lemma 3 "
                   "has to be estimated (the empirical-rate column is one such estimate).");
}

/// Every output of a finished campaign, from its Spec and records alone (no metric file).
ProgramSummary render_outputs(const Spec& s, const std::vector<campaign::Record>& records, const std::filesystem::path& out) {
  const auto trials = decode_all(records);
  std::filesystem::create_directories(out);
  MarkdownReport report("Validating the contraction assumption: CCM vs iLQG");
  render_setup(s, report);
  for (std::size_t ci = 0; ci < kConditions.size(); ++ci)
    write_condition(kSystems[0], s.m3_lambda, s.m3_condition, ci, trials[0], s, out, report);
  for (std::size_t ci = 0; ci < kConditions.size(); ++ci)
    write_condition(kSystems[1], s.di_lambda, s.di_condition, ci, trials[1], s, out, report);
  const ResultsTable t = summary_table(s, trials);
  t.write(out / "summary.csv");
  render_summary(s, t, report);
  ProgramSummary sum;
  sum.name = kProgram;
  sum.report = out / "report.md";
  campaign::write_output(sum.report, report.text());
  std::size_t ccm = 0, ilqg = 0;
  for (std::size_t r = 0; r < t.rows(); ++r) {
    sum.ok = sum.ok && t.integer(r, "finite") != 0;
    if (t.text(r, "system") == kSystems[0] && t.text(r, "condition") == kConditions[0].name)
      (t.text(r, "controller") == label(Controller::kCcm) ? ccm : ilqg) = r;
  }
  sum.headlines = {"Manchester-3, ideal: Riemannian bound held on " + format_number(100 * t.real(ccm, "traj_riemannian"), 3) +
                       "% of CCM and " + format_number(100 * t.real(ilqg, "traj_riemannian"), 3) + "% of iLQG trajectories",
                   "empirical contraction rate (median): CCM " + format_number(t.real(ccm, "lambda_fit_median"), 3) +
                       ", iLQG " + format_number(t.real(ilqg, "lambda_fit_median"), 3) + " vs certified " +
                       format_number(t.real(ccm, "lambda_certified"), 3) + " [1/s]"};
  return sum;
}

}  // namespace

ProgramSummary run_contraction_validation(const ContractionValidationSettings& settings, const std::filesystem::path& out) {
  Spec spec = resolve_spec(settings);
  const auto m3 = build_m3(spec);
  const auto di = build_di(spec);
  // Trial i runs both systems x conditions x controllers; its results depend on (seed, i) alone.
  const Feedbacks<Manchester3<double>> m3_fb(m3, spec);
  const Feedbacks<DoubleIntegrator<double>> di_fb(di, spec);
  campaign::CampaignSettings camp;
  camp.seeds = {spec.first_trial, spec.first_trial + spec.trials};
  camp.threads = settings.threads;
  camp.control = settings.run;
  const auto result = campaign::run_campaign(camp, out / "campaign", kProgram, fingerprint(spec), [&](long long i) {
    std::string text;
    for (const auto& r : run_trials_of(m3, m3_fb, spec, i)) encode_trial(r, text);
    for (const auto& r : run_trials_of(di, di_fb, spec, i)) encode_trial(r, text);
    return text;
  });
  if (!result.writes_outputs) {
    ProgramSummary part;
    part.name = kProgram;
    part.report = out / "campaign";
    part.headlines.push_back("contraction_validation: " + std::to_string(result.computed) + " trial(s) run, " +
                             std::to_string(result.reused) + " from records; records in " + (out / "campaign").string());
    return part;
  }
  if (!settings.run.comm || settings.run.comm->rank() == 0)
    std::cout << "ccmkit_contraction_validation: " << result.records.size() << " trials (" << result.computed << " run here, "
              << result.reused << " from records)\n";
  std::filesystem::create_directories(out);
  campaign::write_output(out / "spec.txt", spec::text_of(spec, [](const Spec& s, auto& w) { visit_fields(s, w); }));
  return render_outputs(spec, result.records, out);
}

ProgramSummary render_contraction_validation_report(const std::filesystem::path& dir) {
  Spec spec;
  spec::SpecReader reader = spec::SpecReader::from_file(dir / "spec.txt");
  visit_fields(spec, reader);
  reader.finish();
  std::vector<campaign::Record> records;
  for (auto& r : campaign::read_records(dir / "campaign", kProgram, fingerprint(spec)))
    if (r.seed >= spec.first_trial && r.seed < spec.first_trial + spec.trials) records.push_back(std::move(r));
  if (static_cast<long long>(records.size()) != spec.trials)
    throw std::runtime_error("contraction_validation: " + (dir / "campaign").string() + " holds " +
                             std::to_string(records.size()) + " records of this specification; expected " +
                             std::to_string(spec.trials) + " (an unfinished campaign: run it with --resume or --merge)");
  return render_outputs(spec, records, dir);
}

}  // namespace ccmkit::notebooks
