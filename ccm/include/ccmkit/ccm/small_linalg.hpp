#pragma once
// The ccm module uses the device-safe small linear algebra of systems/ (ccmkit::linalg).
#include "ccmkit/systems/small_linalg.hpp"

namespace ccmkit::ccm {
using namespace ccmkit::linalg;
}  // namespace ccmkit::ccm
