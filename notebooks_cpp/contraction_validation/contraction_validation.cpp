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
#include "statistics.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed metric files are read from the source tree)"
#endif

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

struct Aggregate {
  std::string system, condition, controller;
  double traj_riemannian = 0, steps_riemannian = 0, traj_euclid_paper = 0, traj_euclid_ccm = 0, steps_euclid_paper = 0;
  double lambda_fit_median = 0, lambda_certified = 0, saturated = 0, out_of_region = 0, left_region = 0;
  int held = 0, trials = 0;  // trajectories within the Riemannian bound, of trials
  bool finite = true;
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

template <ControlAffineSystem Sys>
TrialResult run_trial(const Experiment<Sys>& ex, const typename Experiment<Sys>::Ccm& ccm_fb,
                      const ilqg::GainScheduleFeedback<typename Experiment<Sys>::Model>& lqr, Controller which,
                      const Condition& cond, const ContractionValidationSettings& s, std::uint64_t trial_seed) {
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  using Geodesic = typename Experiment<Sys>::Ccm::Geodesic;
  std::mt19937_64 rng(trial_seed);
  std::uniform_real_distribution<double> U(-s.offset, s.offset);
  std::normal_distribution<double> N(0.0, 1.0);
  State x = ex.xs[0];
  for (int i = 0; i < Sys::kNX; ++i) x(i) += U(rng);

  TrialResult r;
  const int steps = static_cast<int>(ex.us.size());
  const double lambda = double(ex.metric.lambda);
  const double sqrt_cond = std::sqrt(ex.condition_number);
  Geodesic geo, dist_geo;
  double d0 = 0, e0 = 0;
  std::vector<double> fit_t, fit_logd;
  for (int t = 0; t <= steps; ++t) {
    const auto k = static_cast<std::size_t>(t);
    const State& xn = ex.xs[k];
    const Control& un = ex.us[std::min<std::size_t>(k, ex.us.size() - 1)];
    // Riemannian distance with the certified metric; for CCM it is the feedback's own geodesic.
    typename Experiment<Sys>::Ccm::Result res;
    Control kfb = Control::Zero();
    double energy = 0;
    if (which == Controller::kCcm) {
      const Geodesic warm = geo;
      ccm_fb.evaluate(x, xn, un, t > 0 ? &warm : nullptr, res, geo);
      energy = double(res.energy);
      kfb = res.k_unsaturated;
    } else {
      const Geodesic warm = dist_geo;
      ccm_fb.solver().solve(ex.metric, xn, x, t > 0 ? &warm : nullptr, dist_geo);
      energy = double(dist_geo.energy);
      kfb = lqr(t, x, xn, un);
    }
    const double d = std::sqrt(std::max(0.0, energy));
    const double e = (x - xn).norm();
    if (t == 0) {
      d0 = d;
      e0 = e;
    }
    r.d_ratio.push_back(d0 > 0 ? d / d0 : 0.0);
    r.e_ratio.push_back(e0 > 0 ? e / e0 : 0.0);
    if (!ex.metric.in_region(x)) {
      ++r.out_of_region_steps;
      r.left_region = true;
    }
    if (t > 0) {
      const double bound = (1 + s.tolerance) * std::exp(-lambda * t * s.dt);
      r.riemannian_ok_steps += d <= bound * d0 + 1e-12 ? 1 : 0;
      r.euclid_paper_ok_steps += e <= bound * e0 + 1e-12 ? 1 : 0;
      r.euclid_ccm_ok_steps += e <= sqrt_cond * bound * e0 + 1e-12 ? 1 : 0;
      ++r.steps;
    }
    if (t * s.dt <= s.rate_fit_window + 1e-12 && d > 1e-9 * d0 && d0 > 0) {
      fit_t.push_back(t * s.dt);
      fit_logd.push_back(std::log(d / d0));
    }
    if (t == steps) break;

    Control u = un + kfb;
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
      w = ex.sys.B(x) * n * (s.disturbance_std * std::sqrt(s.dt));
    }
    x = RungeKutta4::step(ex.sys, x, u, typename Sys::Scalar(s.dt)) + w;
    if (!x.allFinite()) {
      r.finite = false;
      break;
    }
  }
  // Least-squares slope through the origin of log(d_t / d_0) against t: d_t ~ d_0 exp(-lambda_fit t).
  double stt = 0, std_ = 0;
  for (std::size_t i = 0; i < fit_t.size(); ++i) {
    stt += fit_t[i] * fit_t[i];
    std_ += fit_t[i] * fit_logd[i];
  }
  r.lambda_fit = stt > 0 ? -std_ / stt : std::nan("");
  return r;
}

