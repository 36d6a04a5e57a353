#pragma once
// The "group of threads per sample" mapping of the CCM feedback: G lanes of one warp run the same
// rollout and share the geodesic's quadrature nodes (lane g evaluates nodes g, g + G, ...); the
// per-node sums are combined with warp shuffles and broadcast from the group's first lane, so all
// lanes hold bit-identical totals and take the same branches (no lane waits on another's data).
// Everything else of the rollout (dynamics, costs, Newton solve on the summed system) is done
// redundantly by the G lanes; lane 0 writes the results.

#include <cuda_runtime.h>

#include "ccmkit/ccm/geodesic.hpp"

namespace ccmkit::rmppi::cuda {

template <int G>
struct WarpNodeGroup {
  static_assert(G == 1 || G == 2 || G == 4 || G == 8 || G == 16 || G == 32, "G: a power of two <= 32");
  unsigned mask = 0xffffffffu;  ///< the group's lanes in the warp
  int lane = 0;                 ///< 0..G-1

  /// The group of the calling thread (groups are aligned blocks of G lanes).
  __device__ static WarpNodeGroup of_this_thread() {
    WarpNodeGroup g;
    const int warp_lane = static_cast<int>(threadIdx.x & 31u);
    g.lane = warp_lane % G;
    g.mask = G == 32 ? 0xffffffffu : (((1u << G) - 1u) << (warp_lane - g.lane));
    return g;
  }

  CCMKIT_HD int first() const { return lane; }
  CCMKIT_HD int stride() const { return G; }

  template <class S>
  CCMKIT_HD void sum(S* v, int n) const {
#ifdef __CUDA_ARCH__
    for (int i = 0; i < n; ++i) v[i] = reduce_(v[i], [](S a, S b) { return a + b; });
#else
    (void)v;
    (void)n;
#endif
  }
  template <class S>
  CCMKIT_HD S min(S v) const {
#ifdef __CUDA_ARCH__
    return reduce_(v, [](S a, S b) { return b < a ? b : a; });
#else
    return v;
#endif
  }
  template <class S>
  CCMKIT_HD S max(S v) const {
#ifdef __CUDA_ARCH__
    return reduce_(v, [](S a, S b) { return b > a ? b : a; });
#else
    return v;
#endif
  }
  CCMKIT_HD bool all(bool ok) const {
#ifdef __CUDA_ARCH__
    return __all_sync(mask, ok ? 1 : 0) != 0;
#else
    return ok;
#endif
  }

 private:
#ifdef __CUDA_ARCH__
  // Tree reduction within the G-lane segment, then the first lane's value to all: identical bits
  // on every lane whatever the order the butterfly would have summed in.
  template <class S, class Op>
  __device__ S reduce_(S v, Op op) const {
    for (int o = G / 2; o > 0; o >>= 1) v = op(v, __shfl_down_sync(mask, v, o, G));
    return __shfl_sync(mask, v, 0, G);
  }
#endif
};

/// A feedback law called with a node group: what the grouped rollout kernel passes to
/// augmented_rollout (the law keeps its per-rollout state; the group rides along).
template <class FB, class Group>
struct GroupedFeedback {
  using RolloutState = typename FB::RolloutState;
  const FB& fb;
  Group group;
  /// Cold start (what RolloutFeedback requires; the rollouts use the warm-started call below).
  template <class State, class Control>
  CCMKIT_HD Control operator()(int t, const State& x, const State& x_nom, const Control& u) const {
    RolloutState st{};
    return fb(t, x, x_nom, u, st, group);
  }
  template <class State, class Control>
  CCMKIT_HD Control operator()(int t, const State& x, const State& x_nom, const Control& u, RolloutState& st) const {
    return fb(t, x, x_nom, u, st, group);
  }
};

/// Feedback laws that accept a node group (the CCM feedback).
template <class FB>
concept GroupableFeedback = requires { typename FB::RolloutState; } &&
    requires(const FB& fb, typename FB::State x, typename FB::Control u, typename FB::RolloutState& st) {
      fb(0, x, x, u, st, ccm::SerialNodes{});
    };

}  // namespace ccmkit::rmppi::cuda
