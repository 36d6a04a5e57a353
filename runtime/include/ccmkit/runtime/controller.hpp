#pragma once
// Run-time controller interface over MPPI, Tube-MPPI and RMPPI (Gandhi et al., "Robust Model
// Predictive Path Integral Control: Analysis and Performance Guarantees", Algorithms 1-3) with no,
// iLQG or CCM tracking feedback, on any built-in system: make_controller picks the compiled
// template at run time (rmppi/controllers.hpp on the CPU, rmppi/cuda/gpu_controllers.cuh on the
// GPU; double precision on both, the same argument checks, seed and noise). Sizes are dynamic here; every
// argument is validated and a bad one throws std::invalid_argument naming it.
//
// Model and cost: the system discretised with forward Euler at settings.dt (the paper's eq. 1) and
// the quadratic tracking cost q(x, t) = 1/2 (x - r_t)^T Q (x - r_t), phi = 1/2 (x - r_T)^T Qf (x - r_T),
// summed over the horizon. r_t = the reference (index 0 = the current step, advanced by one after
// every step(); the last entry is held) when one is set, else x_ref.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/runtime/report_fields.hpp"
#include "ccmkit/runtime/ccm_feedback.hpp"
#include "ccmkit/runtime/system.hpp"

namespace ccmkit::runtime {

enum class Algorithm { Mppi, TubeMppi, Rmppi };
enum class Backend { Cpu, Gpu };
enum class FeedbackType { None, Ilqg, Ccm };

/// "mppi", "tube_mppi", "rmppi" / "cpu", "gpu" / "none", "ilqg", "ccm"; throw std::invalid_argument.
Algorithm parse_algorithm(const std::string& name);
Backend parse_backend(const std::string& name);
FeedbackType parse_feedback_type(const std::string& name);
const char* to_string(Algorithm a);
const char* to_string(Backend b);
const char* to_string(FeedbackType f);

/// Whether this build has the back end: the GPU controllers need a CUDA build of ccmkit::runtime
/// (CCMKIT_ENABLE_CUDA). A GPU controller also needs a CUDA device at construction: without one
/// make_controller throws std::runtime_error saying why (gpu_device_available tells beforehand).
bool backend_available(Backend b);
/// Whether a GPU controller can be constructed now (a CUDA build and a usable device); `reason`
/// receives why not.
bool gpu_device_available(std::string* reason = nullptr);

struct QuadraticCost {
  Eigen::MatrixXd Q;    // nx x nx, symmetric PSD; empty: identity
  Eigen::MatrixXd Qf;   // nx x nx, symmetric PSD; empty: zero
  Eigen::VectorXd x_ref;  // empty: zero
  std::vector<Eigen::VectorXd> reference;  // optional time-varying reference (see above)
};

struct FeedbackSpec {
  FeedbackType type = FeedbackType::None;
  // iLQG: tracking gains recomputed along the nominal trajectory (ilqg::compute_tracking_gains)
  // with these weights; empty: identity.
  Eigen::MatrixXd Q, R, Qf;
  // CCM: a metric for the controller's system (validated against it) and the law's options.
  std::shared_ptr<const ccm::MetricFileData> metric;
  CcmFeedbackOptions ccm{};
};

/// Settings of the MPPI family (rmppi::Settings with dynamic sizes; defaults in brackets).
struct ControllerSettings {
  double dt = 0.02;            // [s] model step
  int samples = 256;           // N [256]
  int horizon = 30;            // T [30]
  double lambda = 1.0;         // temperature [1]
  Eigen::MatrixXd sigma;       // nu x nu noise covariance; empty: identity
  double beta = 0.0;
  double alpha = 1000.0;       // free-energy threshold (Tube-MPPI, RMPPI)
  int candidates = 9;          // R (RMPPI)
  int candidate_samples = 64;  // (RMPPI)
  Eigen::VectorXd control_lower, control_upper;  // empty: the system's box (always intersected with it)
  Eigen::VectorXd shift_fill;  // u_{T-1} after a shift, and (when given) the initial plan at every step; empty: zero
  std::uint64_t seed = 0;
  int threads = 1;             // CPU worker threads [1]
  int gpu_ccm_group_size = 0;  // GPU, RMPPI with CCM: lanes per sample (1, 4, 8, 16); 0: the back end's default
  // Lemma 3 inputs (rmppi::Lemma3Settings).
  double lipschitz_running = 0, lipschitz_terminal = 0, gamma = 0, tracking_constant = 1;
  double mc_error_bound = -1, mc_error_sigmas = 3, disturbance_bound = 0;
};

// Declares one field of the lists in report_fields.hpp.
#define CCMKIT_RUNTIME_DECLARE_FIELD(type, name, init, doc) type name = init;

/// rmppi::Lemma3Terms in double (fields: report_fields.hpp).
struct Lemma3Report {
  CCMKIT_RUNTIME_LEMMA3_FIELDS(CCMKIT_RUNTIME_DECLARE_FIELD)
};

/// rmppi::StepReport with dynamic sizes (scalar fields: report_fields.hpp).
struct StepReport {
  Eigen::VectorXd u_applied;
  Eigen::VectorXd x_nominal;
  /// U_0 of the step: RMPPI's nominal control at x_nominal (u_applied = clamp(u_nominal + k(x,
  /// x_nominal, u_nominal) + weighted noise)); MPPI: u_applied; Tube-MPPI: empty (not reported).
  Eigen::VectorXd u_nominal;
  CCMKIT_RUNTIME_STEP_REPORT_SCALARS(CCMKIT_RUNTIME_DECLARE_FIELD)
  Lemma3Report lemma3{};
};

#undef CCMKIT_RUNTIME_DECLARE_FIELD

struct ControllerInfo {
  Algorithm algorithm = Algorithm::Mppi;
  Backend backend = Backend::Cpu;
  FeedbackType feedback = FeedbackType::None;
  std::string system;
  int nx = 0, nu = 0, horizon = 0;
  int ccm_capacity = 0;  // compiled metric capacity in use (CCM feedback), else 0
};

class Controller {
 public:
  virtual ~Controller() = default;
  const ControllerInfo& info() const { return info_; }