// One system's feedbacks: iLQG tracking gains along the nominal (the feedback views them: kept in
// place) and the CCM law of the certified metric.
template <ControlAffineSystem Sys>
struct Feedbacks {
  using Model = typename Experiment<Sys>::Model;
  Feedbacks(const Experiment<Sys>& ex, double dt)
      : gains(ilqg::compute_tracking_gains(Model{ex.sys, typename Sys::Scalar(dt)}, ex.xs, ex.us,
                                           Mat<double, Sys::kNX, Sys::kNX>::Identity(),
                                           Mat<double, Sys::kNU, Sys::kNU>::Identity() * 0.1,
                                           Mat<double, Sys::kNX, Sys::kNX>::Identity() * 10.0)),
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
std::vector<TrialResult> run_trials_of(const Experiment<Sys>& ex, const Feedbacks<Sys>& fb, const ContractionValidationSettings& s,
                                       long long i) {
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

// The rows, tables and figures of one system from its trials: trials[t][ci * 2 + controller].
template <ControlAffineSystem Sys>
std::vector<Aggregate> report_experiment(const Experiment<Sys>& ex, const ContractionValidationSettings& s,
                                         const std::vector<std::vector<TrialResult>>& trials, const std::filesystem::path& out,
                                         MarkdownReport& report) {
  std::vector<Aggregate> rows;
  const int steps = static_cast<int>(ex.us.size());
  for (std::size_t ci = 0; ci < kConditions.size(); ++ci) {
    const Condition& cond = kConditions[ci];
    std::array<std::vector<TrialResult>, 2> results;
    for (Controller which : {Controller::kCcm, Controller::kIlqg}) {
      const std::size_t wi = which == Controller::kCcm ? 0 : 1;
      auto& res = results[wi];
      for (const auto& t : trials) res.push_back(t.at(ci * 2 + wi));
      Aggregate a{ex.name, cond.name, label(which)};
      std::vector<double> lambdas;
      double sat = 0, oor = 0, total_steps = 0, steps_r = 0, steps_e = 0;
      for (const auto& tr : res) {
        a.finite = a.finite && tr.finite;
        a.traj_riemannian += tr.riemannian_ok_steps == tr.steps ? 1 : 0;
        a.traj_euclid_paper += tr.euclid_paper_ok_steps == tr.steps ? 1 : 0;
        a.traj_euclid_ccm += tr.euclid_ccm_ok_steps == tr.steps ? 1 : 0;
        a.left_region += tr.left_region ? 1 : 0;
        steps_r += tr.riemannian_ok_steps;
        steps_e += tr.euclid_paper_ok_steps;
        total_steps += tr.steps;
        sat += tr.saturated_steps;
        oor += tr.out_of_region_steps;
        if (std::isfinite(tr.lambda_fit)) lambdas.push_back(tr.lambda_fit);
      }
      const double n = double(res.size());
      a.held = static_cast<int>(a.traj_riemannian);
      a.trials = static_cast<int>(res.size());
      a.traj_riemannian /= n;
      a.traj_euclid_paper /= n;
      a.traj_euclid_ccm /= n;
      a.left_region /= n;
      a.steps_riemannian = total_steps > 0 ? steps_r / total_steps : 0;
      a.steps_euclid_paper = total_steps > 0 ? steps_e / total_steps : 0;
      a.saturated = total_steps > 0 ? sat / total_steps : 0;
      a.out_of_region = oor / (n * (steps + 1));
      a.lambda_fit_median = quantile(lambdas, 0.5);
      a.lambda_certified = double(ex.metric.lambda);
      rows.push_back(a);
    }
    // Per-step medians and 90th percentiles of the error ratios, with the bounds.
    CsvTable table({"t", "ccm_d_median", "ccm_d_p90", "ilqg_d_median", "ilqg_d_p90", "bound_riemannian", "ccm_e_median",
                    "ccm_e_p90", "ilqg_e_median", "ilqg_e_p90", "bound_euclid_ccm"});
    const double lambda = double(ex.metric.lambda);
    for (int t = 0; t <= steps; ++t) {
      std::array<std::vector<double>, 4> col;
      for (int c = 0; c < 2; ++c)
        for (const auto& tr : results[static_cast<std::size_t>(c)])
          if (static_cast<std::size_t>(t) < tr.d_ratio.size()) {
            col[static_cast<std::size_t>(2 * c)].push_back(tr.d_ratio[static_cast<std::size_t>(t)]);
            col[static_cast<std::size_t>(2 * c + 1)].push_back(tr.e_ratio[static_cast<std::size_t>(t)]);
          }
      const double b = std::exp(-lambda * t * s.dt);
      table.add_row({t * s.dt, quantile(col[0], 0.5), quantile(col[0], 0.9), quantile(col[2], 0.5), quantile(col[2], 0.9), b,
                     quantile(col[1], 0.5), quantile(col[1], 0.9), quantile(col[3], 0.5), quantile(col[3], 0.9),
                     std::sqrt(ex.condition_number) * b});
    }
    std::string tag = ex.name + "_" + cond.name;
    std::replace(tag.begin(), tag.end(), '+', '_');
    const auto csv = out / (tag + ".csv");
    table.write(csv);
    if (ci == 0 || ci == 3) {
      const bool ok1 = plot_png(out / ("riemannian_" + tag + ".png"),
                                {{csv, 1, 2, "CCM, median", "lines lw 2"}, {csv, 1, 3, "CCM, 90th pct", "lines dt 2"},
                                 {csv, 1, 4, "iLQG, median", "lines lw 2"}, {csv, 1, 5, "iLQG, 90th pct", "lines dt 2"},
                                 {csv, 1, 6, "exp(-lambda t) (certified lambda)", "lines lw 2 lc rgb 'black'"}},
                                {ex.name + " (" + cond.name + "): Riemannian distance d_t / d_0", "t [s]", "d_t / d_0", true});
      const bool ok2 = plot_png(out / ("euclidean_" + tag + ".png"),
                                {{csv, 1, 7, "CCM, median", "lines lw 2"}, {csv, 1, 8, "CCM, 90th pct", "lines dt 2"},
                                 {csv, 1, 9, "iLQG, median", "lines lw 2"}, {csv, 1, 10, "iLQG, 90th pct", "lines dt 2"},
                                 {csv, 1, 6, "exp(-lambda t) (paper's eq.)", "lines lw 2 lc rgb 'black'"},
                                 {csv, 1, 11, "sqrt(w_upper/w_lower) exp(-lambda t)", "lines dt 3 lc rgb 'black'"}},
                                {ex.name + " (" + cond.name + "): Euclidean error |x - x*| / |x_0 - x*_0|", "t [s]",
                                 "e_t / e_0", true});
      if (ok1) report.image(ex.name + " " + cond.name + " Riemannian", "riemannian_" + tag + ".png");
      if (ok2) report.image(ex.name + " " + cond.name + " Euclidean", "euclidean_" + tag + ".png");
    }
  }
  return rows;
}

// Hash of a file's bytes (the metric a campaign's records were computed with).
std::string file_hash(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("contraction_validation: cannot read '" + path + "'");
  std::uint64_t h = 1469598103934665603ull;
  for (char c; in.get(c);) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return std::to_string(h);
}

template <class Metric>
double condition_number_of(const Metric& m) {
  return double(m.w_upper) / double(m.w_lower);
}

}  // namespace

ProgramSummary run_contraction_validation(const ContractionValidationSettings& s, const std::filesystem::path& out) {
  check(s);
  std::filesystem::create_directories(out);
  const int steps = static_cast<int>(std::lround(s.duration / s.dt));
  MarkdownReport report("Validating the contraction assumption: CCM vs iLQG");

  // --- Manchester-3 with the certified polynomial metric; nominal: an iLQG manoeuvre to the origin.
  Experiment<Manchester3<double>> m3;
  m3.name = "manchester3";
  const std::string m3_path = metric_path(CCMKIT_SOURCE_DIR, s.manchester_metric, "manchester3.json");
  m3.metric = load_metric<Manchester3<double>, kMaxTerms>(m3_path);
  m3.condition_number = condition_number_of(m3.metric);
  {
    using Model = DiscretizedSystem<Manchester3<double>, RungeKutta4>;
    const Model model{m3.sys, s.dt};
    const ilqg::QuadraticTrackingCost<double, 3, 1> cost(Eigen::Matrix3d::Identity(), Eigen::Matrix<double, 1, 1>::Identity() * 0.1,
                                                         Eigen::Matrix3d::Identity() * 10, {Eigen::Vector3d::Zero()},
                                                         {Eigen::Matrix<double, 1, 1>::Zero()});
    ilqg::IlqgSolver solver(model, cost, steps, model.control_lower(), model.control_upper());
    std::vector<Model::Control> us(static_cast<std::size_t>(steps), Model::Control::Zero());
    std::vector<Model::State> xs;
    solver.rollout(Eigen::Vector3d(1.0, 0.5, -0.5), us, xs);
    const auto nominal = solver.solve(xs, us, 100);
    m3.xs = nominal.xs;
    m3.us = nominal.us;
  }
  // --- Double integrator with the committed constant metric (lambda = 0.8); nominal: a circle of radius 2 at 1 m/s.
  Experiment<DoubleIntegrator<double>> di;
  di.name = "double_integrator";
  const std::string di_path = metric_path(CCMKIT_SOURCE_DIR, s.double_integrator_metric, "double_integrator.json");
  {
    di.metric = load_metric<DoubleIntegrator<double>, kMaxTerms>(di_path);
    di.condition_number = condition_number_of(di.metric);
    const double radius = 2.0, omega = 0.5;
    Eigen::Vector4d x0(radius, 0.0, 0.0, radius * omega);
    di.xs = {x0};
    for (int t = 0; t < steps; ++t) {
      const Eigen::Vector2d p = di.xs.back().head<2>();
      di.us.push_back(-omega * omega * p);  // centripetal acceleration of the circle
      di.xs.push_back(RungeKutta4::step(di.sys, di.xs.back(), di.us.back(), s.dt));
    }
  }
  const auto box_of = [&](const auto& us, auto& lo, auto& hi) {
    lo = us[0];
    hi = us[0];
    for (const auto& u : us) {
      lo = lo.cwiseMin(u);
      hi = hi.cwiseMax(u);
    }
    lo.array() -= s.saturation_margin;
    hi.array() += s.saturation_margin;
  };
  box_of(m3.us, m3.sat_lower, m3.sat_upper);
  box_of(di.us, di.sat_lower, di.sat_upper);

  bool nominal_in_region = true;
  for (const auto& x : m3.xs) nominal_in_region = nominal_in_region && m3.metric.in_region(x);

  report.paragraph(
      "The paper's exponential-tracking assumption is ||x_t - x*_t|| <= gamma^t ||x_0 - x*_0|| with 0 < gamma < 1. "
      "A certified CCM guarantees it in the Riemannian distance d = sqrt(E) with gamma = exp(-lambda dt) per step, "
      "and in the Euclidean norm only up to the factor sqrt(w_upper / w_lower); iLQG has no such guarantee. Each "
      "controller tracks the same nominal trajectory from " + std::to_string(s.trials) +
      " random initial offsets (uniform in +-" + format_number(s.offset) + " per coordinate), for " +
      format_number(s.duration) + " s at dt = " + format_number(s.dt) + " s (RK4, control held over the step, CCM "
      "feedback recomputed every step). Both distances are measured with the certified metric's geodesic (degree 3, "
      "8 nodes). A bound counts as held at a step when the ratio is within (1 + " + format_number(s.tolerance) +
      ") of it: the geodesic energy is converged to 1e-12 relative, so the slack covers the zero-order hold of "
      "the continuous-time law at dt, whose per-step error is O(dt^2).");
  report.paragraph("Manchester-3 metric: " + m3_path + " (lambda = " + format_number(double(m3.metric.lambda)) +
                   ", w_upper / w_lower = " + format_number(m3.condition_number) + ", region |x_i| <= " +
                   format_number(std::min(-double(m3.metric.region_lower.maxCoeff()), double(m3.metric.region_upper.minCoeff()))) +
                   "). Nominal: iLQG "
                   "from (1, 0.5, -0.5) to the origin" + std::string(nominal_in_region ? " (inside the region)." : " (LEAVES the region).") +
                   " Double integrator: constant metric " + di_path + " (lambda = " + format_number(double(di.metric.lambda)) +
                   ", w_upper / w_lower = " + format_number(di.condition_number) + "); nominal: circle of radius 2 at 1 m/s. "
                   "iLQG gains: time-varying LQR along the nominal with Q = I, R = 0.1 I, Qf = 10 I. Saturated cases clamp u "
                   "to the nominal's range +- " + format_number(s.saturation_margin) + "; disturbed cases add noise of std " +
                   format_number(s.disturbance_std) + " per sqrt(s) on the actuated states.");

  // The campaign over trials: trial i runs both systems x conditions x controllers; its results
  // depend on (seed, i) alone.
  const Feedbacks<Manchester3<double>> m3_fb(m3, s.dt);
  const Feedbacks<DoubleIntegrator<double>> di_fb(di, s.dt);
  constexpr std::size_t kPerSystem = kConditions.size() * 2;
  std::ostringstream fp;
  fp << "contraction_validation v1 seed " << s.seed << " " << campaign::exact(s.duration) << " " << campaign::exact(s.dt) << " "
     << campaign::exact(s.offset) << " " << campaign::exact(s.disturbance_std) << " " << campaign::exact(s.saturation_margin) << " "
     << campaign::exact(s.tolerance) << " " << campaign::exact(s.rate_fit_window) << " metrics " << file_hash(m3_path) << " "
     << file_hash(di_path);
  campaign::CampaignSettings camp;
  camp.seeds = {s.first_trial, s.first_trial + s.trials};
  camp.threads = s.threads;
  camp.control = s.run;
  const auto result = campaign::run_campaign(camp, out / "campaign", "contraction_validation", fp.str(), [&](long long i) {
    std::string text;
    for (const auto& r : run_trials_of(m3, m3_fb, s, i)) encode_trial(r, text);
    for (const auto& r : run_trials_of(di, di_fb, s, i)) encode_trial(r, text);
    return text;
  });
  if (!result.writes_outputs) {
    ProgramSummary part;
    part.name = "contraction_validation";
    part.report = out / "campaign";
    part.headlines.push_back("contraction_validation: " + std::to_string(result.computed) + " trial(s) run, " +
                             std::to_string(result.reused) + " from records; records in " + (out / "campaign").string());
    return part;
  }
  if (!s.run.comm || s.run.comm->rank() == 0)
    std::cout << "ccmkit_contraction_validation: " << result.records.size() << " trials (" << result.computed << " run here, "
              << result.reused << " from records)\n";
  std::vector<std::vector<TrialResult>> m3_trials, di_trials;
  for (const auto& rec : result.records) {
    auto all = decode_trials(rec.text, 2 * kPerSystem, rec.seed);
    m3_trials.emplace_back(all.begin(), all.begin() + kPerSystem);
    di_trials.emplace_back(all.begin() + kPerSystem, all.end());
  }
  std::vector<Aggregate> rows = report_experiment(m3, s, m3_trials, out, report);
  const auto rows_di = report_experiment(di, s, di_trials, out, report);
  rows.insert(rows.end(), rows_di.begin(), rows_di.end());

  std::vector<std::vector<std::string>> cells;
  CsvTable summary({"system_index", "condition_index", "controller_ccm", "traj_riemannian", "steps_riemannian",
                    "traj_euclid_paper", "steps_euclid_paper", "traj_euclid_ccm", "lambda_fit_median", "lambda_certified",
                    "saturated_steps", "out_of_region_steps", "trajectories_left_region"});
  bool all_finite = true;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& a = rows[i];
    all_finite = all_finite && a.finite;
    const auto pct = [](double v) { return format_number(100 * v, 3) + "%"; };
    const Interval w = wilson_interval(a.held, a.trials);
    std::ostringstream held;
    held << pct(a.traj_riemannian) << " [" << pct(w.lo) << ", " << pct(w.hi) << "]";
    cells.push_back({a.system, a.condition, a.controller, held.str(), pct(a.steps_riemannian),
                     pct(a.traj_euclid_paper), pct(a.traj_euclid_ccm), format_number(a.lambda_fit_median, 3),
                     format_number(a.lambda_certified, 3), pct(a.saturated), pct(a.out_of_region)});
    summary.add_row({double(a.system == "manchester3" ? 0 : 1), double(i % 8 / 2), a.controller == "CCM" ? 1.0 : 0.0,
                     a.traj_riemannian, a.steps_riemannian, a.traj_euclid_paper, a.steps_euclid_paper, a.traj_euclid_ccm,
                     a.lambda_fit_median, a.lambda_certified, a.saturated, a.out_of_region, a.left_region});
  }
  summary.write(out / "summary.csv");
  report.heading("Summary");
  report.table({"system", "condition", "controller", "trajectories within d_t <= gamma^t d_0 [95% Wilson]", "steps within",
                "trajectories within e_t <= gamma^t e_0 (paper)", "trajectories within sqrt(cond) gamma^t e_0",
                "empirical rate (median, first " + format_number(s.rate_fit_window) + " s) [1/s]", "certified lambda",
                "saturated steps", "steps outside region"},
               cells);
  report.paragraph("Reading the table: in the ideal case the CCM closed loop satisfies the Riemannian bound on every "
                   "trajectory if the certificate and the law are right; the Euclidean form of the paper's assumption "
                   "(no constant) need not hold for CCM either, which is why the constant sqrt(w_upper / w_lower) "
                   "matters when the bound is used in Lemma 3. Saturation and disturbances break the guarantee by design; "
                   "the table shows by how much. Where iLQG meets a bound here, that is an observation for these offsets, "
                   "gains and this nominal, not a guarantee: it has no certificate, and its contraction rate in Lemma 3 "
                   "has to be estimated (the empirical-rate column is one such estimate).");
  campaign::write_output(out / "report.md", report.text());

  const auto find = [&](const std::string& sys, const std::string& cond, const std::string& ctrl) {
    for (const auto& a : rows)
      if (a.system == sys && a.condition == cond && a.controller == ctrl) return a;
    return Aggregate{};
  };
  const auto m3c = find("manchester3", "ideal", "CCM"), m3i = find("manchester3", "ideal", "iLQG");
  ProgramSummary sum;
  sum.name = "contraction_validation";
  sum.report = out / "report.md";
  sum.ok = all_finite;
  sum.headlines = {"Manchester-3, ideal: Riemannian bound held on " + format_number(100 * m3c.traj_riemannian, 3) +
                       "% of CCM and " + format_number(100 * m3i.traj_riemannian, 3) + "% of iLQG trajectories",
                   "empirical contraction rate (median): CCM " + format_number(m3c.lambda_fit_median, 3) + ", iLQG " +
                       format_number(m3i.lambda_fit_median, 3) + " vs certified " + format_number(m3c.lambda_certified, 3) +
                       " [1/s]"};
  return sum;
}

}  // namespace ccmkit::notebooks
