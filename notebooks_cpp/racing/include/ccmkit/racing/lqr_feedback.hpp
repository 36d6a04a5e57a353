#pragma once
// iLQG tracking feedback for general discrete-time models x_{t+1} = step(x_t, u_t) (the racing
// car models are not control affine and have no analytic Jacobians): along the nominal
// trajectory handed over by Tube-MPPI / RMPPI before every sampling pass, the step map is
// linearised by central differences (in double),
//   A_t = d step / dx (x*_t, u*_t),  B_t = d step / du (x*_t, u*_t),
// and the gains of the time-varying LQR problem
//   min sum_t 1/2 (e_t^T Q e_t + k_t^T R k_t) + 1/2 e_T^T Qf e_T
// come from ilqg::compute_tracking_gains (the project's one Riccati backward pass), i.e.
//   K_t = -(R + B_t^T P_{t+1} B_t)^{-1} B_t^T P_{t+1} A_t,  P_t = Q + A_t^T P_{t+1} (A_t + B_t K_t).
// The feedback is k(t, x, x*, u*) = K_t (x - x*) ADDED to u* (systems/feedback.hpp; K contains the
// minus sign): the local-linearisation (iLQG) tracking controller of the paper (Williams et al.
// 2019). Unlike ilqg::GainScheduleFeedback the view below wraps the heading error into [-pi, pi).

#include <Eigen/Cholesky>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "ccmkit/ilqg/tracking_gains.hpp"
#include "ccmkit/systems/config.hpp"
#include "ccmkit/systems/discrete_model.hpp"

namespace ccmkit::racing {

/// The trivially copyable feedback the rollouts evaluate (non-owning view of the gains).
template <class S, int NX, int NU>
struct GainScheduleView {
  const Mat<S, NU, NX>* gains = nullptr;
  int horizon = 0;
  int heading_index = 2;  // state entry wrapped to [-pi, pi) in the error (-1: none)

  CCMKIT_HD Vec<S, NU> operator()(int t, const Vec<S, NX>& x, const Vec<S, NX>& x_nom, const Vec<S, NU>& /*u_nom*/) const {
    if (gains == nullptr || horizon <= 0) return Vec<S, NU>::Zero();
    Vec<S, NX> e = x - x_nom;
    if (heading_index >= 0) {
      using std::floor;
      const S two_pi = S(6.283185307179586);
      e(heading_index) -= two_pi * floor((e(heading_index) + S(0.5) * two_pi) / two_pi);
    }
    const int i = t < 0 ? 0 : (t < horizon ? t : horizon - 1);
    return gains[i] * e;
  }
};

/// A FeedbackProvider (rmppi/controllers.hpp) for any RolloutModel M.
template <class M>
class LqrTrackingProvider {
 public:
  using S = typename M::Scalar;
  static constexpr int NX = M::kNX;
  static constexpr int NU = M::kNU;
  using State = typename M::State;
  using Control = typename M::Control;
  using Gain = Mat<S, NU, NX>;

  struct Weights {
    Mat<double, NX, NX> Q = Mat<double, NX, NX>::Identity();
    Mat<double, NU, NU> R = Mat<double, NU, NU>::Identity();
    Mat<double, NX, NX> Qf = Mat<double, NX, NX>::Identity();
    double state_step = 1e-3;    // central-difference step for x (times max(1, |x_i|)); 1e-3 keeps
    double control_step = 1e-3;  // float models accurate to ~1e-4 relative ... and for u
  };

  LqrTrackingProvider() = default;
  /// Throws std::invalid_argument unless R is positive definite and Q, Qf are symmetric.
  LqrTrackingProvider(const M& model, const Weights& w, int heading_index = 2)
      : model_(model), w_(w), heading_index_(heading_index), valid_(true) {
    if (Eigen::LLT<Mat<double, NU, NU>>(w.R).info() != Eigen::Success)
      throw std::invalid_argument("LqrTrackingProvider: R must be positive definite");
    if ((w.Q - w.Q.transpose()).cwiseAbs().maxCoeff() > 1e-12 || (w.Qf - w.Qf.transpose()).cwiseAbs().maxCoeff() > 1e-12)
      throw std::invalid_argument("LqrTrackingProvider: Q and Qf must be symmetric");
    if (!(w.state_step > 0 && w.control_step > 0))
      throw std::invalid_argument("LqrTrackingProvider: finite-difference steps must be > 0, got " + std::to_string(w.state_step) +
                                  ", " + std::to_string(w.control_step));
  }

