#pragma once
// Run-time view of a ccmkit control-affine system, as the offline synthesiser needs it: dynamic
// sizes (the NLP is assembled at run time), f(x), A(x) = df/dx, B (constant, or B(x)) and an
// annihilator B_perp. One implementation of each model: the adapter forwards to the fixed-size
// models of ccmkit::systems, it never re-implements them.

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "ccmkit/systems/builtin_systems.hpp"  // the registry behind system_model_by_name
#include "ccmkit/systems/cart_pendulum.hpp"
#include "ccmkit/systems/quadrotor10.hpp"
#include "ccmkit/systems/system.hpp"

namespace ccmkit::offline {

struct SystemModel {
  std::string name;
  int nx = 0;
  int nu = 0;
  std::function<Eigen::VectorXd(const Eigen::VectorXd&)> f;  // drift
  std::function<Eigen::MatrixXd(const Eigen::VectorXd&)> A;  // df/dx
  Eigen::MatrixXd B;       // nx x nu: the input matrix when constant (B_of_x empty), else B at the box centre
  Eigen::MatrixXd B_perp;  // nx x (nx - nu), B_perp^T B = 0, orthonormal columns (constant B only)
  Eigen::VectorXd lower;   // the model's own state box
  Eigen::VectorXd upper;
  // State-dependent input matrix B(x) (nx x nu); empty for a constant B. Its Jacobian is taken by
  // central differences (step 1e-6 relative), B_perp(x) from a QR factorisation of B(x).
  std::function<Eigen::MatrixXd(const Eigen::VectorXd&)> B_of_x;

  bool constant_input() const { return !B_of_x; }
  Eigen::MatrixXd input_matrix(const Eigen::VectorXd& x) const;
  /// Orthonormal annihilator of B(x): B_perp(x)^T B(x) = 0 (the constant B_perp when B is constant).
  Eigen::MatrixXd annihilator(const Eigen::VectorXd& x) const;
  /// d b_j / dx for every column j of B (nu matrices nx x nx; zeros when B is constant).
  std::vector<Eigen::MatrixXd> input_column_jacobians(const Eigen::VectorXd& x) const;

  /// States along which B acts (row of B non-zero somewhere: for B(x), at the centre). A dual
  /// metric independent of these states satisfies the Killing condition (C2) by structure when B
  /// is constant.
  std::vector<int> actuated_states() const;
};

template <ConstantInputSystem Sys>
SystemModel make_system_model(const Sys& sys) {
  using State = typename Sys::State;
  SystemModel m;
  m.name = Sys::name();
  m.nx = Sys::kNX;
  m.nu = Sys::kNU;
  m.f = [sys](const Eigen::VectorXd& x) -> Eigen::VectorXd {
    const State xs = x;
    return sys.f(xs);
  };
  m.A = [sys](const Eigen::VectorXd& x) -> Eigen::MatrixXd {
    const State xs = x;
    return sys.A(xs);
  };
  m.B = sys.B(State::Zero());
  m.B_perp = sys.B_perp();
  m.lower = sys.state_lower();
  m.upper = sys.state_upper();
  return m;
}

/// A system with a state-dependent input matrix: B_of_x forwards to the model's B(x) (B at the box
/// centre for actuated_states), B_perp is left empty (annihilator() factors B(x)).
template <StateInputSystem Sys>
SystemModel make_system_model(const Sys& sys) {
  using State = typename Sys::State;
  SystemModel m;
  m.name = Sys::name();
  m.nx = Sys::kNX;
  m.nu = Sys::kNU;
  m.f = [sys](const Eigen::VectorXd& x) -> Eigen::VectorXd {
    const State xs = x;
    return sys.f(xs);
  };
  m.A = [sys](const Eigen::VectorXd& x) -> Eigen::MatrixXd {
    const State xs = x;
    return sys.A(xs);
  };
  m.B_of_x = [sys](const Eigen::VectorXd& x) -> Eigen::MatrixXd {
    const State xs = x;
    return sys.B(xs);
  };
  m.lower = sys.state_lower();
  m.upper = sys.state_upper();
  m.B = sys.B(State(0.5 * (m.lower + m.upper)));
  return m;
}

/// Systems the offline tools know beyond the runtime registry (synthesis and certification only:
/// no run-time controllers are instantiated for them): "quadrotor10" (ccmkit/systems/quadrotor10.hpp)
/// and "cart_pendulum" (ccmkit/systems/cart_pendulum.hpp, a state-dependent B).
/// visit_offline_system(name, f) calls f(Sys{}) like visit_builtin_system, for those too.
template <class F>
auto visit_offline_system(const std::string& name, F&& f) {
  if (name == Quadrotor10<double>::name()) return f(Quadrotor10<double>{});
  if (name == CartPendulum<double>::name()) return f(CartPendulum<double>{});
  return visit_builtin_system(name, f);
}

/// Names accepted by system_model_by_name: the registry of ccmkit/systems/builtin_systems.hpp and
/// the offline-only systems above.
std::vector<std::string> known_system_names();
/// known_system_names() joined by ", " (for --help).
std::string known_system_names_joined();

/// The model of that name with default parameters; throws std::invalid_argument naming the
/// unknown name and listing the known ones.
SystemModel system_model_by_name(const std::string& name);

}  // namespace ccmkit::offline
