#pragma once
// MPPI, Tube-MPPI and Robust MPPI on the GPU (the CUDA back end of controllers.hpp).
//
// Same algorithms, settings, noise and conventions as the CPU controllers (controllers.hpp); the
// per-rollout code, the models, costs and feedback laws are the CCMKIT_HD code both back ends
// share. With the same settings and seed the GPU step reproduces the CPU step (to rounding; tests
// compare float GPU against double CPU to 1e-4 relative).
//
// One iteration (step):
//   - one host-to-device copy (the measured state and two flags, from pinned memory),
//   - a fixed chain of kernels (kernels.cuh): rollouts, free energies and weights, weighted noise
//     sums, a small end-of-step kernel (MPPI and Tube-MPPI: 4 launches, RMPPI: 7),
//   - two device-to-host copies: the StepOutput (applied control, free energies, candidate, ...) and
//     the next nominal state (checked, see exception safety below),
// The chain is captured once into a CUDA graph and replayed (GpuSettings::use_graph); all buffers
// are allocated at construction, none per iteration. The control sequence, nominal state, gains and
// noise key stay on the device; control_sequence(), last_costs() etc. copy on demand (for tests
// and plots, not part of an iteration).
//
// Pointers inside models, costs and feedback (cost maps, references) must point to device memory.
// After changing the cost (set_cost) the graph is re-captured at the next step.
//
// GPU feedback providers (Tube-MPPI and RMPPI) satisfy GpuFeedbackProvider (rmppi/feedback.hpp,
// where every feedback concept of both back ends is defined): GpuFixedFeedback<FB> (no update: CCM,
// fixed gains, none) and GpuIlqgFeedback<Model> (the ilqg module's tracking_gain_recursion along
// the nominal trajectory, as IlqgTrackingFeedback on the CPU).
//
// Exception safety (the strong guarantee of the CPU controllers, controllers.hpp): step() validates
// the measured state before anything is copied, and the kernels update the sequence, the nominal
// state and the iteration counter in place, so every step first snapshots the state it may change
// (device-to-device copies at the head of the same graph: U, x*, the device iteration counter, the
// cost and weight arrays, RMPPI's candidate costs and contraction estimates) and the host keeps the
// previous StepOutput. After the step's synchronisation the results are checked (feedback update
// succeeded, applied control, nominal state and next nominal state finite); on failure the snapshot
// is copied back, the host output and flags are restored, the host iteration counter is not
// advanced, and std::runtime_error is thrown. The feedback provider's device gains are not restored:
// they are recomputed along the nominal trajectory at the start of every step before any use, so
// they carry nothing from one step to the next. A CUDA error (a failed launch or copy) throws
// std::runtime_error from check(); the device state is then undefined (the CUDA context itself may be
// lost), which no rollback can repair.

#include <cuda_runtime.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "ccmkit/ilqg/tracking_gains.hpp"
#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/rmppi/cuda/device_memory.cuh"
#include "ccmkit/rmppi/cuda/kernels.cuh"
#include "ccmkit/rmppi/feedback.hpp"
#include "ccmkit/systems/interrupt.hpp"
#include "ccmkit/rmppi/ilqg_feedback.hpp"

namespace ccmkit::rmppi::cuda {

/// Launch configuration of the GPU back end (defaults in brackets, chosen by measurement: see
/// docs/benchmarks.md).
struct GpuSettings {
  int rollout_block = 64;     ///< threads per block of the rollout kernels [64]
  int reduction_block = 256;  ///< threads per block of the free-energy and update kernels [256]
  bool use_graph = true;      ///< capture the step into a CUDA graph and replay it [true]
  /// RMPPI with a feedback that accepts a node group (CCM): lanes per sample sharing the geodesic's
  /// quadrature nodes, 1 (one thread per sample), 4, 8 or 16 [1; see docs/benchmarks.md].
  int ccm_group_size = 1;
};

/// A feedback that does not depend on the nominal trajectory (CCM, a fixed gain, none).
template <class FB>
struct GpuFixedFeedback {
  FB fb{};
  struct View {
    FB fb;
    template <class X, class U>
    __device__ bool update(const X* /*xs*/, const U* /*us*/, int /*T*/) const {
      return true;
    }
    CCMKIT_HD const FB& feedback() const { return fb; }
  };
  void allocate(int /*T*/) {}
  View view() const { return View{fb}; }
  /// The provider of the law cast to scalar To (scalar_cast; the law must have cast<To>()).
  template <class To>
    requires requires(const FB& f) { f.template cast<To>(); }
  auto cast() const {
    return GpuFixedFeedback<decltype(fb.template cast<To>())>{fb.template cast<To>()};
  }
};

/// iLQG tracking gains recomputed on the device along the nominal trajectory every step.
template <DiscreteModel Model>
struct GpuIlqgFeedback {
  using S = typename Model::Scalar;
  using Gain = Mat<S, Model::kNU, Model::kNX>;
  Model model{};
  Mat<S, Model::kNX, Model::kNX> Q = Mat<S, Model::kNX, Model::kNX>::Identity();
  Mat<S, Model::kNU, Model::kNU> R = Mat<S, Model::kNU, Model::kNU>::Identity();
  Mat<S, Model::kNX, Model::kNX> Qf = Mat<S, Model::kNX, Model::kNX>::Identity();
  DeviceBuffer<Gain> gains{};

