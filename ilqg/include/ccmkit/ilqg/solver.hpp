#pragma once
// Iterative LQG (iLQG / DDP with a Gauss-Newton dynamics expansion), in the spirit of Crocoddyl's
// solver/model/data split: the problem (a DiscreteModel, a TrajectoryCost, the initial state and the
// horizon) is fixed at construction, `solve(xs_init, us_init, maxiter)` runs the iterations on
// preallocated data, and the result carries the trajectory, the time-varying gains, the cost history
// and why it stopped.
//
// One iteration: linearise along (xs, us), backward pass (Levenberg-Marquardt regularised Quu),
// forward pass with a backtracking line search on u_t = u_t + alpha k_t + K_t (x_new_t - x_t).
// Costs are summed over the horizon (see cost.hpp).

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "ccmkit/ilqg/backward_pass.hpp"
#include "ccmkit/ilqg/cost.hpp"
#include "ccmkit/ilqg/validation.hpp"

namespace ccmkit::ilqg {

/// Solver settings; defaults suit problems scaled to O(1) costs.
struct IlqgSettings {
  int max_iterations = 100;            // used when solve() is called without maxiter
  double tolerance = 1e-9;             // stop when the expected decrease < tolerance * (1 + |J|)
  double regularization_init = 1e-6;   // initial mu added to Quu (0 = no regularisation)
  double regularization_min = 1e-9;    // mu below this is set to 0
  double regularization_max = 1e10;    // give up (kRegularizationLimit) above this
  double regularization_factor = 10.;  // mu <- mu * factor on failure, mu / factor on success
  double line_search_min_step = 1e-4;  // smallest alpha tried (halving from 1)
  double armijo = 1e-4;                // accept when actual decrease >= armijo * expected decrease
  ControlLimits limits = ControlLimits::kBoxQp;
};

enum class StopReason {
  kConverged,            // expected decrease below tolerance
  kMaxIterations,        // iteration budget used up
  kRegularizationLimit,  // Quu could not be made positive definite within regularization_max
  kLineSearchFailed,     // no step decreased the cost even with maximal regularisation
};

inline const char* to_string(StopReason r) {
  switch (r) {
    case StopReason::kConverged: return "converged";
    case StopReason::kMaxIterations: return "max_iterations";
    case StopReason::kRegularizationLimit: return "regularization_limit";
    case StopReason::kLineSearchFailed: return "line_search_failed";
  }
  return "unknown";
}

template <DiscreteModel Model>
struct IlqgResult {
  using S = typename Model::Scalar;
  std::vector<typename Model::State> xs;         // T + 1 states
  std::vector<typename Model::Control> us;       // T controls
  std::vector<Mat<S, Model::kNU, Model::kNX>> K; // T gains at the final trajectory: du = K dx
  std::vector<Vec<S, Model::kNU>> k;             // last feedforward update (zero at convergence)
  S cost = S(0);
  std::vector<S> cost_history;  // cost of the initial rollout, then after each accepted iteration
  int iterations = 0;           // iterations that ran a forward pass
  int regularization_increases = 0;
  S regularization = S(0);      // mu at exit
  StopReason stop_reason = StopReason::kMaxIterations;
  bool converged() const { return stop_reason == StopReason::kConverged; }
};

template <DiscreteModel Model, class Cost>
  requires TrajectoryCost<Cost, Model>
class IlqgSolver {
 public:
  using S = typename Model::Scalar;
  using State = typename Model::State;
  using Control = typename Model::Control;
  static constexpr int NX = Model::kNX;
  static constexpr int NU = Model::kNU;

  /// `lower`/`upper`: control limits (used unless settings.limits == kNone).
  IlqgSolver(Model model, Cost cost, int horizon, Control lower, Control upper, IlqgSettings settings = {})
      : model_(std::move(model)), cost_(std::move(cost)), horizon_(horizon), lower_(lower), upper_(upper),
        settings_(settings) {
    if (horizon < 1) throw std::invalid_argument("IlqgSolver: horizon = " + std::to_string(horizon) + "; expected >= 1");
    require_finite(lower_, "IlqgSolver: control lower bound", 0);
    require_finite(upper_, "IlqgSolver: control upper bound", 0);
    for (int i = 0; i < NU; ++i)
      if (!(lower_(i) <= upper_(i)))
        throw std::invalid_argument("IlqgSolver: control bound " + std::to_string(i) + " has lower " +
                                    std::to_string(lower_(i)) + " > upper " + std::to_string(upper_(i)));
    check_settings(settings_);
    ws_.resize(horizon);
  }

