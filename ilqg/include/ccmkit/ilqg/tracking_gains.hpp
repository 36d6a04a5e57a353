#pragma once
// Time-varying tracking gains along a nominal trajectory (x*, u*), and the feedback that applies them.
//
// Sign convention (systems/feedback.hpp): u = u* + k with k = K_t (x - x*_t); K_t already contains
// the minus sign of the LQR law. The gains are those of the finite-horizon LQR problem obtained by
// linearising the model along (x*, u*) with the quadratic tracking cost (Q, R, Qf), i.e. one iLQG
// backward pass at the nominal trajectory without regularisation.

#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "ccmkit/ilqg/backward_pass.hpp"
#include "ccmkit/ilqg/cost.hpp"
#include "ccmkit/ilqg/validation.hpp"
#include "ccmkit/systems/discrete_model.hpp"
#include "ccmkit/systems/lanes.hpp"
#include "ccmkit/systems/small_linalg.hpp"

namespace ccmkit::ilqg {

/// Non-owning, trivially copyable view of a gain schedule: the TrackingFeedback that RMPPI evaluates
/// inside its rollouts on CPU and GPU. `gains` points to `horizon` matrices (host or device memory);
/// beyond the horizon the last gain is held. Model::Scalar may be a SIMD batch (one rollout per
/// lane, systems/lanes.hpp): the gains stay plain matrices of its element type and are broadcast.
template <class Model>
struct GainScheduleFeedback {
  using S = typename Model::Scalar;
  using Gain = Mat<lane_scalar_t<S>, Model::kNU, Model::kNX>;
  using State = Vec<S, Model::kNX>;
  using Control = Vec<S, Model::kNU>;

  const Gain* gains = nullptr;
  int horizon = 0;

  CCMKIT_HD Control operator()(int t, const State& x, const State& x_nom, const Control& /*u_nom*/) const {
    if (horizon <= 0) return Control::Zero();
    const int i = t < 0 ? 0 : (t < horizon ? t : horizon - 1);
    if constexpr (lane_width<S> > 1) {
      return gains[i].template cast<S>() * (x - x_nom);
    } else {
      return gains[i] * (x - x_nom);
    }
  }

  /// The same view for the model cast to To, a scalar with the same element type (a SIMD batch of
  /// S): the gains are shared.
  template <class To>
    requires std::is_same_v<lane_scalar_t<To>, lane_scalar_t<S>> && requires(const Model& m) { m.template cast<To>(); }
  auto cast() const {
    return GainScheduleFeedback<decltype(std::declval<const Model&>().template cast<To>())>{gains, horizon};
  }
};

/// Owning gain schedule.
template <class Model>
struct TrackingGains {
  using S = typename Model::Scalar;
  using Gain = Mat<S, Model::kNU, Model::kNX>;
  std::vector<Gain> K;

