#pragma once
// Run-time view of a ccmkit control-affine system with a constant input matrix, as the offline
// synthesiser needs it: dynamic sizes (the NLP is assembled at run time), f(x), A(x) = df/dx, B and
// an annihilator B_perp. One implementation of each model: the adapter forwards to the fixed-size
// models of ccmkit::systems, it never re-implements them.

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "ccmkit/systems/builtin_systems.hpp"  // the registry behind system_model_by_name
#include "ccmkit/systems/system.hpp"

namespace ccmkit::offline {

struct SystemModel {
  std::string name;
  int nx = 0;
  int nu = 0;
  std::function<Eigen::VectorXd(const Eigen::VectorXd&)> f;  // drift
  std::function<Eigen::MatrixXd(const Eigen::VectorXd&)> A;  // df/dx
  Eigen::MatrixXd B;       // nx x nu, constant
  Eigen::MatrixXd B_perp;  // nx x (nx - nu), B_perp^T B = 0, orthonormal columns
  Eigen::VectorXd lower;   // the model's own state box
  Eigen::VectorXd upper;

  /// States along which B acts (row of B non-zero). A dual metric independent of these states
  /// satisfies the Killing condition (C2) by structure, since B is constant.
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

/// Names accepted by system_model_by_name: the registry of ccmkit/systems/builtin_systems.hpp.
std::vector<std::string> known_system_names();

/// The model of that name with default parameters; throws std::invalid_argument naming the
/// unknown name and listing the known ones.
SystemModel system_model_by_name(const std::string& name);

}  // namespace ccmkit::offline