  struct View {
    Model model;
    Mat<S, Model::kNX, Model::kNX> Q;
    Mat<S, Model::kNU, Model::kNU> R;
    Mat<S, Model::kNX, Model::kNX> Qf;
    Gain* gains;
    int horizon;
    __device__ bool update(const typename Model::State* xs, const typename Model::Control* us, int T) const {
      if (ilqg::tracking_gain_recursion(model, xs, us, T, Q, R, Qf, gains)) return true;
      for (int t = 0; t < T; ++t) gains[t] = Gain::Zero();  // never leave NaN gains behind
      return false;
    }
    CCMKIT_HD ilqg::GainScheduleFeedback<Model> feedback() const { return {gains, horizon}; }
  };

  GpuIlqgFeedback() = default;
  /// Same weights and model as a CPU provider (converted to this provider's scalar).
  template <class CpuModel>
  static GpuIlqgFeedback like(const IlqgTrackingFeedback<CpuModel>& cpu, const Model& model) {
    GpuIlqgFeedback g;
    g.model = model;
    g.Q = cpu.Q.template cast<S>();
    g.R = cpu.R.template cast<S>();
    g.Qf = cpu.Qf.template cast<S>();
    return g;
  }
  void allocate(int T) {
    if (!Q.allFinite() || !R.allFinite() || !Qf.allFinite())
      throw std::invalid_argument("GpuIlqgFeedback: Q, R and Qf must be finite");
    Mat<S, Model::kNU, Model::kNU> L = Mat<S, Model::kNU, Model::kNU>::Zero();
    if (!linalg::cholesky<S, Model::kNU>(R, L))
      throw std::invalid_argument("GpuIlqgFeedback: R is not positive definite");
    gains.resize(static_cast<std::size_t>(T));
    check(cudaMemset(gains.data(), 0, sizeof(Gain) * static_cast<std::size_t>(T)), "cudaMemset(gains)");
  }
  View view() const { return View{model, Q, R, Qf, const_cast<Gain*>(gains.data()), static_cast<int>(gains.size())}; }
  /// The same provider in scalar To (scalar_cast): model and weights; no device memory (allocate()
  /// is the controller's).
  template <class To>
    requires requires(const Model& m) { m.template cast<To>(); }
  auto cast() const {
    using ToModel = decltype(model.template cast<To>());
    GpuIlqgFeedback<ToModel> g;
    g.model = model.template cast<To>();
    g.Q = Q.template cast<To>();
    g.R = R.template cast<To>();
    g.Qf = Qf.template cast<To>();
    return g;
  }
};

/// Buffers, stream, graph and the host API shared by the three GPU controllers.
template <RolloutModel M, class C, class Set>
  requires RolloutCost<C, M>
class GpuSamplerCore {
 public:
  using Scalar = typename M::Scalar;
  using S = Scalar;
  using State = typename M::State;
  using Control = typename M::Control;
  using SettingsType = Set;
  using Report = StepReport<S, M::kNX, M::kNU>;
  using Input = StepInput<S, M::kNX>;
  using Output = StepOutput<S, M::kNX, M::kNU>;

