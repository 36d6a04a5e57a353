#pragma once
// iLQG tracking feedback for general discrete-time models x_{t+1} = step(x_t, u_t) (the racing
// car models are not control affine and have no analytic Jacobians): along the nominal
// trajectory handed over by Tube-MPPI / RMPPI before every sampling pass, the step map is
// linearised by central differences (in double),
//   A_t = d step / dx (x*_t, u*_t),  B_t = d step / du (x*_t, u*_t),
// and the gains of the time-varying LQR problem
//   min sum_t 1/2 (e_t^T Q e_t + k_t^T R k_t) + 1/2 e_T^T Qf e_T
// come from ilqg::tracking_gain_recursion (the project's one Riccati backward pass), i.e.
//   K_t = -(R + B_t^T P_{t+1} B_t)^{-1} B_t^T P_{t+1} A_t,  P_t = Q + A_t^T P_{t+1} (A_t + B_t K_t).
// The feedback is k(t, x, x*, u*) = K_t (x - x*) ADDED to u* (systems/feedback.hpp; K contains the
// minus sign): the local-linearisation (iLQG) tracking controller of the paper (Williams et al.
// 2019). Unlike ilqg::GainScheduleFeedback the view below wraps the heading error into [-pi, pi).
// The linearisation and the update are CCMKIT_HD functions shared with the GPU provider
// (gpu_lqr_feedback.cuh): one implementation, in phases: 0 (inputs finite), 1 (the Jacobians, one
// independent item per nominal point and column: parallel over the horizon on the GPU), 2 (the
// Riccati recursion over them, sequential in time). lqr_tracking_gains runs them in one thread.

#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "ccmkit/ilqg/tracking_gains.hpp"
#include "ccmkit/systems/config.hpp"
#include "ccmkit/systems/discrete_model.hpp"
#include "ccmkit/systems/lanes.hpp"
#include "ccmkit/systems/small_linalg.hpp"

namespace ccmkit::racing {

/// The trivially copyable feedback the rollouts evaluate (non-owning view of the gains). S may be a
/// SIMD batch (one rollout per lane, the batched CPU executor): the gains stay matrices of its
/// element type and are broadcast (cast<To>() gives that view of the same gains).
template <class S, int NX, int NU>
struct GainScheduleView {
  const Mat<lane_scalar_t<S>, NU, NX>* gains = nullptr;
  int horizon = 0;
  int heading_index = 2;  // state entry wrapped to [-pi, pi) in the error (-1: none)

  CCMKIT_HD Vec<S, NU> operator()(int t, const Vec<S, NX>& x, const Vec<S, NX>& x_nom, const Vec<S, NU>& /*u_nom*/) const {
    if (gains == nullptr || horizon <= 0) return Vec<S, NU>::Zero();
    Vec<S, NX> e = x - x_nom;
    if (heading_index >= 0) {
      using std::floor;
      const S two_pi = S(6.283185307179586);
      e(heading_index) -= two_pi * floor(S((e(heading_index) + S(0.5) * two_pi) / two_pi));
    }
    const int i = t < 0 ? 0 : (t < horizon ? t : horizon - 1);
    if constexpr (lane_width<S> > 1) {
      return gains[i].template cast<S>() * e;
    } else {
      return gains[i] * e;
    }
  }

