#pragma once
// Measured default controller settings per built-in system (the Python package's make_controller
// uses them when no settings are given; the measurement is in docs/benchmarks.md, "Defaults per
// built-in system").

#include <string>

#include "ccmkit/runtime/controller.hpp"

namespace ccmkit::runtime {

/// ControllerSettings{} with dt, horizon, noise, temperature and alpha chosen for `system` so that
/// the default closed loop converges from random states of its box and the tracking feedback
/// (none / iLQG / CCM) changes the trajectory. Throws std::invalid_argument for an unknown name.
ControllerSettings default_controller_settings(const std::string& system);

}  // namespace ccmkit::runtime