  GpuSamplerCore(const M& model, const C& cost, const SettingsType& settings, const GpuSettings& gpu, int cost_arrays)
      : model_(model), cost_(cost), settings_(settings), gpu_(gpu),
        consts_(rmppi::detail::make_constants(model, settings)), h_in_(1), h_out_(1) {
    if (gpu_.rollout_block < 32 || gpu_.rollout_block > 1024 || gpu_.rollout_block % 32 != 0)
      throw std::invalid_argument("GpuSettings: rollout_block = " + std::to_string(gpu_.rollout_block) +
                                  ", expected a multiple of 32 in [32, 1024]");
    if (gpu_.ccm_group_size != 1 && gpu_.ccm_group_size != 4 && gpu_.ccm_group_size != 8 && gpu_.ccm_group_size != 16)
      throw std::invalid_argument("GpuSettings: ccm_group_size = " + std::to_string(gpu_.ccm_group_size) +
                                  ", expected 1, 4, 8 or 16");
    if (gpu_.reduction_block < 32 || gpu_.reduction_block > 1024 || gpu_.reduction_block % 32 != 0)
      throw std::invalid_argument("GpuSettings: reduction_block = " + std::to_string(gpu_.reduction_block) +
                                  ", expected a multiple of 32 in [32, 1024]");
    std::string why;
    if (!device_available(&why)) throw std::runtime_error("ccmkit CUDA back end: no usable CUDA device (" + why + ")");
    check(cudaStreamCreateWithFlags(&stream_, cudaStreamNonBlocking), "cudaStreamCreate");
    const std::size_t T = static_cast<std::size_t>(settings_.horizon), N = static_cast<std::size_t>(settings_.samples);
    U_.resize(T + 1);
    U_new_.resize(T);
    xs_nom_.resize(T + 1);
    x_nom_.resize(1);
    costs_.resize(static_cast<std::size_t>(cost_arrays) * N);
    weights_.resize(static_cast<std::size_t>(cost_arrays) * N);
    fe_.resize(static_cast<std::size_t>(kMaxCandidates + 3));
    iteration_dev_.resize(1);
    d_in_.resize(1);
    d_out_.resize(1);
    first_.resize(1);
    check(cudaMemset(iteration_dev_.data(), 0, sizeof(std::uint32_t)), "cudaMemset(iteration)");
    check(cudaMemset(costs_.data(), 0, sizeof(S) * costs_.size()), "cudaMemset(costs)");
    check(cudaMemset(weights_.data(), 0, sizeof(S) * weights_.size()), "cudaMemset(weights)");
    check(cudaMemset(first_.data(), 0, sizeof(Control)), "cudaMemset(first)");
    // Kernels write only the output fields that concern them; the rest keeps these defaults.
    const Output out0{};
    const Input in0{};
    check(cudaMemcpy(d_out_.data(), &out0, sizeof(Output), cudaMemcpyHostToDevice), "initialise output");
    check(cudaMemcpy(d_in_.data(), &in0, sizeof(Input), cudaMemcpyHostToDevice), "initialise input");
    h_out_[0] = out0;
    set_control_sequence(std::vector<Control>(T, Control::Zero()));
    upload_nominal(State::Zero());
    protect(U_.data(), sizeof(Control) * U_.size());
    protect(x_nom_.data(), sizeof(State));
    protect(iteration_dev_.data(), sizeof(std::uint32_t));
    protect(costs_.data(), sizeof(S) * costs_.size());
    protect(weights_.data(), sizeof(S) * weights_.size());
  }
  GpuSamplerCore(const GpuSamplerCore&) = delete;
  GpuSamplerCore& operator=(const GpuSamplerCore&) = delete;
  ~GpuSamplerCore() {
    if (graph_exec_) cudaGraphExecDestroy(graph_exec_);
    if (stream_) cudaStreamDestroy(stream_);
  }

  const SettingsType& settings() const { return settings_; }
  /// Changes the settings between steps (as SamplerCore::set_settings; validated, and the
  /// controller is unchanged when it throws). The device buffers are sized at construction, so the
  /// sizes (samples, horizon; RMPPI: candidates, candidate_samples) must stay: a change of size
  /// throws std::invalid_argument (construct a new controller). U is clamped to the new box and
  /// the new shift_fill is uploaded; the graph is re-captured at the next step.
  void set_settings(const SettingsType& settings) {
    SamplerConstants<S, M::kNU> consts = rmppi::detail::make_constants(model_, settings);  // validates
    if (settings.samples != settings_.samples || settings.horizon != settings_.horizon)
      throw std::invalid_argument("GPU controller set_settings: samples/horizon = " + std::to_string(settings.samples) + "/" +
                                  std::to_string(settings.horizon) + ", expected the sizes of construction " +
                                  std::to_string(settings_.samples) + "/" + std::to_string(settings_.horizon) +
                                  " (device buffers are allocated once; construct a new controller)");
    check_sizes(settings);
    std::vector<Control> h(static_cast<std::size_t>(settings.horizon) + 1);
    check(cudaMemcpy(h.data(), U_.data(), sizeof(Control) * (h.size() - 1), cudaMemcpyDeviceToHost), "download U");
    for (std::size_t t = 0; t + 1 < h.size(); ++t) h[t] = clamp_box(h[t], consts);
    h.back() = clamp_box(settings.shift_fill, consts);
    check(cudaMemcpy(U_.data(), h.data(), sizeof(Control) * h.size(), cudaMemcpyHostToDevice), "upload U");
    settings_ = settings;
    consts_ = consts;
    invalidate_graph();
  }
  const GpuSettings& gpu_settings() const { return gpu_; }
  const M& model() const { return model_; }
  const C& cost() const { return cost_; }
  /// Replaces the cost (e.g. a moved reference); the graph is re-captured at the next step.
  void set_cost(const C& cost) {
    cost_ = cost;
    invalidate_graph();
  }
  const SamplerConstants<S, M::kNU>& constants() const { return consts_; }
  std::uint64_t iteration() const { return iteration_; }

  /// Downloads U (T controls).
  std::vector<Control> control_sequence() const {
    std::vector<Control> U(static_cast<std::size_t>(settings_.horizon));
    check(cudaMemcpy(U.data(), U_.data(), sizeof(Control) * U.size(), cudaMemcpyDeviceToHost), "download U");
    return U;
  }
  /// Uploads U (clamped to the box; T controls) and the shift fill behind it.
  void set_control_sequence(const std::vector<Control>& U) {
    // Validated whole before the upload: a refused sequence leaves U unchanged.
    if (U.size() != static_cast<std::size_t>(settings_.horizon))
      throw std::invalid_argument("set_control_sequence: got " + std::to_string(U.size()) + " controls, expected horizon = " +
                                  std::to_string(settings_.horizon));
    std::vector<Control> h(U.size() + 1);
    for (std::size_t t = 0; t < U.size(); ++t) {
      if (!U[t].allFinite())
        throw std::invalid_argument("set_control_sequence: control " + std::to_string(t) + " is not finite");
      h[t] = clamp_box(U[t], consts_);
    }
    h.back() = clamp_box(settings_.shift_fill, consts_);
    check(cudaMemcpy(U_.data(), h.data(), sizeof(Control) * h.size(), cudaMemcpyHostToDevice), "upload U");
  }

