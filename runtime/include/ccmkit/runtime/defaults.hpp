#pragma once
// Measured default controller settings per built-in system (the Python package's make_controller
// uses them when no settings are given; the measurement is in docs/benchmarks.md, "Defaults per
// built-in system").

#include <string>

#include "ccmkit/runtime/controller.hpp"

namespace ccmkit::runtime {

/// ControllerSettings{} with dt, horizon, noise, temperature, beta, alpha and shift_fill chosen for
/// `system` by measurement (docs/benchmarks.md): the RMPPI closed loop regulating to the origin
/// converges from random states of the box on Manchester-3, the double integrator and the flexible
/// link, and the tracking feedback (none / iLQG / CCM) changes the trajectory on every system. Not
/// reached: RMPPI on PVTOL (MPPI converges with these settings), and the kinematic car, which has
/// no regulation task. Throws std::invalid_argument for an unknown name.
ControllerSettings default_controller_settings(const std::string& system);

}  // namespace ccmkit::runtime
