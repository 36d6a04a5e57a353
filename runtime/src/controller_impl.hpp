#pragma once
// The typed side of make_controller: for one system Sys, the eleven compiled controllers (MPPI;
// Tube-MPPI and RMPPI with no, iLQG or CCM feedback at each capacity of kCcmCapacities) behind the
// run-time Controller interface. Included by one source file per system (controller_<name>.cpp),
// which explicitly instantiates make_controller_typed<Sys>, so the systems compile in parallel.

#include <cmath>
#include <optional>
#include <stdexcept>
#include <utility>
#include <vector>

#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/runtime/controller.hpp"
#include "ccmkit/systems/discrete_model.hpp"
#include "typed.hpp"

namespace ccmkit::runtime::detail {

template <class Sys>
std::unique_ptr<Controller> make_controller_typed(const Sys& sys, Algorithm algorithm, const QuadraticCost& cost,
                                                  const FeedbackSpec& feedback, const ControllerSettings& settings,
                                                  ControllerInfo info);

template <class Sys>
using EulerModel = DiscretizedSystem<Sys, ForwardEuler>;

/// The run-time report of a compiled controller's step (u_nominal is filled by the caller), with
/// Lemma 3's terms from the Lemma 3 diagnostics' inputs l3 (rmppi/lemma3.hpp).
template <class R>
StepReport report_of(const R& r, const rmppi::Lemma3Settings<double>& l3) {
  StepReport o;
  o.u_applied = r.u_applied;
  o.x_nominal = r.x_nominal;
#define CCMKIT_RUNTIME_COPY_FIELD(type, name, init, doc) o.name = static_cast<type>(r.name);
  CCMKIT_RUNTIME_STEP_REPORT_SCALARS(CCMKIT_RUNTIME_COPY_FIELD)
  const auto l = rmppi::lemma3_terms(l3.template cast<decltype(r.free_energy_real)>(), r);
#undef CCMKIT_RUNTIME_COPY_FIELD
#define CCMKIT_RUNTIME_COPY_FIELD(type, name, init, doc) o.lemma3.name = static_cast<type>(l.name);
  CCMKIT_RUNTIME_LEMMA3_FIELDS(CCMKIT_RUNTIME_COPY_FIELD)
#undef CCMKIT_RUNTIME_COPY_FIELD
  return o;
}

/// Wraps a compiled controller; `make` rebuilds it (construction and reset).
template <class Sys, class Ctrl, class Make>
class TypedController final : public Controller {
 public:
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  static constexpr bool kHasNominal = requires(Ctrl& c, const State& x) { c.set_nominal_state(x); };

  TypedController(ControllerInfo info, Make make, std::vector<State> reference, rmppi::Lemma3Settings<double> lemma3)
      : Controller(std::move(info)), make_(std::move(make)), reference_(std::move(reference)), lemma3_(lemma3) {
    reset();
  }

  StepReport step(const Eigen::VectorXd& x) override {
    require_vector(x, Sys::kNX, "Controller::step: x");
    constexpr bool kRmppi = requires(const Ctrl& c) { c.last_propagation(); };
    constexpr bool kMppi = !kHasNominal;
    Control u_before = Control::Zero();
    if constexpr (kRmppi) u_before = ctrl_->control_sequence().front();
    const auto r = ctrl_->step(State(x));
    if (!reference_.empty() && offset_ + 1 < reference_.size()) {
      ++offset_;
      point_reference();
    }
    ++steps_;
    StepReport o = report_of(r, lemma3_);
    if constexpr (kRmppi) {
      // U_0 after the nominal state propagation (the sequence of the chosen candidate); on a step
      // without propagation (the first, or after set_nominal_state) the sequence held before.
      o.u_nominal = r.candidate >= 0 ? Control(ctrl_->last_propagation().sequence.front()) : u_before;
    } else if constexpr (kMppi) {
      o.u_nominal = r.u_applied;
    }
    return o;
  }
  void reset() override {
    ctrl_.reset();
    ctrl_.emplace(make_());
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
    const auto& U = ctrl_->control_sequence();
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
    reference_ = std::move(r);
    offset_ = 0;
    point_reference();
  }
  long iteration() const override { return steps_; }

 private:
  void point_reference() {
    auto& c = ctrl_->cost();
    if (reference_.empty()) {
      c.reference = nullptr;
      c.reference_length = 0;
    } else {
      c.reference = reference_.data() + offset_;
      c.reference_length = static_cast<int>(reference_.size() - offset_);
    }
  }

