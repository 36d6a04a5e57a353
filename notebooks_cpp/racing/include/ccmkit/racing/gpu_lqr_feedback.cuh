#pragma once
// The GPU counterpart of LqrTrackingProvider (lqr_feedback.hpp): a feedback provider for
// rmppi::cuda::GpuTubeMppi / GpuRmppi (rmppi/cuda/gpu_controllers.cuh) that recomputes the LQR
// tracking gains on the device along the nominal trajectory before every sampling pass.
//
// The update is lqr_feedback.hpp's, in its phases: 0 (inputs finite), 1 (the central differences of
// the controller model, T (NX + NU) independent items: one per nominal point and Jacobian column,
// in double), 2 (ilqg::tracking_gain_recursion over those Jacobians, sequential in time; the gains
// cast to the model's scalar; zero gains for the pass when anything is not finite or the recursion
// breaks down). Three ways to run it, with the same results:
//   - View::update(): all phases in the ONE device thread that rmppi's controllers call it from
//     (their end-of-step / prepare kernel: the GpuFeedbackProvider interface of rmppi/feedback.hpp).
//     This is what the race runs today: 28.7 ms per step at 2048 x 100 on an H100 (README).
//   - View::update_block(): the same phases by every thread of one block (phase 1 shared out over
//     the block's threads, phase 2 in thread 0, __syncthreads between): for a controller kernel
//     launched with a block of threads. rmppi's kernels are launched with one working thread, so
//     they cannot use it yet (the hook rmppi lacks: README, "GPU back end").
//   - update_async(xs, us, T, stream): phase 1 as a kernel of T (NX + NU) threads, then phases 0 and
//     2 in a one-thread kernel, on a stream (host launch; the test compares it with the CPU provider).
// Like the CPU provider (whose update cannot fail) update() still returns true when the gains are
// zero: the controller goes on without feedback for that pass instead of throwing. The rollouts
// apply the gains through the same GainScheduleView (heading error wrapped to [-pi, pi)).
//
// Device memory: T gains (M's scalar), T Jacobian pairs and T double matrices of scratch, allocated
// once by allocate(T). The model travels by value inside the view (kernel parameter): NeuralCarModel
// <float> is about 5.7 KB, so a kernel taking model and view uses about 13 KB of the 32 KB of kernel
// parameters that CUDA >= 12.1 allows on Volta and later.

#include <cuda_runtime.h>

#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

#include "ccmkit/racing/lqr_feedback.hpp"
#include "ccmkit/rmppi/cuda/device_memory.cuh"

namespace ccmkit::racing {

template <class M>
class GpuLqrTrackingProvider {
 public:
  using S = typename M::Scalar;
  static constexpr int NX = M::kNX;
  static constexpr int NU = M::kNU;
  using State = typename M::State;
  using Control = typename M::Control;
  using Gain = Mat<S, NU, NX>;
  using Work = Mat<double, NU, NX>;
  using Jac = LqrJacobians<NX, NU>;
  using Weights = LqrWeights<NX, NU>;
  static constexpr int kItemsPerStep = NX + NU;  // phase 1 items per nominal point

  /// The trivially copyable part the kernels receive.
  struct View {
    M model;
    Weights w;
    Gain* gains;
    Work* work;
    Jac* jac;
    int horizon;
    int heading_index;

    /// xs: T + 1 nominal states, us: T nominal controls (device memory); one thread.
    __device__ bool update(const State* xs, const Control* us, int T) const {
      // T is the controller's horizon, for which allocate() was called; anything else is a bug in
      // the caller, reported through the controller's feedback_ok check.
      if (T != horizon || gains == nullptr) return false;
      lqr_tracking_gains(model, w, xs, us, T, jac, work, gains);  // false: zero gains for this pass
      return true;
    }
    /// The same update by every thread of the calling block (all must call it; none may return
    /// early): phase 1 over the block's threads, phases 0 and 2 in thread 0.
    __device__ bool update_block(const State* xs, const Control* us, int T) const {
      if (T != horizon || gains == nullptr) return false;  // uniform over the block
      for (int i = static_cast<int>(threadIdx.x); i < T * kItemsPerStep; i += static_cast<int>(blockDim.x))
        lqr_linearise_item(model, w, xs, us, i, jac);  // a non-finite input gives non-finite items, caught in phase 0
      __syncthreads();
      if (threadIdx.x == 0) recursion(xs, us, T);
      __syncthreads();
      return true;
    }
    /// Phases 0 and 2 (one thread), after phase 1.
    __device__ void recursion(const State* xs, const Control* us, int T) const {
      if (lqr_inputs_finite<M>(w, xs, us, T)) {
        lqr_gains_from_jacobians(model, w, xs, us, T, jac, work, gains);
      } else {
        for (int t = 0; t < T; ++t) gains[t] = Gain::Zero();
      }
    }
    CCMKIT_HD GainScheduleView<S, NX, NU> feedback() const {
      GainScheduleView<S, NX, NU> v;
      v.gains = gains;
      v.horizon = horizon;
      v.heading_index = heading_index;
      return v;
    }
  };