 protected:
  int T() const { return settings_.horizon; }
  int N() const { return settings_.samples; }
  /// Sizes beyond samples and horizon that set_settings may not change (RMPPI's candidates).
  void check_sizes(const SettingsType& settings) const {
    if constexpr (requires { settings.candidates; }) {
      if (settings.candidates != settings_.candidates || settings.candidate_samples != settings_.candidate_samples)
        throw std::invalid_argument("GPU controller set_settings: candidates/candidate_samples = " +
                                    std::to_string(settings.candidates) + "/" + std::to_string(settings.candidate_samples) +
                                    ", expected the sizes of construction " + std::to_string(settings_.candidates) + "/" +
                                    std::to_string(settings_.candidate_samples) + " (construct a new controller)");
    }
  }
  SamplerConstants<S, M::kNU> constants_for(std::uint32_t stream) const {
    SamplerConstants<S, M::kNU> c = consts_;
    c.key.stream = stream;
    return c;
  }
  int rollout_blocks(int n) const { return (n + gpu_.rollout_block - 1) / gpu_.rollout_block; }
  void upload_nominal(const State& x) {
    rmppi::detail::require_finite_input(x, "nominal state");
    check(cudaMemcpy(x_nom_.data(), &x, sizeof(State), cudaMemcpyHostToDevice), "upload x_nom");
  }
  /// Adds a device region to the per-step snapshot (restored when a step fails).
  void protect(void* live, std::size_t bytes) {
    if (bytes == 0) return;
    Snapshot r;
    r.live = live;
    r.bytes = bytes;
    r.backup.resize(bytes);
    snapshots_.push_back(std::move(r));
    invalidate_graph();
  }
  State download_nominal() const {
    State x;
    check(cudaMemcpy(&x, x_nom_.data(), sizeof(State), cudaMemcpyDeviceToHost), "download x_nom");
    return x;
  }
  void invalidate_graph() {
    if (graph_exec_) cudaGraphExecDestroy(graph_exec_);
    graph_exec_ = nullptr;
  }

  /// One iteration: input copy, the controller's kernels (enqueue(stream)), output copy; through
  /// the captured graph when enabled. Returns the output (pinned host memory).
  /// Strong guarantee: see the header comment (snapshot, check, rollback).
  template <class Enqueue>
  const Output& run(const State& x, bool propagate, Enqueue&& enqueue) {
    // A launched step cannot be cancelled (kernels run to completion), so the interrupt hook is
    // polled before the launch: a loop of GPU steps stops within one step.
    throw_if_interrupted("GPU controller step");
    if (!x.allFinite()) {
      std::string v;
      for (int i = 0; i < M::kNX; ++i) v += (i ? ", " : "") + std::to_string(double(x(i)));
      throw std::invalid_argument("GPU controller step: the state (" + v + ") is not finite");
    }
    h_in_[0].x = x;
    h_in_[0].propagate = propagate ? 1 : 0;
    const Output previous = h_out_[0];
    auto chain = [&]() {
      for (auto& r : snapshots_)
        check(cudaMemcpyAsync(r.backup.data(), r.live, r.bytes, cudaMemcpyDeviceToDevice, stream_), "snapshot");
      check(cudaMemcpyAsync(d_in_.data(), h_in_.data(), sizeof(Input), cudaMemcpyHostToDevice, stream_), "copy input");
      enqueue(stream_);
      check(cudaGetLastError(), "kernel launch");
      check(cudaMemcpyAsync(h_out_.data(), d_out_.data(), sizeof(Output), cudaMemcpyDeviceToHost, stream_), "copy output");
      check(cudaMemcpyAsync(h_next_nominal_.data(), x_nom_.data(), sizeof(State), cudaMemcpyDeviceToHost, stream_),
            "copy next nominal");
    };
    if (gpu_.use_graph) {
      if (!graph_exec_) {
        cudaGraph_t graph = nullptr;
        check(cudaStreamBeginCapture(stream_, cudaStreamCaptureModeThreadLocal), "cudaStreamBeginCapture");
        chain();
        check(cudaStreamEndCapture(stream_, &graph), "cudaStreamEndCapture");
        const cudaError_t e = cudaGraphInstantiate(&graph_exec_, graph, 0);
        cudaGraphDestroy(graph);
        check(e, "cudaGraphInstantiate");
      }
      check(cudaGraphLaunch(graph_exec_, stream_), "cudaGraphLaunch");
    } else {
      chain();
    }
    check(cudaStreamSynchronize(stream_), "step (kernels)");
    std::string failure;
    if (!h_out_[0].feedback_ok)
      failure = "the feedback provider's update failed (iLQG: Quu not positive definite along the nominal trajectory)";
    else if (!h_out_[0].u_applied.allFinite())
      failure = "the applied control is not finite (model or feedback returned NaN/inf)";
    else if (!h_out_[0].x_nominal.allFinite() || !h_next_nominal_[0].allFinite())
      failure = "the nominal state is not finite (the model returned NaN/inf on the nominal trajectory)";
    if (!failure.empty()) {
      for (auto& r : snapshots_)
        check(cudaMemcpyAsync(r.live, r.backup.data(), r.bytes, cudaMemcpyDeviceToDevice, stream_), "rollback");
      check(cudaStreamSynchronize(stream_), "rollback");
      h_out_[0] = previous;
      throw std::runtime_error("GPU controller step: " + failure + "; the controller is unchanged");
    }
    ++iteration_;
    return h_out_[0];
  }