  /// One control step at the measured state x (see rmppi/controllers.hpp for each algorithm).
  virtual StepReport step(const Eigen::VectorXd& x) = 0;
  /// Back to the state right after construction (sequence, nominal state, iteration counter and
  /// the reference position); the noise repeats.
  virtual void reset() = 0;
  /// Tube-MPPI / RMPPI: sets x* (throws for MPPI, which has none).
  virtual void set_nominal_state(const Eigen::VectorXd& x) = 0;
  /// The nominal state (MPPI: throws).
  virtual Eigen::VectorXd nominal_state() const = 0;
  /// T x nu, row t = U[t] (U[0] is applied next).
  virtual Eigen::MatrixXd control_sequence() const = 0;
  virtual void set_control_sequence(const Eigen::MatrixXd& U) = 0;
  /// Replaces the cost's reference (index 0 = the next step); empty: back to x_ref.
  virtual void set_reference(const std::vector<Eigen::VectorXd>& reference) = 0;
  /// Number of steps taken since construction or reset.
  virtual long iteration() const = 0;

 protected:
  explicit Controller(ControllerInfo info) : info_(std::move(info)) {}

 private:
  ControllerInfo info_;
};

/// The controller for (algorithm, backend, feedback) on `system`. MPPI takes no feedback (type must
/// be None). Throws std::invalid_argument for bad sizes / values, a metric for another system, a
/// back end this build lacks ("GPU back end not built ..."); std::runtime_error for a GPU controller
/// without a usable CUDA device.
std::unique_ptr<Controller> make_controller(Algorithm algorithm, Backend backend, const System& system,
                                            const QuadraticCost& cost, const FeedbackSpec& feedback,
                                            const ControllerSettings& settings);

}  // namespace ccmkit::runtime
