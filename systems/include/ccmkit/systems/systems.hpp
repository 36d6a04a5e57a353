#pragma once
// Umbrella header for ccmkit::systems.
#include "ccmkit/systems/cart_pendulum.hpp"
#include "ccmkit/systems/config.hpp"
#include "ccmkit/systems/discrete_model.hpp"
#include "ccmkit/systems/discretization.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/feedback.hpp"
#include "ccmkit/systems/flexible_link.hpp"
#include "ccmkit/systems/kinematic_car.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "ccmkit/systems/pvtol.hpp"
#include "ccmkit/systems/system.hpp"
