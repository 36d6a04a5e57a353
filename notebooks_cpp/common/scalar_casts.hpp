#pragma once
// Copies of the comparison programs' double set-ups in another scalar (float for the GPU back
// ends): the paper's two systems, their discretised models and the two costs.
// Every field is copied by name; a new field of one of these types must be added here. Header-only,
// host code (used by the programs' .cu files and testable without a GPU).

#include <stdexcept>

#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"

namespace ccmkit::notebooks {

using rmppi::cast_settings;  // sampler settings (rmppi/settings.hpp)

template <class T>
Manchester3<T> cast_system(const Manchester3<double>& d) {
  Manchester3<T> s;
  s.state_limit = T(d.state_limit);
  s.control_limit = T(d.control_limit);
  return s;
}

template <class T>
DoubleIntegrator<T> cast_system(const DoubleIntegrator<double>& d) {
  DoubleIntegrator<T> s;
  s.position_limit = T(d.position_limit);
  s.velocity_limit = T(d.velocity_limit);
  s.acceleration_limit = T(d.acceleration_limit);
  return s;
}

/// A DiscretizedSystem of Manchester3 or DoubleIntegrator in scalar T.
template <class T, template <class> class Sys, class Integ>
DiscretizedSystem<Sys<T>, Integ> cast_model(const DiscretizedSystem<Sys<double>, Integ>& d) {
  DiscretizedSystem<Sys<T>, Integ> m;
  m.system = cast_system<T>(d.system);
  m.dt = T(d.dt);
  return m;
}

template <class T>
rmppi::CircleCost<T> cast_cost(const rmppi::CircleCost<double>& d) {
  rmppi::CircleCost<T> c;
  c.radius = T(d.radius);
  c.half_width = T(d.half_width);
  c.target_speed = T(d.target_speed);
  c.speed_weight = T(d.speed_weight);
  c.track_weight = T(d.track_weight);
  c.crash_weight = T(d.crash_weight);
  c.soft_fraction = T(d.soft_fraction);
  c.terminal_weight = T(d.terminal_weight);
  c.robust = d.robust;
  return c;
}

/// QuadraticTrackingCost without a reference trajectory (x_ref only; a reference pointer would
/// have to point to device memory on the GPU, so it is refused).
template <class T, int NX>
rmppi::QuadraticTrackingCost<T, NX> cast_cost(const rmppi::QuadraticTrackingCost<double, NX>& d) {
  if (d.reference != nullptr)
    throw std::invalid_argument("cast_cost: QuadraticTrackingCost with a reference trajectory is not supported");
  rmppi::QuadraticTrackingCost<T, NX> c;
  c.Q = d.Q.template cast<T>();
  c.Qf = d.Qf.template cast<T>();
  c.x_ref = d.x_ref.template cast<T>();
  return c;
}

}  // namespace ccmkit::notebooks
