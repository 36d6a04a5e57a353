#include "ccmkit/runtime/system.hpp"

#include <cmath>
#include <stdexcept>

#include "ccmkit/systems/builtin_systems.hpp"
#include "ccmkit/systems/discretization.hpp"

namespace ccmkit::runtime {
namespace {

template <class Sys>
SystemInfo info_of(const Sys& sys) {
  SystemInfo i;
  i.name = Sys::name();
  i.nx = Sys::kNX;
  i.nu = Sys::kNU;
  i.description = system_description<Sys>();
  i.state_lower = sys.state_lower();
  i.state_upper = sys.state_upper();
  i.control_lower = sys.control_lower();
  i.control_upper = sys.control_upper();
  return i;
}

template <class Sys>
class SystemImpl final : public System {
 public:
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  explicit SystemImpl(const Sys& sys) : System(info_of(sys)), sys_(sys) {}

  Eigen::VectorXd f(const Eigen::VectorXd& x) const override {
    check_vector(x, Sys::kNX, "f: x");
    return sys_.f(State(x));
  }
  Eigen::MatrixXd B(const Eigen::VectorXd& x) const override {
    check_vector(x, Sys::kNX, "B: x");
    return sys_.B(State(x));
  }
  Eigen::MatrixXd A(const Eigen::VectorXd& x) const override {
    check_vector(x, Sys::kNX, "A: x");
    return sys_.A(State(x));
  }
  Eigen::MatrixXd B_perp() const override { return sys_.B_perp(); }
  Eigen::VectorXd step(const Eigen::VectorXd& x, const Eigen::VectorXd& u, double dt,
                       Integrator integrator) const override {
    check_vector(x, Sys::kNX, "step: x");
    check_vector(u, Sys::kNU, "step: u");
    if (!(dt > 0) || !std::isfinite(dt))
      throw std::invalid_argument(name() + ": step: dt = " + std::to_string(dt) + ", expected a finite value > 0");
    const State xs(x);
    const Control us(u);
    if (integrator == Integrator::Rk4) return RungeKutta4::step(sys_, xs, us, dt);
    return ForwardEuler::step(sys_, xs, us, dt);
  }

 private:
  Sys sys_;
};

}  // namespace

Integrator parse_integrator(const std::string& name) {
  if (name == "euler") return Integrator::Euler;
  if (name == "rk4") return Integrator::Rk4;
  throw std::invalid_argument("integrator '" + name + "', expected euler or rk4");
}

const char* to_string(Integrator integrator) { return integrator == Integrator::Rk4 ? "rk4" : "euler"; }

Eigen::VectorXd System::dynamics(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
  check_vector(u, nu(), "dynamics: u");
  return f(x) + B(x) * u;
}

void System::check_vector(const Eigen::VectorXd& v, int size, const std::string& what) const {
  if (v.size() != size)
    throw std::invalid_argument(name() + ": " + what + " has " + std::to_string(v.size()) + " entries, expected " +
                                std::to_string(size));
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (!std::isfinite(v(i)))
      throw std::invalid_argument(name() + ": " + what + "[" + std::to_string(i) + "] = " + std::to_string(v(i)) +
                                  " is not finite");
}

const std::vector<SystemInfo>& system_registry() {
  static const std::vector<SystemInfo> registry = [] {
    std::vector<SystemInfo> out;
    for (const auto& n : builtin_system_names())
      out.push_back(visit_builtin_system(n, [](auto sys) { return info_of(sys); }));
    return out;
  }();
  return registry;
}

std::shared_ptr<const System> make_system(const std::string& name) {
  return visit_builtin_system(name, [](auto sys) -> std::shared_ptr<const System> {
    return std::make_shared<SystemImpl<decltype(sys)>>(sys);
  });
}

}  // namespace ccmkit::runtime
