#include "ccmkit/runtime/controller.hpp"

#include <stdexcept>

#include "ccmkit/systems/builtin_systems.hpp"
#include "ccmkit/runtime/defaults.hpp"
#include "controller_impl.hpp"

// Instantiated in controller_<name>.cpp.
extern template std::unique_ptr<ccmkit::runtime::Controller>
ccmkit::runtime::detail::make_controller_typed<ccmkit::DoubleIntegrator<double>>(
    const ccmkit::DoubleIntegrator<double>&, ccmkit::runtime::Algorithm, const ccmkit::runtime::QuadraticCost&,
    const ccmkit::runtime::FeedbackSpec&, const ccmkit::runtime::ControllerSettings&, ccmkit::runtime::ControllerInfo);
extern template std::unique_ptr<ccmkit::runtime::Controller>
ccmkit::runtime::detail::make_controller_typed<ccmkit::Manchester3<double>>(
    const ccmkit::Manchester3<double>&, ccmkit::runtime::Algorithm, const ccmkit::runtime::QuadraticCost&,
    const ccmkit::runtime::FeedbackSpec&, const ccmkit::runtime::ControllerSettings&, ccmkit::runtime::ControllerInfo);
extern template std::unique_ptr<ccmkit::runtime::Controller>
ccmkit::runtime::detail::make_controller_typed<ccmkit::Pvtol<double>>(
    const ccmkit::Pvtol<double>&, ccmkit::runtime::Algorithm, const ccmkit::runtime::QuadraticCost&,
    const ccmkit::runtime::FeedbackSpec&, const ccmkit::runtime::ControllerSettings&, ccmkit::runtime::ControllerInfo);
extern template std::unique_ptr<ccmkit::runtime::Controller>
ccmkit::runtime::detail::make_controller_typed<ccmkit::FlexibleLink<double>>(
    const ccmkit::FlexibleLink<double>&, ccmkit::runtime::Algorithm, const ccmkit::runtime::QuadraticCost&,
    const ccmkit::runtime::FeedbackSpec&, const ccmkit::runtime::ControllerSettings&, ccmkit::runtime::ControllerInfo);
extern template std::unique_ptr<ccmkit::runtime::Controller>
ccmkit::runtime::detail::make_controller_typed<ccmkit::KinematicCar<double>>(
    const ccmkit::KinematicCar<double>&, ccmkit::runtime::Algorithm, const ccmkit::runtime::QuadraticCost&,
    const ccmkit::runtime::FeedbackSpec&, const ccmkit::runtime::ControllerSettings&, ccmkit::runtime::ControllerInfo);

#ifdef CCMKIT_RUNTIME_HAS_GPU
namespace ccmkit::runtime::detail {
// gpu/controller_gpu.cu (CUDA builds only).
bool gpu_device_usable(std::string* reason);
std::unique_ptr<Controller> make_gpu_controller(Algorithm algorithm, const std::string& system, const QuadraticCost& cost,
                                                const FeedbackSpec& feedback, const ControllerSettings& settings,
                                                ControllerInfo info);
}  // namespace ccmkit::runtime::detail
#endif

