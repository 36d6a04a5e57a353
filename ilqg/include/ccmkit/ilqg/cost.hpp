#pragma once
// Costs for iLQG.
//
// Convention: the total cost of a trajectory is the SUM (not the mean) over t = 0..T-1 of the
// running cost l_t(x_t, u_t) plus the terminal cost l_f(x_T). Quadratic costs carry the factor 1/2,
// l = 1/2 e^T Q e + 1/2 v^T R v, so their gradients are Q e and R v.
//
// A cost exposes value and second-order derivatives; iLQG needs the derivatives, everything that
// only evaluates (line searches, reports) uses the values.

#include <concepts>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Cholesky>

#include "ccmkit/ilqg/validation.hpp"
#include "ccmkit/systems/config.hpp"

namespace ccmkit::ilqg {

template <class S, int NX, int NU>
struct RunningCostDerivatives {
  S l = S(0);
  Vec<S, NX> lx = Vec<S, NX>::Zero();
  Vec<S, NU> lu = Vec<S, NU>::Zero();
  Mat<S, NX, NX> lxx = Mat<S, NX, NX>::Zero();
  Mat<S, NU, NU> luu = Mat<S, NU, NU>::Zero();
  Mat<S, NU, NX> lux = Mat<S, NU, NX>::Zero();
};

template <class S, int NX>
struct TerminalCostDerivatives {
  S l = S(0);
  Vec<S, NX> lx = Vec<S, NX>::Zero();
  Mat<S, NX, NX> lxx = Mat<S, NX, NX>::Zero();
};

/// A cost over a horizon: running(t, x, u), terminal(x) and their derivatives.
template <class C, class Model>
concept TrajectoryCost = requires(const C& c, int t, const typename Model::State& x, const typename Model::Control& u) {
  { c.running(t, x, u) } -> std::convertible_to<typename Model::Scalar>;
  { c.terminal(x) } -> std::convertible_to<typename Model::Scalar>;
  { c.running_derivatives(t, x, u) }
      -> std::convertible_to<RunningCostDerivatives<typename Model::Scalar, Model::kNX, Model::kNU>>;
  { c.terminal_derivatives(x) } -> std::convertible_to<TerminalCostDerivatives<typename Model::Scalar, Model::kNX>>;
};

/// Quadratic tracking of a reference (x_ref, u_ref):
///   l_t = 1/2 (x - x_ref_t)^T Q (x - x_ref_t) + 1/2 (u - u_ref_t)^T R (u - u_ref_t),
///   l_f = 1/2 (x - x_ref_T)^T Qf (x - x_ref_T).
/// Q, Qf symmetric positive semidefinite, R symmetric positive definite. A reference with one state
/// (and one control) is held constant over the horizon (regulation).
template <class S, int NX, int NU>
class QuadraticTrackingCost {
 public:
  using State = Vec<S, NX>;
  using Control = Vec<S, NU>;

  QuadraticTrackingCost(Mat<S, NX, NX> Q, Mat<S, NU, NU> R, Mat<S, NX, NX> Qf, std::vector<State> x_ref,
                        std::vector<Control> u_ref)
      : Q_(std::move(Q)), R_(std::move(R)), Qf_(std::move(Qf)), x_ref_(std::move(x_ref)), u_ref_(std::move(u_ref)) {
    require_symmetric_psd(Q_, "QuadraticTrackingCost: Q");
    require_symmetric_psd(Qf_, "QuadraticTrackingCost: Qf");
    require_symmetric_pd(R_, "QuadraticTrackingCost: R");
    if (x_ref_.empty()) throw std::invalid_argument("QuadraticTrackingCost: x_ref is empty; expected >= 1 state");
    if (u_ref_.empty()) throw std::invalid_argument("QuadraticTrackingCost: u_ref is empty; expected >= 1 control");
    for (std::size_t i = 0; i < x_ref_.size(); ++i) require_finite(x_ref_[i], "QuadraticTrackingCost: x_ref", i);
    for (std::size_t i = 0; i < u_ref_.size(); ++i) require_finite(u_ref_[i], "QuadraticTrackingCost: u_ref", i);
  }

  const State& x_ref(int t) const { return x_ref_[clamp_index(t, x_ref_.size())]; }
  const Control& u_ref(int t) const { return u_ref_[clamp_index(t, u_ref_.size())]; }
  const Mat<S, NX, NX>& Q() const { return Q_; }
  const Mat<S, NU, NU>& R() const { return R_; }
  const Mat<S, NX, NX>& Qf() const { return Qf_; }
  /// Index of the terminal reference state (the last one given).
  int reference_length() const { return static_cast<int>(x_ref_.size()); }

  S running(int t, const State& x, const Control& u) const {
    const State e = x - x_ref(t);
    const Control v = u - u_ref(t);
    return S(0.5) * e.dot(Q_ * e) + S(0.5) * v.dot(R_ * v);
  }
  S terminal(const State& x) const {
    const State e = x - x_ref_.back();
    return S(0.5) * e.dot(Qf_ * e);
  }
  RunningCostDerivatives<S, NX, NU> running_derivatives(int t, const State& x, const Control& u) const {
    RunningCostDerivatives<S, NX, NU> d;
    const State e = x - x_ref(t);
    const Control v = u - u_ref(t);
    d.lx = Q_ * e;
    d.lu = R_ * v;
    d.l = S(0.5) * e.dot(d.lx) + S(0.5) * v.dot(d.lu);
    d.lxx = Q_;
    d.luu = R_;
    return d;  // lux = 0
  }
  TerminalCostDerivatives<S, NX> terminal_derivatives(const State& x) const {
    TerminalCostDerivatives<S, NX> d;
    const State e = x - x_ref_.back();
    d.lx = Qf_ * e;
    d.l = S(0.5) * e.dot(d.lx);
    d.lxx = Qf_;
    return d;
  }

 private:
  static std::size_t clamp_index(int t, std::size_t n) {
    if (t < 0) return 0;
    return static_cast<std::size_t>(t) < n ? static_cast<std::size_t>(t) : n - 1;
  }
  Mat<S, NX, NX> Q_;
  Mat<S, NU, NU> R_;
  Mat<S, NX, NX> Qf_;
  std::vector<State> x_ref_;
  std::vector<Control> u_ref_;
};

}  // namespace ccmkit::ilqg