  /// Without control limits.
  IlqgSolver(Model model, Cost cost, int horizon, IlqgSettings settings = {})
      : IlqgSolver(std::move(model), std::move(cost), horizon,
                   Control::Constant(-std::numeric_limits<S>::max()), Control::Constant(std::numeric_limits<S>::max()),
                   with_limits(settings, ControlLimits::kNone)) {}

  int horizon() const { return horizon_; }
  const IlqgSettings& settings() const { return settings_; }
  const Model& model() const { return model_; }
  const Cost& cost() const { return cost_; }

  /// Total cost of the rollout of `us` from `x0`; fills `xs` (T + 1 states).
  S rollout(const State& x0, const std::vector<Control>& us, std::vector<State>& xs) const {
    xs.resize(us.size() + 1);
    xs[0] = x0;
    S J = S(0);
    for (std::size_t t = 0; t < us.size(); ++t) {
      J += cost_.running(static_cast<int>(t), xs[t], us[t]);
      xs[t + 1] = model_.step(xs[t], us[t]);
    }
    return J + cost_.terminal(xs.back());
  }

  /// Solve from xs_init[0] with initial controls us_init; xs_init (T + 1 states) supplies the initial
  /// state and is otherwise only checked (the initial trajectory is the rollout of us_init, which
  /// keeps it dynamically feasible). maxiter < 0 uses settings().max_iterations.
  IlqgResult<Model> solve(const std::vector<State>& xs_init, const std::vector<Control>& us_init, int maxiter = -1) {
    check_trajectory(xs_init, us_init);
    if (maxiter < 0) maxiter = settings_.max_iterations;
    IlqgResult<Model> r;
    r.us = us_init;
    if (settings_.limits != ControlLimits::kNone)
      for (auto& u : r.us) u = u.cwiseMax(lower_).cwiseMin(upper_);
    S J = rollout(xs_init[0], r.us, r.xs);
    if (!std::isfinite(static_cast<double>(J)))
      throw std::invalid_argument("IlqgSolver::solve: the initial rollout has non-finite cost " + std::to_string(J) +
                                  "; expected a finite initial trajectory");
    r.cost_history.push_back(J);
    S mu = S(settings_.regularization_init);
    std::vector<State> xs_new(static_cast<std::size_t>(horizon_) + 1);
    std::vector<Control> us_new(static_cast<std::size_t>(horizon_));
    r.stop_reason = StopReason::kMaxIterations;

    bool need_linearization = true;
    for (;;) {
      if (need_linearization) linearize(r.xs, r.us);
      // Backward pass, raising mu until every Quu + mu I is positive definite.
      while (!riccati_backward_pass(ws_, mu, settings_.limits, r.us, lower_, upper_)) {
        mu = increase(mu);
        ++r.regularization_increases;
        if (mu > S(settings_.regularization_max)) {
          r.stop_reason = StopReason::kRegularizationLimit;
          finish(r, J, mu);
          return r;
        }
      }
      const S expected = -(ws_.dV1 + ws_.dV2);
      if (expected < S(settings_.tolerance) * (S(1) + std::abs(J))) {
        // After failed line searches mu is large and the expected decrease small for that reason
        // alone: that is a stall, not convergence.
        r.stop_reason = need_linearization ? StopReason::kConverged : StopReason::kLineSearchFailed;
        finish(r, J, mu);
        return r;
      }
      if (r.iterations >= maxiter) {
        finish(r, J, mu);
        return r;
      }
      ++r.iterations;

      bool accepted = false;
      S J_new = J;
      for (S alpha = S(1); alpha >= S(settings_.line_search_min_step); alpha *= S(0.5)) {
        J_new = forward_pass(r, alpha, xs_new, us_new);
        const S expected_alpha = -(alpha * ws_.dV1 + alpha * alpha * ws_.dV2);
        if (std::isfinite(static_cast<double>(J_new)) && J_new < J &&
            (J - J_new) >= S(settings_.armijo) * expected_alpha) {
          accepted = true;
          break;
        }
      }
      if (accepted) {
        r.xs.swap(xs_new);
        r.us.swap(us_new);
        J = J_new;
        r.cost_history.push_back(J);
        mu = decrease(mu);
        need_linearization = true;
      } else {
        // No decrease: trust the local model less and retry from the same trajectory.
        mu = increase(mu);
        ++r.regularization_increases;
        need_linearization = false;
        if (mu > S(settings_.regularization_max)) {
          r.stop_reason = StopReason::kLineSearchFailed;
          finish(r, J, mu);
          return r;
        }
      }
    }
  }