  static Report base_report(const Output& o) {
    Report r;
    r.u_applied = o.u_applied;
    r.x_nominal = o.x_nominal;
    return r;
  }

  M model_;
  C cost_;
  SettingsType settings_;
  GpuSettings gpu_;
  SamplerConstants<S, M::kNU> consts_;
  cudaStream_t stream_ = nullptr;
  cudaGraphExec_t graph_exec_ = nullptr;
  DeviceBuffer<Control> U_, U_new_, first_;
  DeviceBuffer<State> xs_nom_, x_nom_;
  DeviceBuffer<S> costs_, weights_;
  DeviceBuffer<FreeEnergy<S>> fe_;
  DeviceBuffer<std::uint32_t> iteration_dev_;
  DeviceBuffer<Input> d_in_;
  DeviceBuffer<Output> d_out_;
  PinnedBuffer<Input> h_in_;
  PinnedBuffer<Output> h_out_;
  PinnedBuffer<State> h_next_nominal_{1};  // x* after the step, checked before the step is kept
  std::uint64_t iteration_ = 0;
  /// A device region the step may change and its copy from the head of the step.
  struct Snapshot {
    void* live = nullptr;
    std::size_t bytes = 0;
    DeviceBuffer<unsigned char> backup;
  };
  std::vector<Snapshot> snapshots_;

  /// Downloads the total costs of pass `slot` (PassSlot) of the last step: N values. The controllers
  /// expose them under names (last_costs(), last_real_costs(), ...), copied on demand.
  std::vector<S> download_costs(int slot) const { return download_array(costs_, slot); }
  /// Downloads the normalised weights of pass `slot` (where the step computed them).
  std::vector<S> download_weights(int slot) const { return download_array(weights_, slot); }

 private:
  std::vector<S> download_array(const DeviceBuffer<S>& b, int array) const {
    const std::size_t n = static_cast<std::size_t>(N());
    if (array < 0 || (static_cast<std::size_t>(array) + 1) * n > b.size())
      throw std::invalid_argument("GPU controller: cost array " + std::to_string(array) + " does not exist");
    std::vector<S> h(n);
    check(cudaMemcpy(h.data(), b.data() + static_cast<std::size_t>(array) * n, sizeof(S) * n, cudaMemcpyDeviceToHost),
          "download costs");
    return h;
  }
};

/// MPPI on the GPU.
template <RolloutModel M, class C>
  requires RolloutCost<C, M>
class GpuMppi : public GpuSamplerCore<M, C, MppiSettings<typename M::Scalar, M::kNU>> {
  using Base = GpuSamplerCore<M, C, MppiSettings<typename M::Scalar, M::kNU>>;

 public:
  using typename Base::Report;
  using typename Base::S;
  using typename Base::SettingsType;
  using typename Base::State;

  GpuMppi(const M& model, const C& cost, const SettingsType& settings, const GpuSettings& gpu = {})
      : Base(model, cost, settings, gpu, 1) {}

  /// Total costs of the last pass (as Mppi::last_costs, copied from the device).
  std::vector<S> last_costs() const { return this->download_costs(PassSlot::kMppi); }
  /// Their normalised weights (as Mppi::last_weights).
  std::vector<S> last_weights() const { return this->download_weights(PassSlot::kMppi); }

  /// One iteration at x, apply U[0], shift (as Mppi::step).
  Report step(const State& x) {
    const auto& o = this->run(x, false, [this](cudaStream_t s) { enqueue(s); });
    Report r = Base::base_report(o);
    const FreeEnergy<S>& f = o.free_energy[PassSlot::kMppi];
    complete_report(this->model_, this->settings_, x, f, f, f.effective_samples, f.value,
                    S(1), r);
    return r;
  }

