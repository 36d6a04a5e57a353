#pragma once
// The AutoRally-style learned car model: a 6-32-32-4 tanh network maps
//   z = (roll, vx, vy, yaw_rate, steering, throttle)
// to the time derivatives of (roll, vx, vy, yaw_rate); the kinematics of (px, py, yaw) are exact:
//   px' = vx cos(yaw) - vy sin(yaw),  py' = vx sin(yaw) + vy cos(yaw),  yaw' = yaw_rate.
// The network works on normalised quantities, z_n = (z - input_mean) ./ input_scale and
// d = output_mean + output_scale .* net(z_n), so the weights stay O(1). A step is one forward-Euler
// step of length dt with the control clamped to the AutoRally limits (as in the AutoRally code).
// State/control layout: see autorally_plant.hpp. Weights are fixed-size members (about 10 kB in
// double), so a kernel can take the model by value; training lives in notebooks_cpp/racing/.

#include <cmath>

#include "ccmkit/systems/config.hpp"

namespace ccmkit {

template <class S>
struct NeuralCarModel {
  using Scalar = S;
  static constexpr int kNX = 7;
  static constexpr int kNU = 2;
  static constexpr int kIn = 6, kH1 = 32, kH2 = 32, kOut = 4;
  using State = Vec<S, kNX>;
  using Control = Vec<S, kNU>;
  using Input = Vec<S, kIn>;
  using Output = Vec<S, kOut>;
  CCMKIT_HD static constexpr const char* name() { return "neural_car"; }

  S dt = S(0.02);  // control period [s]
  Mat<S, kH1, kIn> W1 = Mat<S, kH1, kIn>::Zero();
  Vec<S, kH1> b1 = Vec<S, kH1>::Zero();
  Mat<S, kH2, kH1> W2 = Mat<S, kH2, kH1>::Zero();
  Vec<S, kH2> b2 = Vec<S, kH2>::Zero();
  Mat<S, kOut, kH2> W3 = Mat<S, kOut, kH2>::Zero();
  Vec<S, kOut> b3 = Vec<S, kOut>::Zero();
  Input input_mean = Input::Zero();
  Input input_scale = Input::Ones();
  Output output_mean = Output::Zero();
  Output output_scale = Output::Ones();

  CCMKIT_HD Control control_lower() const {
    Control r;
    r << S(-0.99), S(-0.99);
    return r;
  }
  CCMKIT_HD Control control_upper() const {
    Control r;
    r << S(0.99), S(0.65);
    return r;
  }

  /// Network input z = (roll, vx, vy, yaw_rate, steering, throttle), control clamped.
  CCMKIT_HD Input input(const State& x, const Control& u) const {
    const Control uc = u.cwiseMax(control_lower()).cwiseMin(control_upper());
    Input z;
    z << x(3), x(4), x(5), x(6), uc(0), uc(1);
    return z;
  }

  /// Raw network on normalised input: W3 tanh(W2 tanh(W1 z_n + b1) + b2) + b3.
  /// Eigen's array tanh is used (as in the batched training code): for float on the CPU it is
  /// Eigen's vectorised rational approximation (accurate to a few ulp), about 3x faster than a
  /// loop over std::tanh, which matters in rollouts.
  CCMKIT_HD Output network(const Input& zn) const {
    const Vec<S, kH1> h1 = (W1 * zn + b1).array().tanh().matrix();
    const Vec<S, kH2> h2 = (W2 * h1 + b2).array().tanh().matrix();
    return W3 * h2 + b3;
  }

  /// Predicted derivatives of (roll, vx, vy, yaw_rate) in physical units.
  CCMKIT_HD Output dynamics_derivatives(const Input& z) const {
    const Input zn = (z - input_mean).cwiseQuotient(input_scale);
    return output_mean + output_scale.cwiseProduct(network(zn));
  }

  CCMKIT_HD State derivatives(const State& x, const Control& u) const {
    using std::cos;
    using std::sin;
    const Output d = dynamics_derivatives(input(x, u));
    State xd;
    xd(0) = x(4) * cos(x(2)) - x(5) * sin(x(2));
    xd(1) = x(4) * sin(x(2)) + x(5) * cos(x(2));
    xd(2) = x(6);
    xd.template tail<4>() = d;
    return xd;
  }

  CCMKIT_HD State step(const State& x, const Control& u) const { return x + dt * derivatives(x, u); }

  template <class S2>
  NeuralCarModel<S2> cast() const {
    NeuralCarModel<S2> m;
    m.dt = S2(dt);
    m.W1 = W1.template cast<S2>();
    m.b1 = b1.template cast<S2>();
    m.W2 = W2.template cast<S2>();
    m.b2 = b2.template cast<S2>();
    m.W3 = W3.template cast<S2>();
    m.b3 = b3.template cast<S2>();
    m.input_mean = input_mean.template cast<S2>();
    m.input_scale = input_scale.template cast<S2>();
    m.output_mean = output_mean.template cast<S2>();
    m.output_scale = output_scale.template cast<S2>();
    return m;
  }
};

}  // namespace ccmkit
