#pragma once
// The GPU side of make_controller: for one system Sys, the compiled CUDA controllers
// (rmppi/cuda/gpu_controllers.cuh: MPPI; Tube-MPPI and RMPPI with no, iLQG or CCM feedback, the
// latter at the one capacity kGpuCcmCapacity) behind the run-time Controller interface. Settings, cost, iLQG
// weights and the metric go through the same checks as on the CPU (controller_impl.hpp), so both
// back ends accept and refuse the same arguments. Scalar: double, as on the CPU (the H100's FP64
// rate is half its FP32 rate; float controllers remain a C++ template choice).
//
// Included by one CUDA source per system (controller_gpu_<name>.cu), which explicitly instantiates
// make_gpu_controller_typed<Sys>.

#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "../controller_impl.hpp"
#include "ccmkit/rmppi/cuda/gpu_controllers.cuh"

namespace ccmkit::runtime::detail {

/// Wraps a compiled GPU controller (not copyable or movable: held by pointer); `make` rebuilds it.
/// The cost's time-varying reference lives in device memory; advancing it after a step replaces
/// the cost, which re-captures the step's CUDA graph (GpuSamplerCore::set_cost).
template <class Sys, class Ctrl, class Make>
class TypedGpuController final : public Controller {
 public:
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  static constexpr bool kHasNominal = requires(Ctrl& c, const State& x) { c.set_nominal_state(x); };
  static constexpr bool kRmppi = requires(const Ctrl& c) { c.last_candidate_free_energies(); };

  TypedGpuController(ControllerInfo info, Make make, std::vector<State> reference, rmppi::Lemma3Settings<double> lemma3)
      : Controller(std::move(info)), make_(std::move(make)), lemma3_(lemma3) {
    upload_reference(std::move(reference));
    reset();
  }

  StepReport step(const Eigen::VectorXd& x) override {
    require_vector(x, Sys::kNX, "Controller::step: x");
    std::vector<Control> U_before;
    if constexpr (kRmppi) U_before = ctrl_->control_sequence();
    const auto r = ctrl_->step(State(x));  // strong guarantee: a throw leaves everything as before
    if (!reference_.empty() && offset_ + 1 < reference_.size()) {
      ++offset_;
      point_reference();
    }
    ++steps_;
    StepReport o = report_of(r, lemma3_);
    if constexpr (kRmppi) {
      // As on the CPU: U_0 of the chosen candidate's sequence (candidate 0: U; a > 0: U shifted by
      // one), or of U itself on a step without propagation.
      Control u = U_before.front();
      if (r.candidate > 0)
        u = U_before.size() > 1 ? U_before[1] : rmppi::clamp_box(ctrl_->settings().shift_fill, ctrl_->constants());
      o.u_nominal = u;
    } else if constexpr (!kHasNominal) {
      o.u_nominal = r.u_applied;
    }
    return o;
  }
  void reset() override {
    auto fresh = make_();  // built before the old one goes: a failure leaves the controller as it was
    ctrl_ = std::move(fresh);
    start_from_fill();
    offset_ = 0;
    steps_ = 0;
    point_reference();
  }
  // The initial plan is shift_fill at every step (zero unless set, e.g. PVTOL's hover thrust), on
  // construction and after reset() alike; a zero fill leaves the plan as the controller made it.
  void start_from_fill() {
    const Eigen::VectorXd fill = ctrl_->settings().shift_fill.template cast<double>();
    if (fill.isZero(0.0)) return;
    set_control_sequence(fill.transpose().replicate(info().horizon, 1));
  }
  void set_nominal_state(const Eigen::VectorXd& x) override {
    if constexpr (kHasNominal) {
      require_vector(x, Sys::kNX, "Controller::set_nominal_state: x");
      ctrl_->set_nominal_state(State(x));
    } else {
      (void)x;
      throw std::invalid_argument("set_nominal_state: MPPI has no nominal state (use tube_mppi or rmppi)");
    }
  }
  Eigen::VectorXd nominal_state() const override {
    if constexpr (kHasNominal) {
      return ctrl_->nominal_state();
    } else {
      throw std::invalid_argument("nominal_state: MPPI has no nominal state (use tube_mppi or rmppi)");
    }
  }
  Eigen::MatrixXd control_sequence() const override {
    const auto U = ctrl_->control_sequence();
    Eigen::MatrixXd out(static_cast<Eigen::Index>(U.size()), Sys::kNU);
    for (std::size_t t = 0; t < U.size(); ++t) out.row(static_cast<Eigen::Index>(t)) = U[t].transpose();
    return out;
  }
  void set_control_sequence(const Eigen::MatrixXd& U) override {
    require_matrix(U, info().horizon, Sys::kNU, "set_control_sequence: U (horizon x nu)");
    std::vector<Control> u(static_cast<std::size_t>(U.rows()));
    for (std::size_t t = 0; t < u.size(); ++t) u[t] = U.row(static_cast<Eigen::Index>(t)).transpose();
    ctrl_->set_control_sequence(u);
  }
  void set_reference(const std::vector<Eigen::VectorXd>& reference) override {
    std::vector<State> r(reference.size());
    for (std::size_t t = 0; t < r.size(); ++t) {
      require_vector(reference[t], Sys::kNX, "set_reference: reference[" + std::to_string(t) + "]");
      r[t] = reference[t];
    }
    upload_reference(std::move(r));
    offset_ = 0;
    point_reference();
  }
  long iteration() const override { return steps_; }