 private:
  void enqueue(cudaStream_t s) {
    const int T = this->T(), N = this->N();
    const auto c = this->constants_for(0);
    open_loop_kernel<<<this->rollout_blocks(N), this->gpu_.rollout_block, 0, s>>>(
        this->model_, this->cost_, c, this->iteration_dev_.data(), &this->d_in_.data()->x,
        static_cast<const State*>(nullptr), this->U_.data(), T, N, this->costs_.data());
    free_energy_kernel<<<1, this->gpu_.reduction_block, 0, s>>>(this->costs_.data(), N, N, this->settings_.lambda,
                                                                 this->fe_.data(), this->weights_.data(), 1u);
    weighted_update_kernel<<<T, this->gpu_.reduction_block, 0, s>>>(
        c, this->iteration_dev_.data(), this->U_.data(), this->weights_.data(),
        static_cast<const FreeEnergy<S>*>(nullptr), static_cast<const S*>(nullptr), T, N, this->U_new_.data(),
        static_cast<typename Base::Control*>(nullptr));
    mppi_finalize_kernel<<<1, 128, 0, s>>>(c, this->iteration_dev_.data(), this->d_in_.data(), this->U_.data(),
                                          this->U_new_.data(), T, this->fe_.data(), this->d_out_.data());
  }
};

/// Tube-MPPI on the GPU.
template <RolloutModel M, class C, class P>
  requires RolloutCost<C, M> && GpuFeedbackProvider<P, M>
class GpuTubeMppi : public GpuSamplerCore<M, C, TubeMppiSettings<typename M::Scalar, M::kNU>> {
  using Base = GpuSamplerCore<M, C, TubeMppiSettings<typename M::Scalar, M::kNU>>;

 public:
  using typename Base::Output;
  using typename Base::Report;
  using typename Base::S;
  using typename Base::SettingsType;
  using typename Base::State;

  GpuTubeMppi(const M& model, const C& cost, const SettingsType& settings, P provider = P{}, const GpuSettings& gpu = {})
      : Base(model, cost, settings, gpu, 2), provider_(std::move(provider)) {
    provider_.allocate(settings.horizon);
  }

  P& provider() { return provider_; }
  /// Total costs of the last pass from the nominal state (as TubeMppi::last_costs).
  std::vector<S> last_costs() const { return this->download_costs(PassSlot::kTubeNominal); }
  /// Total costs of the last pass from the real state, same noise (as TubeMppi::last_real_costs).
  std::vector<S> last_real_costs() const { return this->download_costs(PassSlot::kTubeReal); }
  /// Normalised weights of the nominal pass and of the real pass; U took the real ones when the
  /// step reported nominal_reset (TubeMppi::last_weights holds whichever updated U).
  std::vector<S> last_nominal_weights() const { return this->download_weights(PassSlot::kTubeNominal); }
  std::vector<S> last_real_weights() const { return this->download_weights(PassSlot::kTubeReal); }
  State nominal_state() const { return this->download_nominal(); }
  void set_nominal_state(const State& x) {
    this->upload_nominal(x);
    initialised_ = true;
  }

  /// One Tube-MPPI iteration; strong guarantee (header comment).
  Report step(const State& x) {
    rmppi::detail::require_finite_input(x, "measured state");
    const bool first = !initialised_;
    State saved = State::Zero();
    if (first) {  // first step: x* = x (a copy outside the iteration), undone if the step fails
      saved = this->download_nominal();
      this->upload_nominal(x);
    }
    const Output* out = nullptr;
    try {
      out = &this->run(x, false, [this](cudaStream_t s) { enqueue(s); });
    } catch (...) {
      if (first) this->upload_nominal(saved);
      throw;
    }
    initialised_ = true;
    const auto& o = *out;
    Report r = Base::base_report(o);
    const FreeEnergy<S>&f_nom = o.free_energy[PassSlot::kTubeNominal], &f_real = o.free_energy[PassSlot::kTubeReal];
    r.nominal_reset = o.nominal_reset != 0;
    const FreeEnergy<S>& f_used = r.nominal_reset ? f_real : f_nom;
    complete_report(this->model_, this->settings_, x, f_real, f_nom, f_used.effective_samples, f_used.value,
                    S(1), r);
    return r;
  }

 private:
  void enqueue(cudaStream_t s) {
    const int T = this->T(), N = this->N();
    const auto c = this->constants_for(0);
    open_loop_kernel<<<this->rollout_blocks(N), this->gpu_.rollout_block, 0, s>>>(
        this->model_, this->cost_, c, this->iteration_dev_.data(), this->x_nom_.data(), &this->d_in_.data()->x,
        this->U_.data(), T, N, this->costs_.data());
    free_energy_kernel<<<2, this->gpu_.reduction_block, 0, s>>>(this->costs_.data(), N, N, this->settings_.lambda,
                                                                 this->fe_.data(), this->weights_.data(), 3u);
    weighted_update_kernel<<<T, this->gpu_.reduction_block, 0, s>>>(
        c, this->iteration_dev_.data(), this->U_.data(), this->weights_.data(), this->fe_.data(),
        static_cast<const S*>(nullptr), T, N, this->U_new_.data(), static_cast<typename Base::Control*>(nullptr));
    tube_finalize_kernel<<<1, 32, 0, s>>>(this->model_, provider_.view(), c, this->iteration_dev_.data(),
                                         this->d_in_.data(), this->x_nom_.data(), this->xs_nom_.data(), this->U_.data(),
                                         this->U_new_.data(), T, this->fe_.data(), this->d_out_.data());
  }

