#pragma once
// The Riccati backward pass shared by the iLQG solver and the tracking-gain computation.
//
// Local model around (x_t, u_t): dynamics dx' = A dx + B du, cost derivatives (l, lx, lu, lxx, luu,
// lux). With value-function expansion V(dx) ~ Vx^T dx + 1/2 dx^T Vxx dx:
//   Qx = lx + A^T Vx,  Qu = lu + B^T Vx,  Qxx = lxx + A^T Vxx A,
//   Quu = luu + B^T Vxx B,  Qux = lux + B^T Vxx A,
// and the control update du = k + K dx minimises Q; Levenberg-Marquardt regularisation adds mu I to
// Quu (only for computing k and K). The value update uses the regularised gains with the
// unregularised Q terms (Tassa et al. 2012, eq. 11), which keeps Vxx consistent when mu > 0.
// Expected cost change for a step scaled by alpha: alpha * dV1 + alpha^2 * dV2.

#include <vector>

#include "ccmkit/ilqg/box_qp.hpp"
#include "ccmkit/ilqg/cost.hpp"
#include "ccmkit/systems/discrete_model.hpp"

namespace ccmkit::ilqg {

/// How control limits enter iLQG.
enum class ControlLimits {
  kNone,    // ignore limits entirely
  kClamp,   // unconstrained backward pass, controls clamped in the forward pass
  kBoxQp,   // box-QP in the backward pass (clamped directions get zero gain) and clamping forward
};

template <DiscreteModel Model>
struct BackwardPassWorkspace {
  using S = typename Model::Scalar;
  static constexpr int NX = Model::kNX;
  static constexpr int NU = Model::kNU;
  std::vector<StepJacobians<Model>> jacobians;                    // T
  std::vector<RunningCostDerivatives<S, NX, NU>> running;         // T
  TerminalCostDerivatives<S, NX> terminal;
  std::vector<Vec<S, NU>> k;                                      // T feedforward updates
  std::vector<Mat<S, NU, NX>> K;                                  // T feedback gains
  S dV1 = S(0), dV2 = S(0);

  void resize(int horizon) {
    const auto n = static_cast<std::size_t>(horizon);
    jacobians.resize(n);
    running.resize(n);
    k.resize(n);
    K.resize(n);
  }
};

/// Runs the backward pass over the horizon stored in `ws`. `us`, `lower`, `upper` are used only for
/// ControlLimits::kBoxQp (the admissible update is lower - u_t <= du <= upper - u_t). Returns false,
/// leaving `ws` partially written, when some regularised Quu is not positive definite.
template <DiscreteModel Model>
bool riccati_backward_pass(BackwardPassWorkspace<Model>& ws, typename Model::Scalar mu, ControlLimits limits,
                           const std::vector<typename Model::Control>& us, const typename Model::Control& lower,
                           const typename Model::Control& upper) {
  using S = typename Model::Scalar;
  constexpr int NX = Model::kNX;
  constexpr int NU = Model::kNU;
  using MatU = Mat<S, NU, NU>;
  Vec<S, NX> Vx = ws.terminal.lx;
  Mat<S, NX, NX> Vxx = ws.terminal.lxx;
  ws.dV1 = S(0);
  ws.dV2 = S(0);
  const int T = static_cast<int>(ws.jacobians.size());
  for (int t = T - 1; t >= 0; --t) {
    const auto& J = ws.jacobians[static_cast<std::size_t>(t)];
    const auto& l = ws.running[static_cast<std::size_t>(t)];
    const Mat<S, NX, NX> VxxA = Vxx * J.A;
    const Mat<S, NX, NU> VxxB = Vxx * J.B;
    const Vec<S, NX> Qx = l.lx + J.A.transpose() * Vx;
    const Vec<S, NU> Qu = l.lu + J.B.transpose() * Vx;
    const Mat<S, NX, NX> Qxx = l.lxx + J.A.transpose() * VxxA;
    const MatU Quu = l.luu + J.B.transpose() * VxxB;
    const Mat<S, NU, NX> Qux = l.lux + J.B.transpose() * VxxA;
    const MatU Quu_reg = MatU(S(0.5) * (Quu + Quu.transpose())) + mu * MatU::Identity();

    Vec<S, NU>& k = ws.k[static_cast<std::size_t>(t)];
    Mat<S, NU, NX>& K = ws.K[static_cast<std::size_t>(t)];
    if (limits == ControlLimits::kBoxQp) {
      const auto& u = us[static_cast<std::size_t>(t)];
      const BoxQpResult<S, NU> qp =
          solve_box_qp<S, NU>(Quu_reg, Qu, Vec<S, NU>(lower - u), Vec<S, NU>(upper - u), k);
      if (!qp.ok) return false;
      k = qp.d;
      K = -qp.free_factor.solve(Qux);
      for (int i = 0; i < NU; ++i)
        if (qp.clamped(i)) K.row(i).setZero();
    } else {
      const Eigen::LLT<MatU> llt(Quu_reg);
      if (llt.info() != Eigen::Success) return false;
      k = -llt.solve(Qu);
      K = -llt.solve(Qux);
    }
    ws.dV1 += k.dot(Qu);
    ws.dV2 += S(0.5) * k.dot(Quu * k);
    Vx = Qx + K.transpose() * (Quu * k) + K.transpose() * Qu + Qux.transpose() * k;
    Vxx = Qxx + K.transpose() * Quu * K + K.transpose() * Qux + Qux.transpose() * K;
    Vxx = S(0.5) * (Vxx + Vxx.transpose()).eval();
  }
  return true;
}

}  // namespace ccmkit::ilqg
