#pragma once
// Default synthesis settings per system (metric states, degree, region, lambda search), the
// starting point of `ccmkit synthesize --system NAME`; every field can be overridden.

#include <string>

#include "ccmkit/offline/synthesis.hpp"

namespace ccmkit::offline {

/// Throws std::invalid_argument for an unknown system name.
SynthesisSettings default_synthesis_settings(const std::string& system_name);

}  // namespace ccmkit::offline