  P provider_;
  bool initialised_ = false;
};

/// Robust MPPI on the GPU (Algorithms 1-3). last_candidate_costs(): R x Nc.
template <RolloutModel M, class C, class P>
  requires RolloutCost<C, M> && GpuFeedbackProvider<P, M>
class GpuRmppi : public GpuSamplerCore<M, C, RmppiSettings<typename M::Scalar, M::kNU>> {
  using Base = GpuSamplerCore<M, C, RmppiSettings<typename M::Scalar, M::kNU>>;

 public:
  using typename Base::Output;
  using typename Base::Report;
  using typename Base::S;
  using typename Base::SettingsType;
  using typename Base::State;

  GpuRmppi(const M& model, const C& cost, const SettingsType& settings, P provider = P{}, const GpuSettings& gpu = {})
      : Base(model, cost, settings, gpu, 3), provider_(std::move(provider)) {
    if (settings.candidates > kMaxCandidates)
      throw std::invalid_argument("GpuRmppi: candidates = " + std::to_string(settings.candidates) + ", expected <= " +
                                  std::to_string(kMaxCandidates));
    provider_.allocate(settings.horizon);
    const std::size_t n = static_cast<std::size_t>(settings.candidates * settings.candidate_samples);
    candidate_costs_.resize(n);
    contraction_.resize(static_cast<std::size_t>(settings.samples));
    lr_gap_.resize(static_cast<std::size_t>(settings.samples));
    check(cudaMemset(candidate_costs_.data(), 0, sizeof(S) * n), "cudaMemset(candidate costs)");
    check(cudaMemset(contraction_.data(), 0, sizeof(S) * contraction_.size()), "cudaMemset(contraction)");
    check(cudaMemset(lr_gap_.data(), 0, sizeof(S) * lr_gap_.size()), "cudaMemset(likelihood-ratio gaps)");
    this->protect(candidate_costs_.data(), sizeof(S) * n);
    this->protect(contraction_.data(), sizeof(S) * contraction_.size());
    this->protect(lr_gap_.data(), sizeof(S) * lr_gap_.size());
  }

  P& provider() { return provider_; }
  /// S^real of the last step: the augmented rollouts' real-system costs (Algorithm 2).
  std::vector<S> last_real_costs() const { return this->download_costs(PassSlot::kRmppiReal); }
  /// S^nom of the last step: Lemma 1's mixed cost, whose weights update U.
  std::vector<S> last_nominal_costs() const { return this->download_costs(PassSlot::kRmppiNominal); }
  /// The nominal system's open-loop costs with the likelihood-ratio term (same noise): F_MC(x*) as in
  /// Algorithm 3.
  std::vector<S> last_open_loop_costs() const { return this->download_costs(PassSlot::kRmppiOpenLoop); }
  /// The augmented rollouts' likelihood-ratio gaps of the last step (AugmentedCosts::likelihood_ratio_gap).
  std::vector<S> last_likelihood_ratio_gaps() const {
    std::vector<S> h(lr_gap_.size());
    check(cudaMemcpy(h.data(), lr_gap_.data(), sizeof(S) * h.size(), cudaMemcpyDeviceToHost),
          "download likelihood-ratio gaps");
    return h;
  }
  /// StepReport::likelihood_ratio_gap of the last step (the report leaves it NaN: two downloads of N
  /// values per step would cost more than the rest of the report), by the CPU's function.
  S last_likelihood_ratio_gap() const {
    const std::vector<S> costs = last_open_loop_costs(), gaps = last_likelihood_ratio_gaps();
    return weighted_likelihood_ratio_gap(costs.data(), gaps.data(), this->N(), this->settings_.lambda);
  }
  /// Weights of S^real (they give the applied control's noise term) and of S^nom (they update U; as
  /// Rmppi::last_weights).
  std::vector<S> last_real_weights() const { return this->download_weights(PassSlot::kRmppiReal); }
  std::vector<S> last_weights() const { return this->download_weights(PassSlot::kRmppiNominal); }
  State nominal_state() const { return this->download_nominal(); }
  /// Sets x* (and skips the next nominal state propagation, as on the first call).
  void set_nominal_state(const State& x) {
    this->upload_nominal(x);
    initialised_ = true;
    skip_propagation_ = true;
  }
  S gamma_estimate() const { return gamma_estimate_; }
  /// The candidate free energies F_0..F_{R-1} of the last propagation.
  std::vector<S> last_candidate_free_energies() const {
    const auto& o = this->h_out_[0];
    return std::vector<S>(o.candidate_free_energies, o.candidate_free_energies + this->settings_.candidates);
  }
  std::vector<S> last_candidate_costs() const {
    std::vector<S> h(candidate_costs_.size());
    check(cudaMemcpy(h.data(), candidate_costs_.data(), sizeof(S) * h.size(), cudaMemcpyDeviceToHost),
          "download candidate costs");
    return h;
  }

