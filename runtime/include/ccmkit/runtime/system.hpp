#pragma once
// Run-time (type-erased) view of the built-in systems: sizes, boxes and a description from the
// registry (ccmkit/systems/builtin_systems.hpp), and f(x), B(x), A(x) = df/dx and a discrete step with dynamic-size
// Eigen vectors. Every call validates its arguments (size, finiteness) and throws
// std::invalid_argument naming the bad argument. The fixed-size models of ccmkit::systems remain
// the fast path; this layer forwards to them and never re-implements a model.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

namespace ccmkit::runtime {

enum class Integrator { Euler, Rk4 };

/// "euler" or "rk4"; throws std::invalid_argument otherwise.
Integrator parse_integrator(const std::string& name);
const char* to_string(Integrator integrator);

struct SystemInfo {
  std::string name;
  int nx = 0;
  int nu = 0;
  std::string description;
  Eigen::VectorXd state_lower, state_upper;      // the model's box (where it is meant to be used)
  Eigen::VectorXd control_lower, control_upper;  // actuator limits
};

class System {
 public:
  virtual ~System() = default;
  const SystemInfo& info() const { return info_; }
  const std::string& name() const { return info_.name; }
  int nx() const { return info_.nx; }
  int nu() const { return info_.nu; }

  /// xdot = f(x) + B(x) u: drift, input matrix (nx x nu, constant for the built-in systems) and
  /// A(x) = df/dx (nx x nx).
  virtual Eigen::VectorXd f(const Eigen::VectorXd& x) const = 0;
  virtual Eigen::MatrixXd B(const Eigen::VectorXd& x) const = 0;
  virtual Eigen::MatrixXd A(const Eigen::VectorXd& x) const = 0;
  /// An annihilator of B: nx x (nx - nu), B_perp^T B = 0, orthonormal columns.
  virtual Eigen::MatrixXd B_perp() const = 0;
  /// f(x) + B(x) u.
  Eigen::VectorXd dynamics(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const;
  /// x_{t+1} for the control u held over dt [s] (forward Euler = the paper's eq. 1, or RK4).
  virtual Eigen::VectorXd step(const Eigen::VectorXd& x, const Eigen::VectorXd& u, double dt,
                               Integrator integrator = Integrator::Euler) const = 0;

  /// Throws std::invalid_argument unless v has `size` finite entries ("<where>: <what> has ...").
  void check_vector(const Eigen::VectorXd& v, int size, const std::string& what) const;

 protected:
  explicit System(SystemInfo info) : info_(std::move(info)) {}

 private:
  SystemInfo info_;
};

/// Registry order: the built-in systems with their sizes, boxes and descriptions.
const std::vector<SystemInfo>& system_registry();

/// The built-in system of that name with default parameters; throws std::invalid_argument naming
/// the unknown name and listing the known ones.
std::shared_ptr<const System> make_system(const std::string& name);

}  // namespace ccmkit::runtime
