// The compiled controllers of one built-in system (see controller_impl.hpp).
#include "ccmkit/systems/manchester3.hpp"
#include "controller_impl.hpp"

CCMKIT_RUNTIME_INSTANTIATE_CONTROLLERS(ccmkit::Manchester3<double>);
