#pragma once
// iLQG trajectory optimisation and time-varying LQR tracking gains for the built-in systems with
// dynamic sizes (ilqg::IlqgSolver and ilqg::compute_tracking_gains on the system discretised with
// forward Euler or RK4 at dt). Cost: 1/2 (x - x_ref_t)^T Q (x - x_ref_t) + 1/2 (u - u_ref_t)^T R
// (u - u_ref_t) per step, 1/2 (x - x_ref_T)^T Qf (x - x_ref_T) at the end; a reference shorter than
// the horizon holds its last entry. Gains: du = K dx (K contains the minus sign).

#include <Eigen/Core>
#include <string>
#include <vector>

#include "ccmkit/ilqg/solver.hpp"
#include "ccmkit/runtime/system.hpp"

namespace ccmkit::runtime {

struct IlqgProblem {
  double dt = 0.02;
  Integrator integrator = Integrator::Euler;
  Eigen::MatrixXd Q, R, Qf;              // empty: identity (Q, R), Q (Qf)
  std::vector<Eigen::VectorXd> x_ref;    // empty: the zero state
  std::vector<Eigen::VectorXd> u_ref;    // empty: the zero control
  bool control_limits = true;            // box-constrained (the system's actuator box)
  ilqg::IlqgSettings settings{};
};

struct IlqgSolution {
  std::vector<Eigen::VectorXd> xs;   // T + 1 states
  std::vector<Eigen::VectorXd> us;   // T controls
  std::vector<Eigen::MatrixXd> K;    // T gains (nu x nx)
  double cost = 0;
  std::vector<double> cost_history;
  int iterations = 0;
  std::string stop_reason;
  bool converged = false;
};

/// Solves from x0 with the initial controls us_init (its length is the horizon).
IlqgSolution ilqg_solve(const System& system, const Eigen::VectorXd& x0, const std::vector<Eigen::VectorXd>& us_init,
                        const IlqgProblem& problem);

/// Tracking gains along (xs, us) (T + 1 states, T controls) for weights Q, R, Qf.
std::vector<Eigen::MatrixXd> tracking_gains(const System& system, const std::vector<Eigen::VectorXd>& xs,
                                            const std::vector<Eigen::VectorXd>& us, const Eigen::MatrixXd& Q,
                                            const Eigen::MatrixXd& R, const Eigen::MatrixXd& Qf, double dt,
                                            Integrator integrator = Integrator::Euler);

}  // namespace ccmkit::runtime