 private:
  void upload_reference(std::vector<State> r) {
    rmppi::cuda::DeviceBuffer<State> d;
    if (!r.empty()) {
      d.resize(r.size());
      rmppi::cuda::check(cudaMemcpy(d.data(), r.data(), sizeof(State) * r.size(), cudaMemcpyHostToDevice),
                         "upload reference");
    }
    d_reference_ = std::move(d);
    reference_ = std::move(r);
  }
  void point_reference() {
    auto c = ctrl_->cost();
    if (reference_.empty()) {
      c.reference = nullptr;
      c.reference_length = 0;
    } else {
      c.reference = d_reference_.data() + offset_;
      c.reference_length = static_cast<int>(reference_.size() - offset_);
    }
    ctrl_->set_cost(c);
  }

  Make make_;
  std::unique_ptr<Ctrl> ctrl_;
  std::vector<State> reference_;
  rmppi::Lemma3Settings<double> lemma3_;
  rmppi::cuda::DeviceBuffer<State> d_reference_;
  std::size_t offset_ = 0;
  long steps_ = 0;
};

template <class Sys, class Make>
std::unique_ptr<Controller> wrap_gpu(ControllerInfo info, Make make, std::vector<typename Sys::State> reference,
                                     const rmppi::Lemma3Settings<double>& lemma3) {
  // After every argument check, before any allocation (the controllers' pinned host buffers would
  // otherwise fail first, with a less telling CUDA error).
  std::string why;
  if (!rmppi::cuda::device_available(&why))
    throw std::runtime_error("make_controller: the GPU back end has no usable CUDA device (" + why + ")");
  using Ctrl = typename decltype(make())::element_type;
  return std::make_unique<TypedGpuController<Sys, Ctrl, Make>>(std::move(info), std::move(make), std::move(reference), lemma3);
}

template <class Sys>
std::unique_ptr<Controller> make_gpu_controller_typed(const Sys& sys, Algorithm algorithm, const QuadraticCost& cost,
                                                      const FeedbackSpec& feedback, const ControllerSettings& st,
                                                      ControllerInfo info) {
  namespace cu = rmppi::cuda;
  using Model = EulerModel<Sys>;
  using Cost = TrackingCost<Sys>;
  const Model model = euler_model(sys, st);
  const auto s = sampler_settings<Sys>(model, st);
  auto problem = tracking_cost<Sys>(cost);
  const Cost c = problem.first;
  std::vector<typename Sys::State> reference = std::move(problem.second);
  require_no_feedback_for_mppi(algorithm, feedback);
  cu::GpuSettings gpu;
  if (st.gpu_ccm_group_size > 0) gpu.ccm_group_size = st.gpu_ccm_group_size;
  const rmppi::Lemma3Settings<double> l3 = lemma3_settings(s, algorithm);

  if (algorithm == Algorithm::Mppi)
    return wrap_gpu<Sys>(std::move(info), [model, c, s, gpu] { return std::make_unique<cu::GpuMppi<Model, Cost>>(model, c, s, gpu); },
                         std::move(reference), l3);

  // GPU providers own device memory (not copyable): the controller's maker builds a fresh one from
  // `make_provider` (a copyable host description) on every construction and reset.
  auto with_provider = [&](auto make_provider) {
    using P = decltype(make_provider());
    if (algorithm == Algorithm::TubeMppi)
      return wrap_gpu<Sys>(std::move(info),
                           [model, c, s, make_provider, gpu] {
                             return std::make_unique<cu::GpuTubeMppi<Model, Cost, P>>(model, c, s, make_provider(), gpu);
                           },
                           std::move(reference), l3);
    return wrap_gpu<Sys>(std::move(info),
                         [model, c, s, make_provider, gpu] {
                           return std::make_unique<cu::GpuRmppi<Model, Cost, P>>(model, c, s, make_provider(), gpu);
                         },
                         std::move(reference), l3);
  };

  switch (feedback.type) {
    case FeedbackType::None:
      return with_provider([] { return cu::GpuFixedFeedback<rmppi::NoFeedback<Model>>{}; });
    case FeedbackType::Ilqg: {
      const auto cpu_provider = ilqg_provider<Sys>(model, feedback);
      return with_provider([cpu_provider, model] { return cu::GpuIlqgFeedback<Model>::like(cpu_provider, model); });
    }
    case FeedbackType::Ccm: {
      (void)checked_ccm_capacity<Sys>(feedback);  // the CPU's checks (system, options, <= 84 terms)
      const int terms = terms_needed(*feedback.metric);
      if (terms > kGpuCcmCapacity)
        throw std::invalid_argument("make_controller: the GPU back end's CCM feedback holds metrics of up to " +
                                    std::to_string(kGpuCcmCapacity) + " monomials (kGpuCcmCapacity), this one has " +
                                    std::to_string(terms) + "; use the CPU back end (up to " +
                                    std::to_string(kCcmCapacities.back()) + ")");
      info.ccm_capacity = kGpuCcmCapacity;
      const auto law = make_typed_ccm<Sys, kGpuCcmCapacity>(sys, *feedback.metric, feedback.ccm);
      return with_provider([law] { return cu::GpuFixedFeedback<std::remove_cv_t<decltype(law)>>{law}; });
    }
  }
  throw std::invalid_argument("make_controller: unknown feedback type");
}

}  // namespace ccmkit::runtime::detail

/// Explicit instantiation for one system (in controller_gpu_<name>.cu).
#define CCMKIT_RUNTIME_INSTANTIATE_GPU_CONTROLLERS(SYS)                                                             \
  template std::unique_ptr<ccmkit::runtime::Controller> ccmkit::runtime::detail::make_gpu_controller_typed<SYS>(   \
      const SYS&, ccmkit::runtime::Algorithm, const ccmkit::runtime::QuadraticCost&,                               \
      const ccmkit::runtime::FeedbackSpec&, const ccmkit::runtime::ControllerSettings&, ccmkit::runtime::ControllerInfo)