 private:
  static IlqgSettings with_limits(IlqgSettings s, ControlLimits l) {
    s.limits = l;
    return s;
  }
  static void check_settings(const IlqgSettings& s) {
    const auto bad = [](const std::string& name, double v, const char* expected) {
      std::ostringstream os;
      os << "IlqgSettings: " << name << " = " << v << "; expected " << expected;
      throw std::invalid_argument(os.str());
    };
    if (s.max_iterations < 0) bad("max_iterations", s.max_iterations, ">= 0");
    if (!(s.tolerance >= 0)) bad("tolerance", s.tolerance, ">= 0");
    if (!(s.regularization_init >= 0)) bad("regularization_init", s.regularization_init, ">= 0");
    if (!(s.regularization_factor > 1)) bad("regularization_factor", s.regularization_factor, "> 1");
    if (!(s.regularization_max > 0)) bad("regularization_max", s.regularization_max, "> 0");
    if (!(s.line_search_min_step > 0 && s.line_search_min_step <= 1))
      bad("line_search_min_step", s.line_search_min_step, "in (0, 1]");
    if (!(s.armijo >= 0 && s.armijo < 1)) bad("armijo", s.armijo, "in [0, 1)");
  }
  void check_trajectory(const std::vector<State>& xs, const std::vector<Control>& us) const {
    if (us.size() != static_cast<std::size_t>(horizon_))
      throw std::invalid_argument("IlqgSolver::solve: us_init has " + std::to_string(us.size()) +
                                  " controls; expected the horizon, " + std::to_string(horizon_));
    if (xs.size() != us.size() + 1)
      throw std::invalid_argument("IlqgSolver::solve: xs_init has " + std::to_string(xs.size()) +
                                  " states; expected horizon + 1 = " + std::to_string(us.size() + 1));
    for (std::size_t t = 0; t < xs.size(); ++t) require_finite(xs[t], "IlqgSolver::solve: xs_init", t);
    for (std::size_t t = 0; t < us.size(); ++t) require_finite(us[t], "IlqgSolver::solve: us_init", t);
  }
  S increase(S mu) const {
    return std::max(S(settings_.regularization_min), mu) * S(settings_.regularization_factor);
  }
  S decrease(S mu) const {
    mu /= S(settings_.regularization_factor);
    return mu < S(settings_.regularization_min) ? S(0) : mu;
  }
  void linearize(const std::vector<State>& xs, const std::vector<Control>& us) {
    for (std::size_t t = 0; t < us.size(); ++t) {
      ws_.jacobians[t] = model_.jacobians(xs[t], us[t]);
      ws_.running[t] = cost_.running_derivatives(static_cast<int>(t), xs[t], us[t]);
    }
    ws_.terminal = cost_.terminal_derivatives(xs.back());
  }
  S forward_pass(const IlqgResult<Model>& r, S alpha, std::vector<State>& xs, std::vector<Control>& us) const {
    xs[0] = r.xs[0];
    S J = S(0);
    for (std::size_t t = 0; t < us.size(); ++t) {
      Control u = r.us[t] + alpha * ws_.k[t] + ws_.K[t] * (xs[t] - r.xs[t]);
      if (settings_.limits != ControlLimits::kNone) u = u.cwiseMax(lower_).cwiseMin(upper_);
      us[t] = u;
      J += cost_.running(static_cast<int>(t), xs[t], u);
      xs[t + 1] = model_.step(xs[t], u);
    }
    return J + cost_.terminal(xs.back());
  }
  void finish(IlqgResult<Model>& r, S J, S mu) {
    r.cost = J;
    r.regularization = mu;
    r.K = ws_.K;
    r.k = ws_.k;
  }

  Model model_;
  Cost cost_;
  int horizon_;
  Control lower_, upper_;
  IlqgSettings settings_;
  BackwardPassWorkspace<Model> ws_;
};

}  // namespace ccmkit::ilqg