  template <class To>
    requires std::is_same_v<lane_scalar_t<To>, lane_scalar_t<S>>
  GainScheduleView<To, NX, NU> cast() const {
    return {gains, horizon, heading_index};
  }
};

/// Weights of the tracking problem and the finite-difference steps (shared by the CPU provider
/// below and the GPU provider of gpu_lqr_feedback.cuh).
template <int NX, int NU>
struct LqrWeights {
  Mat<double, NX, NX> Q = Mat<double, NX, NX>::Identity();
  Mat<double, NU, NU> R = Mat<double, NU, NU>::Identity();
  Mat<double, NX, NX> Qf = Mat<double, NX, NX>::Identity();
  double state_step = 1e-3;    // central-difference step for x (times max(1, |x_i|)); 1e-3 keeps
  double control_step = 1e-3;  // float models accurate to ~1e-4 relative ... and for u
  // In float the differences also carry rounding noise of about eps |step(x)| / h: with positions
  // of ~10 m and h = 1e-3 that is ~1e-3 on Jacobian entries, and the gains move by 1e-3 to 1e-2
  // relative under one-ulp changes of the model's results (tests/racing/test_racing_cuda.cu).
};

/// Throws std::invalid_argument (naming `who`) unless R is positive definite, Q and Qf are
/// symmetric and the finite-difference steps are positive.
template <int NX, int NU>
void validate_lqr_weights(const LqrWeights<NX, NU>& w, const std::string& who) {
  // small_linalg's Cholesky (not Eigen::LLT, whose internals nvcc rejects in __host__ __device__ code).
  Mat<double, NU, NU> L = Mat<double, NU, NU>::Zero();
  if (!linalg::all_finite(w.R) || !linalg::cholesky<double, NU>(w.R, L))
    throw std::invalid_argument(who + ": R must be positive definite");
  if ((w.Q - w.Q.transpose()).cwiseAbs().maxCoeff() > 1e-12 || (w.Qf - w.Qf.transpose()).cwiseAbs().maxCoeff() > 1e-12)
    throw std::invalid_argument(who + ": Q and Qf must be symmetric");
  if (!(w.state_step > 0 && w.control_step > 0))
    throw std::invalid_argument(who + ": finite-difference steps must be > 0, got " + std::to_string(w.state_step) + ", " +
                                std::to_string(w.control_step));
}

/// Column j of the central-difference Jacobians of model.step at (x, u), in double (j < NX: column
/// j of A, NX <= j < NX + NU: column j - NX of B). Column j of A is
/// (step(x + h e_j, u) - step(x - h e_j, u)) / (x_j + h - (x_j - h)) with h = state_step max(1, |x_j|)
/// (the denominator is the difference actually represented in M's scalar), B likewise with
/// control_step. The model is evaluated in its own scalar. Each column is independent of the others
/// (the GPU update computes them in parallel threads).
template <class M>
CCMKIT_HD void finite_difference_column(const M& model, const typename M::State& x, const typename M::Control& u,
                                        double state_step, double control_step, int j, Mat<double, M::kNX, M::kNX>& A,
                                        Mat<double, M::kNX, M::kNU>& B) {
  using S = typename M::Scalar;
  using State = typename M::State;
  using Control = typename M::Control;
  if (j < M::kNX) {
    const double a = double(x(j)) >= 0.0 ? double(x(j)) : -double(x(j));
    const double h = state_step * (a > 1.0 ? a : 1.0);
    State xp = x, xm = x;
    xp(j) += S(h);
    xm(j) -= S(h);
    A.col(j) = (model.step(xp, u) - model.step(xm, u)).template cast<double>() / (double(xp(j)) - double(xm(j)));
    return;
  }
  const int k = j - M::kNX;
  const double a = double(u(k)) >= 0.0 ? double(u(k)) : -double(u(k));
  const double h = control_step * (a > 1.0 ? a : 1.0);
  Control up = u, um = u;
  up(k) += S(h);
  um(k) -= S(h);
  B.col(k) = (model.step(x, up) - model.step(x, um)).template cast<double>() / (double(up(k)) - double(um(k)));
}

/// Central-difference Jacobians of model.step at (x, u), in double: every column of
/// finite_difference_column. The one linearisation of the CPU and GPU providers (CCMKIT_HD).
template <class M>
CCMKIT_HD void finite_difference_jacobians(const M& model, const typename M::State& x, const typename M::Control& u,
                                           double state_step, double control_step, Mat<double, M::kNX, M::kNX>& A,
                                           Mat<double, M::kNX, M::kNU>& B) {
  for (int j = 0; j < M::kNX + M::kNU; ++j) finite_difference_column(model, x, u, state_step, control_step, j, A, B);
}

/// The model ilqg::tracking_gain_recursion sees (a small CCMKIT_HD adapter): the step of M and its
/// central-difference jacobians(); Scalar is double (the Jacobians and the Riccati recursion run in
/// double) while State and Control stay M's, so the recursion reads the nominal trajectory as the
/// controllers hold it, without a converted copy. Non-owning: `model` must outlive the adapter.
template <class M>
struct FiniteDifferenceModel {
  using Scalar = double;
  static constexpr int kNX = M::kNX;
  static constexpr int kNU = M::kNU;
  using State = typename M::State;
  using Control = typename M::Control;
  const M* model = nullptr;
  double state_step = 1e-3, control_step = 1e-3;

