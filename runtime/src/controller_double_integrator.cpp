// The compiled controllers of one built-in system (see controller_impl.hpp).
#include "ccmkit/systems/double_integrator.hpp"
#include "controller_impl.hpp"

CCMKIT_RUNTIME_INSTANTIATE_CONTROLLERS(ccmkit::DoubleIntegrator<double>);
