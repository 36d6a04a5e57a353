#pragma once
// The one registry of built-in systems. Every run-time lookup by name (the offline synthesiser's
// models, the dense verification of metric files, the run-time controllers, the CLI's help text and
// the Python bindings) goes through visit_builtin_system, so adding a model to systems/ and to
// BuiltinSystems below (with its SystemDescription) makes it known everywhere; its default
// synthesis settings, if any, are an overload of offline's synthesis_preset.
//
// visit_builtin_system(name, f) calls f(Sys{}) with a default-constructed model of that name
// (double scalar) and returns what f returns; an unknown name throws std::invalid_argument listing
// the known ones. Only systems with a constant input matrix are listed: the run-time controllers
// and the GPU layers instantiate every entry for constant B. Systems with a state-dependent B
// (cart_pendulum.hpp) work with the synthesiser, the certificate, the CCM feedback and the CPU
// controllers and are known to the offline tools (offline/system_model.hpp: visit_offline_system).

#include <stdexcept>
#include <string>
#include <vector>

#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/flexible_link.hpp"
#include "ccmkit/systems/kinematic_car.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "ccmkit/systems/pvtol.hpp"

namespace ccmkit {

template <class... Sys>
struct SystemList {};

using BuiltinSystems = SystemList<DoubleIntegrator<double>, Manchester3<double>, Pvtol<double>, FlexibleLink<double>,
                                  KinematicCar<double>>;

/// One line per built-in system (what `ccmkit --help` and ccmkit.systems() show), next to the list
/// above: a new entry of BuiltinSystems needs one more specialisation here (a missing one does not
/// compile).
template <class Sys>
struct SystemDescription;
template <>
struct SystemDescription<DoubleIntegrator<double>> {
  static constexpr const char* text = "planar double integrator, x = (px, py, vx, vy), u = acceleration";
};
template <>
struct SystemDescription<Manchester3<double>> {
  static constexpr const char* text =
      "Manchester and Slotine's 3-state polynomial system (the paper's nonlinear example), u enters x3";
};
template <>
struct SystemDescription<Pvtol<double>> {
  static constexpr const char* text =
      "planar VTOL (planar quadrotor), x = (px, pz, phi, vx, vz, phidot), u = two rotor thrusts [N]";
};
template <>
struct SystemDescription<FlexibleLink<double>> {
  static constexpr const char* text = "single-link flexible-joint robot, x = (q1, q1dot, q2, q2dot), u = torque";
};
template <>
struct SystemDescription<KinematicCar<double>> {
  static constexpr const char* text = "kinematic car, x = (px, py, theta, v), u = (turn rate, acceleration)";
};

template <class Sys>
constexpr const char* system_description() {
  return SystemDescription<Sys>::text;
}

namespace builtin_detail {
template <class... Sys>
std::vector<std::string> names_of(SystemList<Sys...>) {
  return {std::string(Sys::name())...};
}
template <class R, class F, class First, class... Rest>
R visit_in(const std::string& name, F& f, SystemList<First, Rest...>) {
  static_assert(ConstantInputSystem<First>, "BuiltinSystems lists constant-input systems only");
  if (name == First::name()) return f(First{});
  if constexpr (sizeof...(Rest) > 0) {
    return visit_in<R>(name, f, SystemList<Rest...>{});
  } else {
    std::string known;
    for (const auto& n : names_of(BuiltinSystems{})) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown system '" + name + "', expected one of: " + known);
  }
}
}  // namespace builtin_detail

/// Names of the built-in systems, in registry order.
inline std::vector<std::string> builtin_system_names() { return builtin_detail::names_of(BuiltinSystems{}); }

/// "a, b, c": the names joined for messages and help texts.
inline std::string builtin_system_names_joined(const std::string& separator = ", ") {
  std::string out;
  for (const auto& n : builtin_system_names()) out += (out.empty() ? "" : separator) + n;
  return out;
}

/// f(Sys{}) for the built-in system called `name`; throws std::invalid_argument for unknown names.
template <class F>
auto visit_builtin_system(const std::string& name, F&& f) {
  using R = decltype(f(DoubleIntegrator<double>{}));
  return builtin_detail::visit_in<R>(name, f, BuiltinSystems{});
}

}  // namespace ccmkit