  CCMKIT_HD State step(const State& x, const Control& u) const { return model->step(x, u); }
  CCMKIT_HD StepJacobians<FiniteDifferenceModel> jacobians(const State& x, const Control& u) const {
    StepJacobians<FiniteDifferenceModel> J;
    finite_difference_jacobians(*model, x, u, state_step, control_step, J.A, J.B);
    return J;
  }
};

/// The Jacobians of one nominal point (phase 1's output).
template <int NX, int NU>
struct LqrJacobians {
  Mat<double, NX, NX> A;
  Mat<double, NX, NU> B;
};

/// The model ilqg::tracking_gain_recursion sees in phase 2: the Jacobians precomputed by phase 1
/// along the nominal trajectory xs. tracking_gain_recursion asks for jacobians(xs[t], us[t]) with
/// the very element xs[t], so its index is &x - xs (an x outside xs gives NaN Jacobians, which the
/// recursion reports as a breakdown). step() is never called by the recursion.
template <class M>
struct PrecomputedJacobianModel {
  using Scalar = double;
  static constexpr int kNX = M::kNX;
  static constexpr int kNU = M::kNU;
  using State = typename M::State;
  using Control = typename M::Control;
  const M* model = nullptr;
  const State* xs = nullptr;
  const LqrJacobians<kNX, kNU>* jacobians_of = nullptr;
  int horizon = 0;

  CCMKIT_HD State step(const State& x, const Control& u) const { return model->step(x, u); }
  CCMKIT_HD StepJacobians<PrecomputedJacobianModel> jacobians(const State& x, const Control& /*u*/) const {
    const long t = static_cast<long>(&x - xs);
    StepJacobians<PrecomputedJacobianModel> J;
    if (t < 0 || t >= horizon) {
      J.A.setConstant(NAN);
      J.B.setConstant(NAN);
      return J;
    }
    J.A = jacobians_of[t].A;
    J.B = jacobians_of[t].B;
    return J;
  }
};

/// Phase 0 of the update: the nominal trajectory xs (T + 1 states), us (T controls) and the
/// weights are finite and T >= 1.
template <class M>
CCMKIT_HD bool lqr_inputs_finite(const LqrWeights<M::kNX, M::kNU>& w, const typename M::State* xs, const typename M::Control* us,
                                 int T) {
  if (T <= 0) return false;
  for (int t = 0; t <= T; ++t)
    if (!linalg::all_finite(xs[t])) return false;
  for (int t = 0; t < T; ++t)
    if (!linalg::all_finite(us[t])) return false;
  return linalg::all_finite(w.Q) && linalg::all_finite(w.R) && linalg::all_finite(w.Qf);
}

/// Phase 1, parallel over the horizon: item i < T (NX + NU) of the linearisation, column
/// i % (NX + NU) of the Jacobians at nominal point t = i / (NX + NU), into J[t]. The items are
/// independent (one GPU thread each); every item must be done before phase 2.
template <class M>
CCMKIT_HD void lqr_linearise_item(const M& model, const LqrWeights<M::kNX, M::kNU>& w, const typename M::State* xs,
                                  const typename M::Control* us, int i, LqrJacobians<M::kNX, M::kNU>* J) {
  constexpr int kCols = M::kNX + M::kNU;
  const int t = i / kCols;
  finite_difference_column(model, xs[t], us[t], w.state_step, w.control_step, i % kCols, J[t].A, J[t].B);
}

/// Phase 2, sequential in time: the Riccati recursion (ilqg::tracking_gain_recursion, the project's
/// one backward pass) over the Jacobians J[0..T-1], K_work (T double matrices) as scratch, the gains
/// cast to M's scalar into gains[0..T-1]. Returns false with all T gains zero when the recursion
/// breaks down (non-finite Jacobians, Quu not positive definite) or a gain is beyond M's range.
template <class M>
CCMKIT_HD bool lqr_gains_from_jacobians(const M& model, const LqrWeights<M::kNX, M::kNU>& w, const typename M::State* xs,
                                        const typename M::Control* us, int T, const LqrJacobians<M::kNX, M::kNU>* J,
                                        Mat<double, M::kNU, M::kNX>* K_work, Mat<typename M::Scalar, M::kNU, M::kNX>* gains) {
  using Gain = Mat<typename M::Scalar, M::kNU, M::kNX>;
  for (int t = 0; t < T; ++t) gains[t] = Gain::Zero();
  const PrecomputedJacobianModel<M> pre{&model, xs, J, T};
  if (!ilqg::tracking_gain_recursion(pre, xs, us, T, w.Q, w.R, w.Qf, K_work)) return false;
  for (int t = 0; t < T; ++t) {
    const Gain K = K_work[t].template cast<typename M::Scalar>();
    if (!linalg::all_finite(K)) {  // a finite double gain beyond M's scalar range
      for (int i = 0; i < T; ++i) gains[i] = Gain::Zero();
      return false;
    }
    gains[t] = K;
  }
  return true;
}

/// The provider update shared by the CPU and GPU providers (CCMKIT_HD, no allocation): the LQR
/// tracking gains along the nominal trajectory xs (T + 1 states), us (T controls) into gains[0..T-1]
/// (M's scalar): phases 0, 1 (every item, in order) and 2 in one thread, with J_work (T Jacobian
/// pairs) and K_work (T double matrices) as scratch. Returns false with all T gains zero when the
/// trajectory or the weights are not finite or the recursion breaks down: the provider then runs
/// this pass without feedback. The GPU provider's parallel update runs the same phases, phase 1 in
/// T (NX + NU) threads (gpu_lqr_feedback.cuh).
template <class M>
CCMKIT_HD bool lqr_tracking_gains(const M& model, const LqrWeights<M::kNX, M::kNU>& w, const typename M::State* xs,
                                  const typename M::Control* us, int T, LqrJacobians<M::kNX, M::kNU>* J_work,
                                  Mat<double, M::kNU, M::kNX>* K_work, Mat<typename M::Scalar, M::kNU, M::kNX>* gains) {
  using Gain = Mat<typename M::Scalar, M::kNU, M::kNX>;
  if (!lqr_inputs_finite<M>(w, xs, us, T)) {
    for (int t = 0; t < T; ++t) gains[t] = Gain::Zero();
    return false;
  }
  for (int i = 0; i < T * (M::kNX + M::kNU); ++i) lqr_linearise_item(model, w, xs, us, i, J_work);
  return lqr_gains_from_jacobians(model, w, xs, us, T, J_work, K_work, gains);
}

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
  using Weights = LqrWeights<NX, NU>;