  Make make_;
  std::optional<Ctrl> ctrl_;
  std::vector<State> reference_;
  rmppi::Lemma3Settings<double> lemma3_;
  std::size_t offset_ = 0;
  long steps_ = 0;
};

template <class Sys, class Make>
std::unique_ptr<Controller> wrap(ControllerInfo info, Make make, std::vector<typename Sys::State> reference,
                                 const rmppi::Lemma3Settings<double>& lemma3) {
  using Ctrl = decltype(make());
  return std::make_unique<TypedController<Sys, Ctrl, Make>>(std::move(info), std::move(make), std::move(reference), lemma3);
}

/// The model of the run-time controllers: Sys discretised with forward Euler at settings.dt.
template <class Sys>
EulerModel<Sys> euler_model(const Sys& sys, const ControllerSettings& st) {
  if (!(st.dt > 0) || !std::isfinite(st.dt))
    throw std::invalid_argument("controller settings: dt = " + std::to_string(st.dt) + ", expected a finite value > 0");
  return EulerModel<Sys>{sys, st.dt};
}

/// rmppi::Settings from the run-time settings, validated (the same checks on both back ends).
template <class Sys>
rmppi::Settings<double, Sys::kNU> sampler_settings(const EulerModel<Sys>& model, const ControllerSettings& st) {
  constexpr int NU = Sys::kNU;
  rmppi::Settings<double, NU> s;
  s.samples = st.samples;
  s.horizon = st.horizon;
  s.lambda = st.lambda;
  s.sigma = weight_or(st.sigma, Eigen::MatrixXd::Identity(NU, NU), true, "controller settings: sigma");
  s.beta = st.beta;
  s.alpha = st.alpha;
  s.candidates = st.candidates;
  s.candidate_samples = st.candidate_samples;
  if (st.control_lower.size() > 0) {
    if (st.control_lower.size() != NU)
      throw std::invalid_argument("controller settings: control_lower has " + std::to_string(st.control_lower.size()) +
                                  " entries, expected nu = " + std::to_string(NU));
    s.control_lower = st.control_lower;
  }
  if (st.control_upper.size() > 0) {
    if (st.control_upper.size() != NU)
      throw std::invalid_argument("controller settings: control_upper has " + std::to_string(st.control_upper.size()) +
                                  " entries, expected nu = " + std::to_string(NU));
    s.control_upper = st.control_upper;
  }
  if (st.shift_fill.size() > 0) {
    require_vector(st.shift_fill, NU, "controller settings: shift_fill");
    s.shift_fill = st.shift_fill;
  }
  s.seed = st.seed;
  s.threads = st.threads;
  const int g = st.gpu_ccm_group_size;
  if (g != 0 && g != 1 && g != 4 && g != 8 && g != 16)
    throw std::invalid_argument("controller settings: gpu_ccm_group_size = " + std::to_string(g) +
                                ", expected 0 (default), 1, 4, 8 or 16");
  s.lemma3.lipschitz_running = st.lipschitz_running;
  s.lemma3.lipschitz_terminal = st.lipschitz_terminal;
  s.lemma3.gamma = st.gamma;
  s.lemma3.tracking_constant = st.tracking_constant;
  s.lemma3.mc_error_bound = st.mc_error_bound;
  s.lemma3.mc_error_sigmas = st.mc_error_sigmas;
  s.lemma3.disturbance_bound = st.disturbance_bound;
  rmppi::validate(s);
  (void)rmppi::detail::make_constants(model, s);  // the box intersection check, before any work
  return s;
}

/// The Lemma 3 diagnostics' inputs of a run-time controller: the settings' lemma3 block; MPPI,
/// which has no threshold of its own, is compared with the settings' alpha.
template <int NU>
rmppi::Lemma3Settings<double> lemma3_settings(const rmppi::Settings<double, NU>& s, Algorithm algorithm) {
  rmppi::Lemma3Settings<double> l = s.lemma3;
  if (algorithm == Algorithm::Mppi) l.alpha = s.alpha;
  return l;
}

template <class Sys>
using TrackingCost = rmppi::QuadraticTrackingCost<double, Sys::kNX>;

/// The quadratic tracking cost (its reference pointer left empty) and the checked reference.
template <class Sys>
std::pair<TrackingCost<Sys>, std::vector<typename Sys::State>> tracking_cost(const QuadraticCost& cost) {
  constexpr int NX = Sys::kNX;
  TrackingCost<Sys> c;
  c.Q = weight_or(cost.Q, Eigen::MatrixXd::Identity(NX, NX), false, "cost: Q");
  c.Qf = weight_or(cost.Qf, Eigen::MatrixXd::Zero(NX, NX), false, "cost: Qf");
  if (cost.x_ref.size() > 0) {
    require_vector(cost.x_ref, NX, "cost: x_ref");
    c.x_ref = cost.x_ref;
  }
  std::vector<typename Sys::State> reference(cost.reference.size());
  for (std::size_t t = 0; t < reference.size(); ++t) {
    require_vector(cost.reference[t], NX, "cost: reference[" + std::to_string(t) + "]");
    reference[t] = cost.reference[t];
  }
  return {c, std::move(reference)};
}

/// The iLQG tracking-gain provider (weights checked; identity where empty).
template <class Sys>
rmppi::IlqgTrackingFeedback<EulerModel<Sys>> ilqg_provider(const EulerModel<Sys>& model, const FeedbackSpec& feedback) {
  constexpr int NX = Sys::kNX, NU = Sys::kNU;
  rmppi::IlqgTrackingFeedback<EulerModel<Sys>> fb;
  fb.model = model;
  fb.Q = weight_or(feedback.Q, Eigen::MatrixXd::Identity(NX, NX), false, "iLQG feedback: Q");
  fb.R = weight_or(feedback.R, Eigen::MatrixXd::Identity(NU, NU), true, "iLQG feedback: R");
  fb.Qf = weight_or(feedback.Qf, Eigen::MatrixXd::Identity(NX, NX), false, "iLQG feedback: Qf");
  return fb;
}

/// Checks a CCM feedback spec against Sys and returns the compiled capacity its metric needs.
template <class Sys>
int checked_ccm_capacity(const FeedbackSpec& feedback) {
  if (!feedback.metric) throw std::invalid_argument("make_controller: CCM feedback needs a metric (feedback.metric is empty)");
  validate_ccm_options(feedback.ccm);
  ccm::validate_metric_data(*feedback.metric, ccm::SystemSignature{Sys::name(), Sys::kNX, Sys::kNU});
  return ccm_capacity_for(terms_needed(*feedback.metric));
}

/// MPPI takes no tracking feedback.
inline void require_no_feedback_for_mppi(Algorithm algorithm, const FeedbackSpec& feedback) {
  if (algorithm == Algorithm::Mppi && feedback.type != FeedbackType::None)
    throw std::invalid_argument(std::string("make_controller: MPPI takes no tracking feedback, got '") +
                                to_string(feedback.type) + "' (use tube_mppi or rmppi)");
}

template <class Sys>
std::unique_ptr<Controller> make_controller_typed(const Sys& sys, Algorithm algorithm, const QuadraticCost& cost,
                                                  const FeedbackSpec& feedback, const ControllerSettings& st,
                                                  ControllerInfo info) {
  using Model = EulerModel<Sys>;
  using Cost = TrackingCost<Sys>;
  const Model model = euler_model(sys, st);
  const auto s = sampler_settings<Sys>(model, st);
  auto problem = tracking_cost<Sys>(cost);
  const Cost c = problem.first;
  std::vector<typename Sys::State> reference = std::move(problem.second);
  require_no_feedback_for_mppi(algorithm, feedback);
  const rmppi::Lemma3Settings<double> l3 = lemma3_settings(s, algorithm);

  if (algorithm == Algorithm::Mppi)
    return wrap<Sys>(std::move(info), [model, c, s] { return rmppi::Mppi<Model, Cost>(model, c, s); },
                     std::move(reference), l3);

  auto with_provider = [&](auto provider) {
    using P = decltype(provider);
    if (algorithm == Algorithm::TubeMppi)
      return wrap<Sys>(std::move(info), [model, c, s, provider] { return rmppi::TubeMppi<Model, Cost, P>(model, c, s, provider); },
                       std::move(reference), l3);
    return wrap<Sys>(std::move(info), [model, c, s, provider] { return rmppi::Rmppi<Model, Cost, P>(model, c, s, provider); },
                     std::move(reference), l3);
  };

  switch (feedback.type) {
    case FeedbackType::None:
      return with_provider(rmppi::FixedFeedback<rmppi::NoFeedback<Model>>{});
    case FeedbackType::Ilqg:
      return with_provider(ilqg_provider<Sys>(model, feedback));
    case FeedbackType::Ccm: {
      const int cap = checked_ccm_capacity<Sys>(feedback);
      info.ccm_capacity = cap;
      return with_ccm_capacity(cap, [&](auto k) {
        auto law = make_typed_ccm<Sys, decltype(k)::value>(sys, *feedback.metric, feedback.ccm);
        return with_provider(rmppi::FixedFeedback<decltype(law)>{law});
      });
    }
  }
  throw std::invalid_argument("make_controller: unknown feedback type");
}

}  // namespace ccmkit::runtime::detail

/// Explicit instantiation for one system (in controller_<name>.cpp).
#define CCMKIT_RUNTIME_INSTANTIATE_CONTROLLERS(SYS)                                                              \
  template std::unique_ptr<ccmkit::runtime::Controller> ccmkit::runtime::detail::make_controller_typed<SYS>(    \
      const SYS&, ccmkit::runtime::Algorithm, const ccmkit::runtime::QuadraticCost&,                            \
      const ccmkit::runtime::FeedbackSpec&, const ccmkit::runtime::ControllerSettings&, ccmkit::runtime::ControllerInfo)
