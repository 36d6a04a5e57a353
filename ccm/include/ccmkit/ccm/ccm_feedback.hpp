#pragma once
// CCM tracking feedback laws (docs/models.md sec. 2), u = u_nom + k(x, x_nom, u_nom):
//
//  - min-norm (Singh et al.): with the geodesic gamma from x_nom (s = 0) to x (s = 1), its energy E
//    and g0 = gamma_s(0), g1 = gamma_s(1),
//        a = 2 g1^T M(x) (f(x) + B(x) u_nom) - 2 g0^T M(x_nom) (f(x_nom) + B(x_nom) u_nom) + 2 lambda E,
//        b = 2 B(x)^T M(x) g1,
//    k = 0 if a <= 0, else k = -(a / b^T b) b  (the smallest k with dE/dt <= -2 lambda E);
//  - integral (Manchester): k = int_0^1 -1/2 rho(gamma) B(gamma)^T M(gamma) gamma_s ds, evaluated
//    with the geodesic's Clenshaw-Curtis quadrature (needs the rho-form metric).
// Both give E(t) <= E(0) exp(-2 lambda t) for the continuous-time closed loop without input limits.
// B may depend on the state (B(x), B(x_nom), B(gamma) are evaluated where they appear); d(B u)/dx is
// not needed: the first variation of E uses only the velocities at the geodesic's ends, and the
// Killing condition C2 (ccm_conditions.hpp), which the metric's certificate checks, carries it.
//
// CcmFeedback satisfies the TrackingFeedback concept (systems/feedback.hpp): its const,
// CCMKIT_HD, allocation-free operator() returns the correction k (cold-start geodesic; never
// NaN: zero when the geodesic cannot be computed). evaluate() is the same computation with a warm
// start and a full report; compute() is the host API that validates its inputs (throws on NaN).
// Input saturation (settings.saturate): u_nom + k is clamped to the system's actuator box and the
// returned k is the clamped correction; the report says when that happened.

#include <cmath>
#include <stdexcept>
#include <string>

#include "ccmkit/ccm/geodesic.hpp"
#include "ccmkit/ccm/metric.hpp"
#include "ccmkit/ccm/small_linalg.hpp"
#include "ccmkit/systems/feedback.hpp"
#include "ccmkit/systems/system.hpp"

namespace ccmkit::ccm {

enum class CcmLaw { MinNorm, Integral };

struct CcmFeedbackSettings {
  CcmLaw law = CcmLaw::MinNorm;
  bool saturate = true;  // clamp u_nom + k to [control_lower, control_upper] of the system
  double lambda = 0;     // contraction rate used by the min-norm law [1/s]; <= 0: the metric's certified lambda
};

template <class S, int NU>
struct CcmFeedbackResult {
  Vec<S, NU> k = Vec<S, NU>::Zero();              // correction added to u_nom (saturated when enabled)
  Vec<S, NU> k_unsaturated = Vec<S, NU>::Zero();  // the law's correction before clamping
  S energy = S(0);          // Riemannian energy of the geodesic (no factor 1/2)
  // First variation of E along the closed loop (both laws): dE/dt + 2 lambda E = a + b^T k with
  //   a = 2 g1^T M(x)(f(x) + B(x) u_nom) - 2 g0^T M(x_nom)(f(x_nom) + B(x_nom) u_nom) + 2 lambda E,
  //   b = 2 B(x)^T M(x) g1   (exact for an exact geodesic; discretisation error otherwise).
  S rate_without_feedback = S(0);           // a
  Vec<S, NU> rate_gradient = Vec<S, NU>::Zero();  // b
  S energy_rate = S(0);     // a + b^T k_unsaturated: <= 0 means dE/dt <= -2 lambda E is achieved
  S validity = S(0);        // geodesic constant-speed validity measure
  int geodesic_iterations = 0;
  bool geodesic_converged = false;
  bool saturated = false;      // some component of u_nom + k was clamped
  bool out_of_region = false;  // x or x_nom outside the metric's certified region (k still computed)
  bool valid = false;          // false: W not PD on the curve or non-finite input; k = 0 then
};

template <ControlAffineSystem Sys, int MaxTerms, int MaxDegree = 5, int MaxNodes = 12>
class CcmFeedback {
 public:
  using S = typename Sys::Scalar;
  static constexpr int NX = Sys::kNX;
  static constexpr int NU = Sys::kNU;
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  using Metric = PolynomialDualMetric<S, NX, MaxTerms>;
  using Solver = GeodesicSolver<S, NX, MaxDegree, MaxNodes>;
  using Geodesic = GeodesicResult<S, NX, MaxDegree>;
  using Result = CcmFeedbackResult<S, NU>;
  /// What one sampled rollout carries from step to step (rmppi/sampling.hpp): the last geodesic,
  /// which warm-starts the next solve of the same rollout.
  using RolloutState = Geodesic;