  /// The model seen by ilqg: double precision, step of M, central-difference jacobians().
  struct LinearisedModel {
    using Scalar = double;
    static constexpr int kNX = NX;
    static constexpr int kNU = NU;
    using State = Vec<double, NX>;
    using Control = Vec<double, NU>;
    const LqrTrackingProvider* self = nullptr;
    State step(const State& x, const Control& u) const {
      return self->model_.step(typename M::State(x.template cast<S>()), typename M::Control(u.template cast<S>())).template cast<double>();
    }
    StepJacobians<LinearisedModel> jacobians(const State& x, const Control& u) const {
      StepJacobians<LinearisedModel> J;
      self->linearise(typename M::State(x.template cast<S>()), typename M::Control(u.template cast<S>()), J.A, J.B);
      return J;
    }
  };

  /// xs: T+1 nominal states, us: T nominal controls. A nominal trajectory that is not finite
  /// (a diverged model rollout) gives zero gains for this pass instead of an exception.
  void update(const State* xs, const Control* us, int T) {
    gains_.assign(static_cast<std::size_t>(T > 0 ? T : 0), Gain::Zero());
    if (!valid_ || T <= 0) return;
    std::vector<Vec<double, NX>> xd(static_cast<std::size_t>(T) + 1);
    std::vector<Vec<double, NU>> ud(static_cast<std::size_t>(T));
    for (int t = 0; t <= T; ++t) xd[static_cast<std::size_t>(t)] = xs[t].template cast<double>();
    for (int t = 0; t < T; ++t) ud[static_cast<std::size_t>(t)] = us[t].template cast<double>();
    for (const auto& x : xd)
      if (!x.allFinite()) return;
    for (const auto& u : ud)
      if (!u.allFinite()) return;
    try {
      const auto g = ilqg::compute_tracking_gains(LinearisedModel{this}, xd, ud, w_.Q, w_.R, w_.Qf);
      for (int t = 0; t < T; ++t) {
        const auto& K = g.K[static_cast<std::size_t>(t)];
        gains_[static_cast<std::size_t>(t)] = K.allFinite() ? Gain(K.template cast<S>()) : Gain::Zero();
      }
    } catch (const std::exception&) {
      // Non-finite Jacobians (FD across a model singularity): keep zero gains for this pass.
      gains_.assign(static_cast<std::size_t>(T), Gain::Zero());
    }
  }

  GainScheduleView<S, NX, NU> feedback() const {
    GainScheduleView<S, NX, NU> v;
    v.gains = gains_.empty() ? nullptr : gains_.data();
    v.horizon = static_cast<int>(gains_.size());
    v.heading_index = heading_index_;
    return v;
  }
  const std::vector<Gain>& gains() const { return gains_; }

  /// Central-difference Jacobians of model.step at (x, u), in double.
  void linearise(const State& x, const Control& u, Mat<double, NX, NX>& A, Mat<double, NX, NU>& B) const {
    for (int j = 0; j < NX; ++j) {
      const double h = w_.state_step * std::max(1.0, std::abs(double(x(j))));
      State xp = x, xm = x;
      xp(j) += S(h);
      xm(j) -= S(h);
      A.col(j) = (model_.step(xp, u) - model_.step(xm, u)).template cast<double>() / (double(xp(j)) - double(xm(j)));
    }
    for (int j = 0; j < NU; ++j) {
      const double h = w_.control_step * std::max(1.0, std::abs(double(u(j))));
      Control up = u, um = u;
      up(j) += S(h);
      um(j) -= S(h);
      B.col(j) = (model_.step(x, up) - model_.step(x, um)).template cast<double>() / (double(up(j)) - double(um(j)));
    }
  }

 private:
  M model_{};
  Weights w_{};
  int heading_index_ = 2;
  bool valid_ = false;
  std::vector<Gain> gains_;
};

}  // namespace ccmkit::racing