  /// One RMPPI iteration; strong guarantee (header comment).
  Report step(const State& x) {
    rmppi::detail::require_finite_input(x, "measured state");
    const bool first = !initialised_;
    State saved = State::Zero();
    if (first) {  // first step: x* = x, no propagation; undone if the step fails
      saved = this->download_nominal();
      this->upload_nominal(x);
    }
    const bool propagate = !first && !skip_propagation_;
    const Output* out = nullptr;
    try {
      out = &this->run(x, propagate, [this](cudaStream_t s) { enqueue(s); });
    } catch (...) {
      if (first) this->upload_nominal(saved);
      throw;
    }
    initialised_ = true;
    skip_propagation_ = false;
    const auto& o = *out;
    Report r = Base::base_report(o);
    r.candidate = o.candidate;
    r.nominal_reset = o.nominal_reset != 0;
    const FreeEnergy<S>&f_real = o.free_energy[PassSlot::kRmppiReal], &f_mixed = o.free_energy[PassSlot::kRmppiNominal],
                       &f_nom = o.free_energy[PassSlot::kRmppiOpenLoop];
    if (o.contraction >= S(0) && std::isfinite(double(o.contraction))) gamma_estimate_ = o.contraction;
    complete_report(this->model_, this->settings_, x, f_real, f_nom, f_mixed.effective_samples, f_nom.value,
                    gamma_estimate_, r);
    r.likelihood_ratio_gap = std::numeric_limits<S>::quiet_NaN();  // last_likelihood_ratio_gap() on demand
    return r;
  }

 private:
  void enqueue(cudaStream_t s) {
    const int T = this->T(), N = this->N(), R = this->settings_.candidates, Nc = this->settings_.candidate_samples;
    const auto c0 = this->constants_for(0), c1 = this->constants_for(1);
    const auto view = provider_.view();
    FreeEnergy<S>* fe_cand = this->fe_.data() + 3;
    candidate_kernel<<<this->rollout_blocks(R * Nc), this->gpu_.rollout_block, 0, s>>>(
        this->model_, this->cost_, c1, this->iteration_dev_.data(), this->d_in_.data(), this->x_nom_.data(),
        this->U_.data(), T, R, Nc, candidate_costs_.data());
    free_energy_kernel<<<R, this->gpu_.reduction_block, 0, s>>>(candidate_costs_.data(), Nc, Nc, this->settings_.lambda,
                                                                 fe_cand, static_cast<S*>(nullptr), 0u);
    rmppi_prepare_kernel<<<1, 32, 0, s>>>(this->model_, view, c0, this->d_in_.data(), fe_cand, R, this->x_nom_.data(),
                                         this->xs_nom_.data(), this->U_.data(), T, this->d_out_.data());
    launch_augmented(s, view, c0);
    free_energy_kernel<<<3, this->gpu_.reduction_block, 0, s>>>(this->costs_.data(), N, N, this->settings_.lambda,
                                                                 this->fe_.data(), this->weights_.data(), 3u);
    // U_new from the nominal (mixed) weights; sum_n w^real_n eps^n_0 for the applied control.
    weighted_update_kernel<<<T, this->gpu_.reduction_block, 0, s>>>(
        c0, this->iteration_dev_.data(), this->U_.data(), this->weights_.data() + PassSlot::kRmppiNominal * N,
        static_cast<const FreeEnergy<S>*>(nullptr), this->weights_.data() + PassSlot::kRmppiReal * N, T, N, this->U_new_.data(), this->first_.data());
    rmppi_finalize_kernel<M><<<1, this->gpu_.reduction_block, 0, s>>>(
        view, c0, this->iteration_dev_.data(), this->d_in_.data(), this->x_nom_.data(), this->U_.data(),
        this->U_new_.data(), this->first_.data(), T, N, contraction_.data(), this->fe_.data(), this->d_out_.data());
  }

  template <class View>
  void launch_augmented(cudaStream_t s, const View& view, const SamplerConstants<S, M::kNU>& c0) {
    const int T = this->T(), N = this->N();
    using FB = std::decay_t<decltype(view.feedback())>;
    if constexpr (GroupableFeedback<FB>) {
      const int G = this->gpu_.ccm_group_size;
      auto grouped = [&](auto g) {
        constexpr int kG = decltype(g)::value;
        augmented_group_kernel<kG><<<this->rollout_blocks(N * kG), this->gpu_.rollout_block, 0, s>>>(
            this->model_, this->cost_, view, c0, this->iteration_dev_.data(), this->d_in_.data(), this->x_nom_.data(),
            this->U_.data(), T, N, this->costs_.data(), contraction_.data(), lr_gap_.data());
      };
      if (G == 4) return grouped(std::integral_constant<int, 4>{});
      if (G == 8) return grouped(std::integral_constant<int, 8>{});
      if (G == 16) return grouped(std::integral_constant<int, 16>{});
    }
    augmented_kernel<<<this->rollout_blocks(N), this->gpu_.rollout_block, 0, s>>>(
        this->model_, this->cost_, view, c0, this->iteration_dev_.data(), this->d_in_.data(), this->x_nom_.data(),
        this->U_.data(), T, N, this->costs_.data(), contraction_.data(), lr_gap_.data());
  }

  P provider_;
  bool initialised_ = false, skip_propagation_ = false;
  DeviceBuffer<S> candidate_costs_, contraction_, lr_gap_;
  S gamma_estimate_ = S(1);
};

}  // namespace ccmkit::rmppi::cuda