  GpuLqrTrackingProvider() = default;
  /// Throws std::invalid_argument as LqrTrackingProvider does (R positive definite, Q and Qf
  /// symmetric, positive finite-difference steps).
  GpuLqrTrackingProvider(const M& model, const Weights& w, int heading_index = 2)
      : model_(model), w_(w), heading_index_(heading_index) {
    validate_lqr_weights(w, "GpuLqrTrackingProvider");
  }
  /// Same model, weights and heading handling as a CPU provider.
  static GpuLqrTrackingProvider like(const LqrTrackingProvider<M>& cpu) {
    return GpuLqrTrackingProvider(cpu.model(), cpu.weights(), cpu.heading_index());
  }

  /// Device memory for a horizon T (called by the GPU controllers at construction); zero gains.
  void allocate(int T) {
    if (T < 1) throw std::invalid_argument("GpuLqrTrackingProvider: horizon " + std::to_string(T) + ", expected >= 1");
    const std::size_t n = static_cast<std::size_t>(T);
    gains_.resize(n);
    work_.resize(n);
    jac_.resize(n);
    rmppi::cuda::check(cudaMemset(gains_.data(), 0, sizeof(Gain) * n), "cudaMemset(LQR gains)");
    rmppi::cuda::check(cudaMemset(work_.data(), 0, sizeof(Work) * n), "cudaMemset(LQR work)");
    rmppi::cuda::check(cudaMemset(jac_.data(), 0, sizeof(Jac) * n), "cudaMemset(LQR Jacobians)");
  }
  View view() const {
    return View{model_, w_, const_cast<Gain*>(gains_.data()), const_cast<Work*>(work_.data()), const_cast<Jac*>(jac_.data()),
                static_cast<int>(gains_.size()), heading_index_};
  }
  /// The update parallel over the horizon from the host: phase 1 in T (NX + NU) threads, then the
  /// recursion in one, on `stream` (xs, us: device memory; asynchronous). std::invalid_argument
  /// unless T is the allocated horizon.
  void update_async(const State* xs, const Control* us, int T, cudaStream_t stream = nullptr) const;
  /// Downloads the gains of the last update (tests, plots; not part of an iteration).
  std::vector<Gain> gains() const {
    std::vector<Gain> h(gains_.size());
    if (!h.empty())
      rmppi::cuda::check(cudaMemcpy(h.data(), gains_.data(), sizeof(Gain) * h.size(), cudaMemcpyDeviceToHost),
                         "download LQR gains");
    return h;
  }
  const M& model() const { return model_; }
  const Weights& weights() const { return w_; }
  int heading_index() const { return heading_index_; }

 private:
  M model_{};
  Weights w_{};
  int heading_index_ = 2;
  rmppi::cuda::DeviceBuffer<Gain> gains_;
  rmppi::cuda::DeviceBuffer<Work> work_;
  rmppi::cuda::DeviceBuffer<Jac> jac_;
};

namespace detail {
template <class View, class State, class Control>
__global__ void lqr_linearise_kernel(View v, const State* xs, const Control* us, int T) {
  const int i = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x);
  if (i < T * (State::RowsAtCompileTime + Control::RowsAtCompileTime)) lqr_linearise_item(v.model, v.w, xs, us, i, v.jac);
}
template <class View, class State, class Control>
__global__ void lqr_recursion_kernel(View v, const State* xs, const Control* us, int T) {
  if (threadIdx.x == 0 && blockIdx.x == 0) v.recursion(xs, us, T);
}
}  // namespace detail

template <class M>
void GpuLqrTrackingProvider<M>::update_async(const State* xs, const Control* us, int T, cudaStream_t stream) const {
  if (T != static_cast<int>(gains_.size()) || T < 1)
    throw std::invalid_argument("GpuLqrTrackingProvider::update_async: T = " + std::to_string(T) + ", expected the allocated horizon " +
                                std::to_string(gains_.size()));
  constexpr int kBlock = 64;
  const int items = T * kItemsPerStep;
  const View v = view();
  detail::lqr_linearise_kernel<<<(items + kBlock - 1) / kBlock, kBlock, 0, stream>>>(v, xs, us, T);
  rmppi::cuda::check(cudaGetLastError(), "launch lqr_linearise_kernel");
  detail::lqr_recursion_kernel<<<1, 1, 0, stream>>>(v, xs, us, T);
  rmppi::cuda::check(cudaGetLastError(), "launch lqr_recursion_kernel");
}

}  // namespace ccmkit::racing
