#pragma once
// Shared fixtures of the rmppi tests: the planar double integrator with forward Euler, a
// test-only gain-schedule feedback with the ilqg module's sign convention (u = u_nom + K (x - x_nom)),
// and helpers.

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <vector>

#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/systems/double_integrator.hpp"

namespace ccmkit::rmppi::test {

using DI = DoubleIntegrator<double>;
using DIModel = DiscretizedSystem<DI, ForwardEuler>;
using State4 = Vec<double, 4>;
using Control2 = Vec<double, 2>;
using Gain = Mat<double, 2, 4>;

/// Non-owning, trivially copyable gain schedule: k = K_{min(t, horizon-1)} (x - x_nom).
struct GainView {
  const Gain* gains = nullptr;
  int horizon = 0;
  Control2 operator()(int t, const State4& x, const State4& x_nom, const Control2& /*u_nom*/) const {
    return gains[t < horizon ? t : horizon - 1] * (x - x_nom);
  }
};

/// PD gains on the double integrator: K = -[kp I, kd I] for every t.
struct ConstantGains {
  std::vector<Gain> gains;
  ConstantGains(double kp, double kd, int horizon) {
    Gain K = Gain::Zero();
    K(0, 0) = K(1, 1) = -kp;
    K(0, 2) = K(1, 3) = -kd;
    gains.assign(static_cast<std::size_t>(horizon), K);
  }
  template <class X, class U>
  void update(const X*, const U*, int) {}
  GainView feedback() const { return GainView{gains.data(), static_cast<int>(gains.size())}; }
};

/// Two standard normal draws as a 2-vector, drawn in a fixed order: the second component first.
/// (Control2(g(rng), g(rng)) leaves the order to the compiler: GCC evaluated the second argument
/// first, clang the first, so closed loops depended on the compiler. This is GCC's order, so that
/// results recorded with GCC stay as they were.)
inline Control2 normal2(std::normal_distribution<double>& g, std::mt19937_64& rng) {
  const double second = g(rng);
  const double first = g(rng);
  return Control2(first, second);
}

inline DIModel di_model(double dt = 0.02) {
  DIModel m;
  m.dt = dt;
  return m;
}

/// Small settings of the circle task (CircleCost with its defaults): 64 samples x 30 steps, 9 x 8
/// candidate samples, lambda 5, Sigma = 0.5 I, beta 0.1, alpha 1000, controls in
/// [-5, 5]^2, seed 2021, Lemma 3's Lipschitz constants from CircleCost::robust_lipschitz_bound
/// (speed <= 6, radius >= 1; L_phi = terminal_weight L_q). Tests override what they vary.
inline Settings<double, 2> circle_settings() {
  Settings<double, 2> s;
  s.samples = 64;
  s.horizon = 30;
  s.candidates = 9;
  s.candidate_samples = 8;
  s.lambda = 5.0;
  s.sigma = 0.5 * Mat<double, 2, 2>::Identity();
  s.beta = 0.1;
  s.alpha = 1000.0;
  s.control_lower = Control2::Constant(-5);
  s.control_upper = Control2::Constant(5);
  s.seed = 2021;
  const CircleCost<double> c;
  s.lemma3.lipschitz_running = c.robust_lipschitz_bound(6.0, 1.0);
  s.lemma3.lipschitz_terminal = c.terminal_weight * s.lemma3.lipschitz_running;
  return s;
}

inline State4 state(double a, double b, double c, double d) {
  State4 x;
  x << a, b, c, d;
  return x;
}

}  // namespace ccmkit::rmppi::test
