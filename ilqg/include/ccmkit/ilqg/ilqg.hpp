#pragma once
// Umbrella header of the ilqg module.
#include "ccmkit/ilqg/backward_pass.hpp"
#include "ccmkit/ilqg/box_qp.hpp"
#include "ccmkit/ilqg/cost.hpp"
#include "ccmkit/ilqg/solver.hpp"
#include "ccmkit/ilqg/tracking_gains.hpp"
#include "ccmkit/ilqg/validation.hpp"
