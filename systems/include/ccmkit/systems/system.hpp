#pragma once
// The control-affine system concept shared by every ccmkit module.
//
// Convention: continuous time, xdot = f(x) + B(x) u. Every model is a small, trivially copyable
// struct templated on the scalar (float on the GPU, double on the CPU); its dimensions are
// compile-time constants and its member functions are __host__ __device__, so a kernel can take
// a model by value and evaluate exactly the code the CPU evaluates.

#include <concepts>

#include "ccmkit/systems/config.hpp"

namespace ccmkit {

// Type aliases every model exposes (use via SystemTraits or directly as Sys::State etc.).
template <class S, int NX, int NU>
struct SystemTypes {
  using Scalar = S;
  static constexpr int kNX = NX;
  static constexpr int kNU = NU;
  using State = Vec<S, NX>;
  using Control = Vec<S, NU>;
  using StateMatrix = Mat<S, NX, NX>;   // NX x NX, e.g. A = df/dx
  using InputMatrix = Mat<S, NX, NU>;   // NX x NU, e.g. B(x)
  using Annihilator = Mat<S, NX, NX - NU>;  // B_perp with B_perp^T B = 0
};

/// A control-affine system model.
///  - f(x): drift; B(x): input matrix; A(x) = df/dx;
///  - dBu_dx(x, u) = d(B(x) u)/dx (zero when B is constant);
///  - B_perp(): an annihilator of B, B_perp^T B = 0, columns orthonormal (only where B is constant,
///    signalled by kConstantInputMatrix; a state-dependent B provides B_perp(x), StateInputSystem);
///  - state_lower/upper(): the box on which the model is meant to be used (and sampled in tests);
///  - control_lower/upper(): actuator limits.
template <class Sys>
concept ControlAffineSystem = requires(const Sys& sys, const typename Sys::State& x,
                                       const typename Sys::Control& u) {
  typename Sys::Scalar;
  { Sys::kNX } -> std::convertible_to<int>;
  { Sys::kNU } -> std::convertible_to<int>;
  { Sys::name() } -> std::convertible_to<const char*>;
  { Sys::kConstantInputMatrix } -> std::convertible_to<bool>;
  { sys.f(x) } -> std::convertible_to<typename Sys::State>;
  { sys.B(x) } -> std::convertible_to<typename Sys::InputMatrix>;
  { sys.A(x) } -> std::convertible_to<typename Sys::StateMatrix>;
  { sys.dBu_dx(x, u) } -> std::convertible_to<typename Sys::StateMatrix>;
  { sys.state_lower() } -> std::convertible_to<typename Sys::State>;
  { sys.state_upper() } -> std::convertible_to<typename Sys::State>;
  { sys.control_lower() } -> std::convertible_to<typename Sys::Control>;
  { sys.control_upper() } -> std::convertible_to<typename Sys::Control>;
};

template <class Sys>
concept ConstantInputSystem = ControlAffineSystem<Sys> && Sys::kConstantInputMatrix &&
                              requires(const Sys& sys) {
                                { sys.B_perp() } -> std::convertible_to<typename Sys::Annihilator>;
                              };

/// A system whose input matrix depends on the state and that provides its annihilator B_perp(x)
/// (B_perp(x)^T B(x) = 0, orthonormal columns): what the CCM conditions and the certificate need.
template <class Sys>
concept StateInputSystem = ControlAffineSystem<Sys> && !Sys::kConstantInputMatrix &&
                           requires(const Sys& sys, const typename Sys::State& x) {
                             { sys.B_perp(x) } -> std::convertible_to<typename Sys::Annihilator>;
                           };

/// Systems with an annihilator of B at every state: constant B (B_perp()) or B(x) with B_perp(x).
template <class Sys>
concept AnnihilatedSystem = ConstantInputSystem<Sys> || StateInputSystem<Sys>;

/// B_perp at x for either kind.
template <AnnihilatedSystem Sys>
CCMKIT_HD inline typename Sys::Annihilator annihilator_at(const Sys& sys, const typename Sys::State& x) {
  if constexpr (ConstantInputSystem<Sys>) {
    (void)x;
    return sys.B_perp();
  } else {
    return sys.B_perp(x);
  }
}

/// xdot = f(x) + B(x) u.
template <ControlAffineSystem Sys>
CCMKIT_HD inline typename Sys::State dynamics(const Sys& sys, const typename Sys::State& x,
                                              const typename Sys::Control& u) {
  return sys.f(x) + sys.B(x) * u;
}

/// d xdot / dx = A(x) + d(B(x) u)/dx.
template <ControlAffineSystem Sys>
CCMKIT_HD inline typename Sys::StateMatrix dynamics_jacobian_x(const Sys& sys, const typename Sys::State& x,
                                                               const typename Sys::Control& u) {
  return sys.A(x) + sys.dBu_dx(x, u);
}

/// Clamp a control to the actuator box.
template <ControlAffineSystem Sys>
CCMKIT_HD inline typename Sys::Control clamp_control(const Sys& sys, const typename Sys::Control& u) {
  return u.cwiseMax(sys.control_lower()).cwiseMin(sys.control_upper());
}

}  // namespace ccmkit
