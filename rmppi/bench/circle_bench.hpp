#pragma once
// The problem every CPU RMPPI benchmark here runs: the planar double integrator (forward Euler,
// dt 0.02) on the circle task with the robust cost, 1024 samples x 100 steps, 9 x 64 candidate
// samples, lambda 5, Sigma = 0.5 I, alpha 1000, controls in [-5, 5]^2. The real state alternates
// between two values so that the nominal state propagation does work every iteration.

#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/systems/double_integrator.hpp"

namespace ccmkit::rmppi::bench {

using DI = DoubleIntegrator<double>;
using Model = DiscretizedSystem<DI, ForwardEuler>;
using State = Vec<double, 4>;

inline Model circle_model() {
  Model m;
  m.dt = 0.02;
  return m;
}

inline Settings<double, 2> circle_settings(int threads) {
  Settings<double, 2> s;
  s.samples = 1024;
  s.horizon = 100;
  s.candidates = 9;
  s.candidate_samples = 64;
  s.lambda = 5.0;
  s.sigma = 0.5 * Mat<double, 2, 2>::Identity();
  s.alpha = 1000.0;
  s.control_lower = Vec<double, 2>::Constant(-5);
  s.control_upper = Vec<double, 2>::Constant(5);
  s.threads = threads;
  return s;
}

inline CircleCost<double> robust_circle_cost() {
  CircleCost<double> c;
  c.robust = true;
  return c;
}

/// The real state of iteration k: on the circle, the radial speed alternating between 0 and 0.3.
inline State circle_start(int k) {
  State x;
  x << 2.0, 0.0, (k % 2 == 0 ? 0.0 : 0.3), 2.0;
  return x;
}

}  // namespace ccmkit::rmppi::bench