namespace ccmkit::runtime {

Algorithm parse_algorithm(const std::string& name) {
  if (name == "mppi") return Algorithm::Mppi;
  if (name == "tube_mppi") return Algorithm::TubeMppi;
  if (name == "rmppi") return Algorithm::Rmppi;
  throw std::invalid_argument("algorithm '" + name + "', expected mppi, tube_mppi or rmppi");
}
Backend parse_backend(const std::string& name) {
  if (name == "cpu") return Backend::Cpu;
  if (name == "gpu") return Backend::Gpu;
  throw std::invalid_argument("back end '" + name + "', expected cpu or gpu");
}
FeedbackType parse_feedback_type(const std::string& name) {
  if (name == "none") return FeedbackType::None;
  if (name == "ilqg") return FeedbackType::Ilqg;
  if (name == "ccm") return FeedbackType::Ccm;
  throw std::invalid_argument("feedback '" + name + "', expected none, ilqg or ccm");
}
const char* to_string(Algorithm a) {
  switch (a) {
    case Algorithm::Mppi: return "mppi";
    case Algorithm::TubeMppi: return "tube_mppi";
    case Algorithm::Rmppi: return "rmppi";
  }
  return "unknown";
}
const char* to_string(Backend b) { return b == Backend::Gpu ? "gpu" : "cpu"; }
const char* to_string(FeedbackType f) {
  switch (f) {
    case FeedbackType::None: return "none";
    case FeedbackType::Ilqg: return "ilqg";
    case FeedbackType::Ccm: return "ccm";
  }
  return "unknown";
}

#ifdef CCMKIT_RUNTIME_HAS_GPU
bool backend_available(Backend) { return true; }
bool gpu_device_available(std::string* reason) { return detail::gpu_device_usable(reason); }
#else
bool backend_available(Backend b) { return b == Backend::Cpu; }
bool gpu_device_available(std::string* reason) {
  if (reason) *reason = "this ccmkit::runtime was built without CUDA (CCMKIT_ENABLE_CUDA=OFF or no nvcc)";
  return false;
}
#endif

ControllerSettings default_controller_settings(const std::string& system) {
  (void)make_system(system);  // unknown names: std::invalid_argument listing the known ones
  ControllerSettings s;
  // alpha: with the old 1000 (far above the free energies of these tasks, 10..300) every candidate
  // passed Algorithm 3's test, the measured state (the nearest) was chosen and the nominal reset on
  // 99 % of the steps, so the tracking feedback never acted. 10 keeps the nominal on most steps of
  // a disturbed run (docs/benchmarks.md, "Python: default controller settings per system").
  s.alpha = 10.0;
  if (system == "kinematic_car") return s;  // not a regulation task (speed >= 1 m/s): no measured choice
  // temperature 0.3 and beta 0.9 on the regulation tasks: the likelihood-ratio term
  // lambda (1 - beta) U^T Sigma^-1 eps pulls U towards zero, which left the double integrator and
  // the flexible link at 5-7 % of the box after 6 s (temperature 1, beta 0); with these the closed
  // loop from the whole box ends within 2-4 % (docs/benchmarks.md, "Python: default controller settings").
  s.lambda = 0.3;
  s.beta = 0.9;
  if (system == "double_integrator") {
    s.dt = 0.05;  // horizon 1.5 s: with 0.6 s the regulation from mid-box did not settle in 6 s
  } else if (system == "flexible_link") {
    s.sigma = Eigen::MatrixXd::Identity(1, 1) * 49.0;  // std 7 N m = 0.2 of the torque range (1: falls)
  } else if (system == "pvtol") {
    // Hover thrust, not zero, appended when the sequence shifts and as the initial plan (zero
    // thrust drops the vehicle before the first updates lift it).
    s.shift_fill = Eigen::VectorXd(Pvtol<double>{}.hover_control());
    // Noise along the common thrust (std 0.5 N) and, 25 times smaller, along the difference
    // (std 0.02 N): arm / inertia = 65 rad/s^2 per newton of difference, so independent noise of
    // the same size spins the vehicle; with Sigma = I (or any isotropic Sigma tried) it fell.
    const double common = 0.5, differential = 0.02;
    s.sigma = Eigen::MatrixXd(2, 2);
    s.sigma << common * common + differential * differential, common * common - differential * differential,
        common * common - differential * differential, common * common + differential * differential;
    s.sigma *= 0.5;
    s.horizon = 50;  // 1 s
  }
  return s;
}

std::unique_ptr<Controller> make_controller(Algorithm algorithm, Backend backend, const System& system,
                                            const QuadraticCost& cost, const FeedbackSpec& feedback,
                                            const ControllerSettings& settings) {
  if (!backend_available(backend))
    throw std::invalid_argument(std::string("make_controller: GPU back end not built (this ccmkit::runtime was "
                                            "built without CUDA: configure with CCMKIT_ENABLE_CUDA=ON and nvcc)"));
  ControllerInfo info;
  info.algorithm = algorithm;
  info.backend = backend;
  info.feedback = feedback.type;
  info.system = system.name();
  info.nx = system.nx();
  info.nu = system.nu();
  info.horizon = settings.horizon;
#ifdef CCMKIT_RUNTIME_HAS_GPU
  if (backend == Backend::Gpu) return detail::make_gpu_controller(algorithm, system.name(), cost, feedback, settings, info);
#endif
  return visit_builtin_system(system.name(), [&](auto sys) {
    return detail::make_controller_typed(sys, algorithm, cost, feedback, settings, info);
  });
}

}  // namespace ccmkit::runtime
