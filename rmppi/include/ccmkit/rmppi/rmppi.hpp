#pragma once
// Umbrella header for ccmkit::rmppi.
#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/rmppi/philox.hpp"
#include "ccmkit/rmppi/sampling.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/rmppi/thread_pool.hpp"
