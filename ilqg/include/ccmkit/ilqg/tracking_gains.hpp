#pragma once
// Time-varying tracking gains along a nominal trajectory (x*, u*), and the feedback that applies them.
//
// Sign convention (systems/feedback.hpp): u = u* + k with k = K_t (x - x*_t); K_t already contains
// the minus sign of the LQR law. The gains are those of the finite-horizon LQR problem obtained by
// linearising the model along (x*, u*) with the quadratic tracking cost (Q, R, Qf), i.e. one iLQG
// backward pass at the nominal trajectory without regularisation.

#include <stdexcept>
#include <string>
#include <vector>

#include "ccmkit/ilqg/backward_pass.hpp"
#include "ccmkit/ilqg/cost.hpp"
#include "ccmkit/ilqg/validation.hpp"
#include "ccmkit/systems/discrete_model.hpp"

namespace ccmkit::ilqg {

/// Non-owning, trivially copyable view of a gain schedule: the TrackingFeedback that RMPPI evaluates
/// inside its rollouts on CPU and GPU. `gains` points to `horizon` matrices (host or device memory);
/// beyond the horizon the last gain is held.
template <class Model>
struct GainScheduleFeedback {
  using S = typename Model::Scalar;
  using Gain = Mat<S, Model::kNU, Model::kNX>;
  using State = Vec<S, Model::kNX>;
  using Control = Vec<S, Model::kNU>;

  const Gain* gains = nullptr;
  int horizon = 0;

  CCMKIT_HD Control operator()(int t, const State& x, const State& x_nom, const Control& /*u_nom*/) const {
    if (horizon <= 0) return Control::Zero();
    const int i = t < 0 ? 0 : (t < horizon ? t : horizon - 1);
    return gains[i] * (x - x_nom);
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

/// Gains along (xs_nom, us_nom) for a discrete model (xs_nom: T + 1 states, us_nom: T controls).
template <DiscreteModel Model>
TrackingGains<Model> compute_tracking_gains(const Model& model, const std::vector<typename Model::State>& xs_nom,
                                            const std::vector<typename Model::Control>& us_nom,
                                            const Mat<typename Model::Scalar, Model::kNX, Model::kNX>& Q,
                                            const Mat<typename Model::Scalar, Model::kNU, Model::kNU>& R,
                                            const Mat<typename Model::Scalar, Model::kNX, Model::kNX>& Qf) {
  using S = typename Model::Scalar;
  if (us_nom.empty()) throw std::invalid_argument("compute_tracking_gains: us_nom is empty; expected horizon >= 1 controls");
  if (xs_nom.size() != us_nom.size() + 1)
    throw std::invalid_argument("compute_tracking_gains: xs_nom has " + std::to_string(xs_nom.size()) +
                                " states; expected us_nom.size() + 1 = " + std::to_string(us_nom.size() + 1));
  for (std::size_t t = 0; t < xs_nom.size(); ++t) require_finite(xs_nom[t], "compute_tracking_gains: xs_nom", t);
  for (std::size_t t = 0; t < us_nom.size(); ++t) require_finite(us_nom[t], "compute_tracking_gains: us_nom", t);
  const QuadraticTrackingCost<S, Model::kNX, Model::kNU> cost(Q, R, Qf, xs_nom, us_nom);

  BackwardPassWorkspace<Model> ws;
  ws.resize(static_cast<int>(us_nom.size()));
  for (std::size_t t = 0; t < us_nom.size(); ++t) {
    ws.jacobians[t] = model.jacobians(xs_nom[t], us_nom[t]);
    ws.running[t] = cost.running_derivatives(static_cast<int>(t), xs_nom[t], us_nom[t]);
  }
  ws.terminal = cost.terminal_derivatives(xs_nom.back());
  // R is positive definite and Vxx stays positive semidefinite, so Quu = R + B^T Vxx B is positive
  // definite and no regularisation is needed.
  if (!riccati_backward_pass(ws, S(0), ControlLimits::kNone, us_nom, us_nom[0], us_nom[0]))
    throw std::runtime_error("compute_tracking_gains: Quu lost positive definiteness (numerical breakdown)");
  return TrackingGains<Model>{std::move(ws.K)};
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
