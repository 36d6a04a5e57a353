#pragma once
// The GPU counterpart of LqrTrackingProvider (lqr_feedback.hpp): a feedback provider for
// rmppi::cuda::GpuTubeMppi / GpuRmppi (rmppi/cuda/gpu_controllers.cuh) that recomputes the LQR
// tracking gains on the device along the nominal trajectory before every sampling pass.
//
// View::update() runs in ONE device thread (the controllers' end-of-step / prepare kernel) and is
// lqr_tracking_gains() of lqr_feedback.hpp, the very function the CPU provider calls: the same
// central differences of the controller model (finite_difference_jacobians, in double), the same
// ilqg::tracking_gain_recursion through the same FiniteDifferenceModel adapter, the same gains cast
// to the model's scalar, and zero gains for the pass when the nominal trajectory is not finite or
// the recursion breaks down. Like the CPU provider (whose update cannot fail) update() then still
// returns true: the controller goes on without feedback for that pass instead of throwing. The
// rollouts apply the gains through the same GainScheduleView (heading error wrapped to [-pi, pi)).
//
// Device memory: T gains (M's scalar) and T double matrices of scratch for the recursion, allocated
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
  using Weights = LqrWeights<NX, NU>;

  /// The trivially copyable part the kernels receive.
  struct View {
    M model;
    Weights w;
    Gain* gains;
    Work* work;
    int horizon;
    int heading_index;

    /// xs: T + 1 nominal states, us: T nominal controls (device memory); one thread.
    __device__ bool update(const State* xs, const Control* us, int T) const {
      // T is the controller's horizon, for which allocate() was called; anything else is a bug in
      // the caller, reported through the controller's feedback_ok check.
      if (T != horizon || gains == nullptr) return false;
      lqr_tracking_gains(model, w, xs, us, T, work, gains);  // false: zero gains for this pass
      return true;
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
    rmppi::cuda::check(cudaMemset(gains_.data(), 0, sizeof(Gain) * n), "cudaMemset(LQR gains)");
    rmppi::cuda::check(cudaMemset(work_.data(), 0, sizeof(Work) * n), "cudaMemset(LQR work)");
  }
  View view() const {
    return View{model_, w_, const_cast<Gain*>(gains_.data()), const_cast<Work*>(work_.data()), static_cast<int>(gains_.size()),
                heading_index_};
  }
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
};

}  // namespace ccmkit::racing
