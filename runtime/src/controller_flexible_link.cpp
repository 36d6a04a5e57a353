// The compiled controllers of one built-in system (see controller_impl.hpp).
#include "ccmkit/systems/flexible_link.hpp"
#include "controller_impl.hpp"

CCMKIT_RUNTIME_INSTANTIATE_CONTROLLERS(ccmkit::FlexibleLink<double>);