  LqrTrackingProvider() = default;
  /// Throws std::invalid_argument unless R is positive definite and Q, Qf are symmetric.
  LqrTrackingProvider(const M& model, const Weights& w, int heading_index = 2)
      : model_(model), w_(w), heading_index_(heading_index), valid_(true) {
    validate_lqr_weights(w, "LqrTrackingProvider");
  }

  /// xs: T+1 nominal states, us: T nominal controls. A nominal trajectory that is not finite
  /// (a diverged model rollout), or a breakdown of the recursion (non-finite Jacobians: finite
  /// differences across a model singularity), gives zero gains for this pass instead of an exception.
  void update(const State* xs, const Control* us, int T) {
    gains_.assign(static_cast<std::size_t>(T > 0 ? T : 0), Gain::Zero());
    if (!valid_ || T <= 0) return;
    work_.resize(static_cast<std::size_t>(T));
    jac_.resize(static_cast<std::size_t>(T));
    lqr_tracking_gains(model_, w_, xs, us, T, jac_.data(), work_.data(), gains_.data());
  }

  GainScheduleView<S, NX, NU> feedback() const {
    GainScheduleView<S, NX, NU> v;
    v.gains = gains_.empty() ? nullptr : gains_.data();
    v.horizon = static_cast<int>(gains_.size());
    v.heading_index = heading_index_;
    return v;
  }
  const std::vector<Gain>& gains() const { return gains_; }
  const M& model() const { return model_; }
  const Weights& weights() const { return w_; }
  int heading_index() const { return heading_index_; }

  /// Central-difference Jacobians of model.step at (x, u), in double (finite_difference_jacobians).
  void linearise(const State& x, const Control& u, Mat<double, NX, NX>& A, Mat<double, NX, NU>& B) const {
    finite_difference_jacobians(model_, x, u, w_.state_step, w_.control_step, A, B);
  }

 private:
  M model_{};
  Weights w_{};
  int heading_index_ = 2;
  bool valid_ = false;
  std::vector<Gain> gains_;
  std::vector<Mat<double, NU, NX>> work_;
  std::vector<LqrJacobians<NX, NU>> jac_;
};

}  // namespace ccmkit::racing
