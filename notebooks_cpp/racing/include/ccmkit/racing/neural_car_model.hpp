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
// Lane form: NeuralCarModel<L, float> with L a SIMD batch of floats (one sample per lane, the
// batched CPU executor; cast<L>() of a float model) keeps the weights as plain floats (W, about
// 5.7 kB: L1-resident; broadcast weights would take 16 times that) and evaluates the layers as
// loops of lane multiply-adds with tanh per lane; for S == W (the scalar models, host and device)
// the network is the Eigen expression it always was.

#include <cmath>
#include <type_traits>

#include "ccmkit/racing/lane_math.hpp"
#include "ccmkit/systems/config.hpp"
#include "ccmkit/systems/lanes.hpp"

namespace ccmkit {

/// S: the scalar of states and controls; W: that of the weights (S, or S's element type for lanes).
template <class S, class W = S>
struct NeuralCarModel {
  using Scalar = S;
  using Weight = W;
  static constexpr int kNX = 7;
  static constexpr int kNU = 2;
  static constexpr int kIn = 6, kH1 = 32, kH2 = 32, kOut = 4;
  using State = Vec<S, kNX>;
  using Control = Vec<S, kNU>;
  using Input = Vec<S, kIn>;
  using Output = Vec<S, kOut>;
  CCMKIT_HD static constexpr const char* name() { return "neural_car"; }

  W dt = W(0.02);  // control period [s]
  Mat<W, kH1, kIn> W1 = Mat<W, kH1, kIn>::Zero();
  Vec<W, kH1> b1 = Vec<W, kH1>::Zero();
  Mat<W, kH2, kH1> W2 = Mat<W, kH2, kH1>::Zero();
  Vec<W, kH2> b2 = Vec<W, kH2>::Zero();
  Mat<W, kOut, kH2> W3 = Mat<W, kOut, kH2>::Zero();
  Vec<W, kOut> b3 = Vec<W, kOut>::Zero();
  Vec<W, kIn> input_mean = Vec<W, kIn>::Zero();
  Vec<W, kIn> input_scale = Vec<W, kIn>::Ones();
  Vec<W, kOut> output_mean = Vec<W, kOut>::Zero();
  Vec<W, kOut> output_scale = Vec<W, kOut>::Ones();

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
    const Control uc = racing::car_clamp<S, kNU>(u, control_lower(), control_upper());
    Input z;
    z << x(3), x(4), x(5), x(6), uc(0), uc(1);
    return z;
  }

  /// Raw network on normalised input: W3 tanh(W2 tanh(W1 z_n + b1) + b2) + b3.
  /// Eigen's array tanh is used (as in the batched training code): for float on the CPU it is
  /// Eigen's vectorised rational approximation (accurate to a few ulp), about 3x faster than a
  /// loop over std::tanh, which matters in rollouts.
  CCMKIT_HD Output network(const Input& zn) const {
    if constexpr (std::is_same_v<S, W>) {
      const Vec<S, kH1> h1 = (W1 * zn + b1).array().tanh().matrix();
      const Vec<S, kH2> h2 = (W2 * h1 + b2).array().tanh().matrix();
      return W3 * h2 + b3;
    } else {
      return lane_layer(W3, b3, lane_layer(W2, b2, lane_layer(W1, b1, zn, true), true), false);
    }
  }

  /// One layer on lanes: act(Wl x + bl), the float weights broadcast as they are used.
  template <class WM, class WB, class X>
  static Vec<S, WM::RowsAtCompileTime> lane_layer(const WM& Wl, const WB& bl, const X& x, bool act) {
    Vec<S, WM::RowsAtCompileTime> y;
    for (int i = 0; i < WM::RowsAtCompileTime; ++i) {
      S a = S(bl(i));
      for (int j = 0; j < WM::ColsAtCompileTime; ++j) a += S(Wl(i, j)) * x(j);
      y(i) = act ? racing::car_tanh(a) : a;
    }
    return y;
  }

  /// Predicted derivatives of (roll, vx, vy, yaw_rate) in physical units.
  CCMKIT_HD Output dynamics_derivatives(const Input& z) const {
    if constexpr (std::is_same_v<S, W>) {
      const Input zn = (z - input_mean).cwiseQuotient(input_scale);
      return output_mean + output_scale.cwiseProduct(network(zn));
    } else {
      Input zn;
      for (int i = 0; i < kIn; ++i) zn(i) = (z(i) - S(input_mean(i))) / S(input_scale(i));
      const Output n = network(zn);
      Output d;
      for (int i = 0; i < kOut; ++i) d(i) = S(output_mean(i)) + S(output_scale(i)) * n(i);
      return d;
    }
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

  CCMKIT_HD State step(const State& x, const Control& u) const { return x + S(dt) * derivatives(x, u); }

  /// The model in scalar S2 (float, double: weights in S2; a lane type: weights in its element type).
  template <class S2>
  NeuralCarModel<S2, lane_scalar_t<S2>> cast() const {
    using W2s = lane_scalar_t<S2>;
    NeuralCarModel<S2, W2s> m;
    m.dt = W2s(dt);
    m.W1 = W1.template cast<W2s>();
    m.b1 = b1.template cast<W2s>();
    m.W2 = W2.template cast<W2s>();
    m.b2 = b2.template cast<W2s>();
    m.W3 = W3.template cast<W2s>();
    m.b3 = b3.template cast<W2s>();
    m.input_mean = input_mean.template cast<W2s>();
    m.input_scale = input_scale.template cast<W2s>();
    m.output_mean = output_mean.template cast<W2s>();
    m.output_scale = output_scale.template cast<W2s>();
    return m;
  }
};

}  // namespace ccmkit
