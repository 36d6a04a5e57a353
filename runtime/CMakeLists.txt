# ccmkit::runtime: the run-time layer over the templates (registry of systems by name, type-erased
# systems, controllers, CCM feedback and iLQG with dynamic sizes). One source per system holds
# that system's compiled controllers, so the systems build in parallel.
ccmkit_add_module(runtime
  SOURCES
    src/system.cpp
    src/ccm_feedback.cpp
    src/ilqg.cpp
    src/controller.cpp
    src/controller_double_integrator.cpp
    src/controller_manchester3.cpp
    src/controller_pvtol.cpp
    src/controller_flexible_link.cpp
    src/controller_kinematic_car.cpp
  DEPS ccmkit::systems ccmkit::ilqg ccmkit::ccm ccmkit::rmppi Eigen3::Eigen)