  CcmFeedback(const Sys& sys, const Metric& metric, const GeodesicSettings& geodesic = {},
              const CcmFeedbackSettings& settings = {})
      : sys_(sys), metric_(metric), solver_(geodesic), law_(settings.law), saturate_(settings.saturate) {
    const double lambda = settings.lambda > 0 ? settings.lambda : double(metric.lambda);
    if (!(lambda > 0) || !std::isfinite(lambda))
      throw std::invalid_argument("CcmFeedback: contraction rate lambda = " + std::to_string(lambda) +
                                  " (settings.lambda or the metric's), expected > 0");
    lambda_ = S(lambda);
    if (law_ == CcmLaw::Integral && !metric.has_rho)
      throw std::invalid_argument("CcmFeedback: the integral law needs rho(x) (a rho-form metric); the metric has none");
  }

  CCMKIT_HD const Sys& system() const { return sys_; }
  CCMKIT_HD const Metric& metric() const { return metric_; }
  CCMKIT_HD const Solver& solver() const { return solver_; }
  CCMKIT_HD S lambda() const { return lambda_; }

  /// TrackingFeedback: correction added to u_nom (cold-start geodesic).
  CCMKIT_HD Control operator()(int /*t*/, const State& x, const State& x_nom, const Control& u_nom) const {
    Result r;
    Geodesic g;
    evaluate(x, x_nom, u_nom, nullptr, r, g);
    return r.k;
  }

  /// Same, warm-started from and updating `geodesic` (a caller-owned state, e.g. per rollout).
  /// `group` (geodesic.hpp) lets cooperating threads share the geodesic's quadrature nodes.
  template <class Group = SerialNodes>
  CCMKIT_HD Control operator()(int /*t*/, const State& x, const State& x_nom, const Control& u_nom, Geodesic& geodesic,
                               const Group& group = Group{}) const {
    Result r;
    const Geodesic warm = geodesic;
    evaluate(x, x_nom, u_nom, warm.degree > 0 ? &warm : nullptr, r, geodesic, group);
    return r.k;
  }

  /// Full computation; never throws. warm may be null; geodesic receives the curve used.
  template <class Group = SerialNodes>
  CCMKIT_HD void evaluate(const State& x, const State& x_nom, const Control& u_nom, const Geodesic* warm, Result& out,
                          Geodesic& geodesic, const Group& group = Group{}) const {
    out = Result{};
    out.out_of_region = !metric_.in_region(x) || !metric_.in_region(x_nom);
    if (!(all_finite(x) && all_finite(x_nom) && all_finite(u_nom))) return;
    solver_.solve(metric_, x_nom, x, warm, geodesic, group);
    out.energy = geodesic.energy;
    out.validity = geodesic.validity;
    out.geodesic_iterations = geodesic.iterations;
    out.geodesic_converged = geodesic.converged;
    if (!geodesic.metric_positive_definite || !(geodesic.energy == geodesic.energy)) return;
    Control k = Control::Zero();
    if (!first_variation_(x, x_nom, u_nom, geodesic, out.rate_without_feedback, out.rate_gradient)) return;
    if (law_ == CcmLaw::MinNorm) {
      if (!min_norm_(out.rate_without_feedback, out.rate_gradient, k)) return;
    } else {
      if (!integral_(geodesic, k)) return;
    }
    if (!all_finite(k)) return;
    out.energy_rate = out.rate_without_feedback + out.rate_gradient.dot(k);
    out.valid = true;
    out.k_unsaturated = k;
    out.k = k;
    if (saturate_) {
      const Control u = u_nom + k;
      const Control uc = u.cwiseMax(sys_.control_lower()).cwiseMin(sys_.control_upper());
      for (int i = 0; i < NU; ++i)
        if (uc(i) != u(i)) out.saturated = true;
      out.k = uc - u_nom;
    }
  }

