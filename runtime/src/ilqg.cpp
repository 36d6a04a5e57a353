#include "ccmkit/runtime/ilqg.hpp"

#include <limits>
#include <stdexcept>

#include "ccmkit/ilqg/tracking_gains.hpp"
#include "ccmkit/systems/builtin_systems.hpp"
#include "ccmkit/systems/discrete_model.hpp"
#include "typed.hpp"

namespace ccmkit::runtime {
namespace {

void check_dt(double dt, const char* where) {
  if (!(dt > 0) || !std::isfinite(dt))
    throw std::invalid_argument(std::string(where) + ": dt = " + std::to_string(dt) + ", expected a finite value > 0");
}

template <class Vec>
std::vector<Vec> to_fixed(const std::vector<Eigen::VectorXd>& v, int n, const std::string& what) {
  std::vector<Vec> out(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    detail::require_vector(v[i], n, what + "[" + std::to_string(i) + "]");
    out[i] = v[i];
  }
  return out;
}

template <class Integ, class Sys>
IlqgSolution solve_typed(const Sys& sys, const Eigen::VectorXd& x0, const std::vector<Eigen::VectorXd>& us_init,
                         const IlqgProblem& p) {
  constexpr int NX = Sys::kNX, NU = Sys::kNU;
  using Model = DiscretizedSystem<Sys, Integ>;
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  detail::require_vector(x0, NX, "ilqg_solve: x0");
  if (us_init.empty()) throw std::invalid_argument("ilqg_solve: us_init is empty, expected horizon >= 1 controls");
  std::vector<Control> us = to_fixed<Control>(us_init, NU, "ilqg_solve: us_init");
  std::vector<State> x_ref = to_fixed<State>(p.x_ref, NX, "ilqg_solve: x_ref");
  std::vector<Control> u_ref = to_fixed<Control>(p.u_ref, NU, "ilqg_solve: u_ref");
  if (x_ref.empty()) x_ref.push_back(State::Zero());
  if (u_ref.empty()) u_ref.push_back(Control::Zero());
  const Eigen::MatrixXd Q = detail::weight_or(p.Q, Eigen::MatrixXd::Identity(NX, NX), false, "ilqg_solve: Q");
  const Eigen::MatrixXd R = detail::weight_or(p.R, Eigen::MatrixXd::Identity(NU, NU), true, "ilqg_solve: R");
  const Eigen::MatrixXd Qf = detail::weight_or(p.Qf, Q, false, "ilqg_solve: Qf");
  ilqg::QuadraticTrackingCost<double, NX, NU> cost(Q, R, Qf, x_ref, u_ref);
  const Model model{sys, p.dt};
  const int T = static_cast<int>(us.size());
  ilqg::IlqgSettings settings = p.settings;
  Control lower = sys.control_lower(), upper = sys.control_upper();
  if (!p.control_limits || !lower.allFinite() || !upper.allFinite()) {
    // An unbounded box is solved without limits (the solver wants finite bounds).
    settings.limits = ilqg::ControlLimits::kNone;
    lower = Control::Constant(-std::numeric_limits<double>::max());
    upper = Control::Constant(std::numeric_limits<double>::max());
  }
  ilqg::IlqgSolver<Model, decltype(cost)> solver(model, cost, T, lower, upper, settings);
  std::vector<State> xs_init(static_cast<std::size_t>(T) + 1, State(x0));
  const auto r = solver.solve(xs_init, us);
  IlqgSolution out;
  for (const auto& x : r.xs) out.xs.emplace_back(x);
  for (const auto& u : r.us) out.us.emplace_back(u);
  for (const auto& K : r.K) out.K.emplace_back(K);
  out.cost = r.cost;
  out.cost_history = r.cost_history;
  out.iterations = r.iterations;
  out.stop_reason = ilqg::to_string(r.stop_reason);
  out.converged = r.converged();
  return out;
}

template <class Integ, class Sys>
std::vector<Eigen::MatrixXd> gains_typed(const Sys& sys, const std::vector<Eigen::VectorXd>& xs,
                                         const std::vector<Eigen::VectorXd>& us, const Eigen::MatrixXd& Qd,
                                         const Eigen::MatrixXd& Rd, const Eigen::MatrixXd& Qfd, double dt) {
  constexpr int NX = Sys::kNX, NU = Sys::kNU;
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  const auto x = to_fixed<State>(xs, NX, "tracking_gains: xs");
  const auto u = to_fixed<Control>(us, NU, "tracking_gains: us");
  const Mat<double, NX, NX> Q = detail::weight_or(Qd, Eigen::MatrixXd::Identity(NX, NX), false, "tracking_gains: Q");
  const Mat<double, NU, NU> R = detail::weight_or(Rd, Eigen::MatrixXd::Identity(NU, NU), true, "tracking_gains: R");
  const Mat<double, NX, NX> Qf = detail::weight_or(Qfd, Eigen::MatrixXd(Q), false, "tracking_gains: Qf");
  const auto g = ilqg::compute_tracking_gains(DiscretizedSystem<Sys, Integ>{sys, dt}, x, u, Q, R, Qf);
  std::vector<Eigen::MatrixXd> out;
  for (const auto& K : g.K) out.emplace_back(K);
  return out;
}

}  // namespace

IlqgSolution ilqg_solve(const System& system, const Eigen::VectorXd& x0, const std::vector<Eigen::VectorXd>& us_init,
                        const IlqgProblem& problem) {
  check_dt(problem.dt, "ilqg_solve");
  return visit_builtin_system(system.name(), [&](auto sys) {
    if (problem.integrator == Integrator::Rk4) return solve_typed<RungeKutta4>(sys, x0, us_init, problem);
    return solve_typed<ForwardEuler>(sys, x0, us_init, problem);
  });
}

std::vector<Eigen::MatrixXd> tracking_gains(const System& system, const std::vector<Eigen::VectorXd>& xs,
                                            const std::vector<Eigen::VectorXd>& us, const Eigen::MatrixXd& Q,
                                            const Eigen::MatrixXd& R, const Eigen::MatrixXd& Qf, double dt,
                                            Integrator integrator) {
  check_dt(dt, "tracking_gains");
  return visit_builtin_system(system.name(), [&](auto sys) {
    if (integrator == Integrator::Rk4) return gains_typed<RungeKutta4>(sys, xs, us, Q, R, Qf, dt);
    return gains_typed<ForwardEuler>(sys, xs, us, Q, R, Qf, dt);
  });
}

}  // namespace ccmkit::runtime