  int horizon() const { return static_cast<int>(K.size()); }
  /// The view stays valid while this object lives and K is not resized.
  GainScheduleFeedback<Model> feedback() const { return {K.data(), horizon()}; }
};

/// The tracking-gain recursion itself: device-safe (CCMKIT_HD, no allocation, no Eigen
/// decomposition), so the GPU back end recomputes the gains along its nominal trajectory with this
/// same code. With A_t, B_t the model's Jacobians at (x*_t, u*_t) and the tracking cost
/// 1/2 dx^T Q dx + 1/2 du^T R du per step, 1/2 dx^T Qf dx at T (its gradient vanishes on the
/// nominal, so the feed-forward k_t of the iLQG backward pass is 0):
///   P_T = Qf;  Quu = R + B^T P B;  Qux = B^T P A;  K_t = -Quu^{-1} Qux;
///   P_t = Q + A^T P A + Qux^T K_t   (symmetrised).
/// Writes K[0..T-1]; returns false (K partly written) when some Quu is not positive definite or an
/// input is not finite.
template <DiscreteModel Model>
CCMKIT_HD bool tracking_gain_recursion(const Model& model, const typename Model::State* xs_nom,
                                       const typename Model::Control* us_nom, int T,
                                       const Mat<typename Model::Scalar, Model::kNX, Model::kNX>& Q,
                                       const Mat<typename Model::Scalar, Model::kNU, Model::kNU>& R,
                                       const Mat<typename Model::Scalar, Model::kNX, Model::kNX>& Qf,
                                       Mat<typename Model::Scalar, Model::kNU, Model::kNX>* K) {
  using S = typename Model::Scalar;
  constexpr int NX = Model::kNX;
  constexpr int NU = Model::kNU;
  Mat<S, NX, NX> P = Qf;
  for (int t = T - 1; t >= 0; --t) {
    const auto J = model.jacobians(xs_nom[t], us_nom[t]);
    const Mat<S, NX, NX> PA = P * J.A;
    const Mat<S, NU, NU> Quu = R + J.B.transpose() * P * J.B;
    const Mat<S, NU, NX> Qux = J.B.transpose() * PA;
    Mat<S, NU, NU> L = Mat<S, NU, NU>::Zero();
    if (!linalg::cholesky<S, NU>(Quu, L)) return false;
    Mat<S, NU, NX> Kt;
    for (int j = 0; j < NX; ++j) Kt.col(j) = -linalg::cholesky_solve<S, NU>(L, Vec<S, NU>(Qux.col(j)));
    if (!linalg::all_finite(Kt)) return false;
    K[t] = Kt;
    const Mat<S, NX, NX> Pn = Q + J.A.transpose() * PA + Qux.transpose() * Kt;
    P = S(0.5) * (Pn + Pn.transpose());
  }
  return true;
}

/// Gains along (xs_nom, us_nom) for a discrete model (xs_nom: T + 1 states, us_nom: T controls).
template <DiscreteModel Model>
TrackingGains<Model> compute_tracking_gains(const Model& model, const std::vector<typename Model::State>& xs_nom,
                                            const std::vector<typename Model::Control>& us_nom,
                                            const Mat<typename Model::Scalar, Model::kNX, Model::kNX>& Q,
                                            const Mat<typename Model::Scalar, Model::kNU, Model::kNU>& R,
                                            const Mat<typename Model::Scalar, Model::kNX, Model::kNX>& Qf) {
  if (us_nom.empty()) throw std::invalid_argument("compute_tracking_gains: us_nom is empty; expected horizon >= 1 controls");
  if (xs_nom.size() != us_nom.size() + 1)
    throw std::invalid_argument("compute_tracking_gains: xs_nom has " + std::to_string(xs_nom.size()) +
                                " states; expected us_nom.size() + 1 = " + std::to_string(us_nom.size() + 1));
  for (std::size_t t = 0; t < xs_nom.size(); ++t) require_finite(xs_nom[t], "compute_tracking_gains: xs_nom", t);
  for (std::size_t t = 0; t < us_nom.size(); ++t) require_finite(us_nom[t], "compute_tracking_gains: us_nom", t);
  require_finite(Q, "compute_tracking_gains: Q", 0);
  require_finite(R, "compute_tracking_gains: R", 0);
  require_finite(Qf, "compute_tracking_gains: Qf", 0);
  TrackingGains<Model> gains;
  gains.K.resize(us_nom.size());
  // R is positive definite and P stays positive semidefinite, so Quu = R + B^T P B is positive
  // definite; a failure is a numerical breakdown (or an R that is not positive definite).
  if (!tracking_gain_recursion(model, xs_nom.data(), us_nom.data(), static_cast<int>(us_nom.size()), Q, R, Qf, gains.K.data()))
    throw std::runtime_error("compute_tracking_gains: Quu = R + B^T P B is not positive definite (is R positive definite?) "
                             "or the gains are not finite");
  return gains;
}

/// Convenience overload for a control-affine system with an integrator and time step dt [s].
template <class Integ, ControlAffineSystem Sys>
  requires Integrator<Integ, Sys>
TrackingGains<DiscretizedSystem<Sys, Integ>> compute_tracking_gains(
    const Sys& sys, typename Sys::Scalar dt, const std::vector<typename Sys::State>& xs_nom,
    const std::vector<typename Sys::Control>& us_nom, const typename Sys::StateMatrix& Q,
    const Mat<typename Sys::Scalar, Sys::kNU, Sys::kNU>& R, const typename Sys::StateMatrix& Qf) {
  return compute_tracking_gains(DiscretizedSystem<Sys, Integ>{sys, dt}, xs_nom, us_nom, Q, R, Qf);
}

}  // namespace ccmkit::ilqg