  /// Host API: validates the inputs (throws std::invalid_argument naming a non-finite endpoint or
  /// nominal control), then evaluate(). warm_inout (may be null) is used and updated.
  Result compute(const State& x, const State& x_nom, const Control& u_nom, Geodesic* warm_inout = nullptr) const {
    auto check = [](const auto& v, const char* what) {
      for (int i = 0; i < v.size(); ++i)
        if (!std::isfinite(double(v(i))))
          throw std::invalid_argument(std::string("CcmFeedback::compute: ") + what + "[" + std::to_string(i) +
                                      "] is not finite (" + std::to_string(double(v(i))) + ")");
    };
    check(x, "x");
    check(x_nom, "x_nom");
    check(u_nom, "u_nom");
    Result r;
    Geodesic g;
    const bool use_warm = warm_inout != nullptr && warm_inout->degree > 0;
    evaluate(x, x_nom, u_nom, use_warm ? warm_inout : nullptr, r, g);
    if (warm_inout) *warm_inout = g;
    return r;
  }

 private:
  CCMKIT_HD bool first_variation_(const State& x, const State& x_nom, const Control& u_nom, const Geodesic& g, S& a,
                                  Control& b) const {
    State gamma, g0, g1;
    solver_.point_at_node(g, 0, gamma, g0);
    solver_.point_at_node(g, solver_.nodes() - 1, gamma, g1);
    Mat<S, NX, NX> M1, M0;
    if (!metric_.M(x, M1) || !metric_.M(x_nom, M0)) return false;
    const typename Sys::InputMatrix B1 = sys_.B(x);
    const State xdot = sys_.f(x) + B1 * u_nom;
    const State xdot_nom = sys_.f(x_nom) + sys_.B(x_nom) * u_nom;
    const State Mg1 = M1 * g1;
    a = S(2) * Mg1.dot(xdot) - S(2) * g0.dot(M0 * xdot_nom) + S(2) * lambda_ * g.energy;
    b = S(2) * (B1.transpose() * Mg1);
    return a == a;
  }

  CCMKIT_HD static bool min_norm_(S a, const Control& b, Control& k) {
    k.setZero();
    if (!(a > S(0))) return true;
    // a > 0 with b = 0 means the CCM condition fails here (outside the certified region or a bad
    // metric): no finite correction achieves the rate; report invalid rather than divide by 0.
    const S bb = b.squaredNorm();
    if (!(bb > S(0))) return false;
    k = -(a / bb) * b;
    return true;
  }

  CCMKIT_HD bool integral_(const Geodesic& g, Control& k) const {
    k.setZero();
    for (int q = 0; q < solver_.nodes(); ++q) {
      State gamma, gs;
      solver_.point_at_node(g, q, gamma, gs);
      Mat<S, NX, NX> M;
      if (!metric_.M(gamma, M)) return false;
      k -= (S(0.5) * solver_.weight(q) * metric_.rho(gamma)) * (sys_.B(gamma).transpose() * (M * gs));
    }
    return true;
  }

  Sys sys_;
  Metric metric_;
  Solver solver_;
  S lambda_ = S(1);
  CcmLaw law_ = CcmLaw::MinNorm;
  bool saturate_ = true;
};

}  // namespace ccmkit::ccm
