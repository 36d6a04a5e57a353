#pragma once
// Kernels of the CUDA back end. Every per-rollout computation is the CCMKIT_HD code of
// sampling.hpp (open_loop_rollout, augmented_rollout, nominal_candidate, ...), the same the CPU
// controllers loop over; these kernels only map it onto threads and add the device reductions.
//
// Thread mapping: one thread per sampled rollout (a rollout is a sequential recursion over the
// horizon). Reductions over samples run in one block per cost array (free energies, weights) and
// one block per time step (the weighted noise sums); the noise is regenerated there from its
// Philox counter instead of being stored (cheaper than writing and re-reading N x T x NU values).
//
// The iteration index of the noise key is read from device memory (`iteration`), so a captured
// graph replays unchanged from step to step; the last kernel of a step increments it.

#include <cuda_runtime.h>

#include <cstdint>
#include <type_traits>

#include "ccmkit/rmppi/cuda/node_group.cuh"
#include "ccmkit/rmppi/sampling.hpp"

namespace ccmkit::rmppi::cuda {

inline constexpr int kMaxCandidates = 31;  ///< largest R the GPU RMPPI accepts

/// What the host writes before each step (pinned memory, one copy in).
template <class S, int NX>
struct StepInput {
  Vec<S, NX> x = Vec<S, NX>::Zero();  ///< measured real state
  int propagate = 0;                  ///< RMPPI: run the nominal state propagation this step
};

/// The sampling passes of a step, by name: the slot of each in StepOutput::free_energy and in the
/// controllers' cost and weight arrays (slot k holds samples [k N, (k + 1) N)).
struct PassSlot {
  static constexpr int kMppi = 0;          ///< MPPI: its one pass
  static constexpr int kTubeNominal = 0;   ///< Tube-MPPI: from the nominal state
  static constexpr int kTubeReal = 1;      ///< Tube-MPPI: from the real state (same noise)
  static constexpr int kRmppiReal = 0;     ///< RMPPI: S^real (augmented rollout, real system)
  static constexpr int kRmppiNominal = 1;  ///< RMPPI: S^nom, Lemma 1's mixed cost (updates U)
  static constexpr int kRmppiOpenLoop = 2; ///< RMPPI: the nominal system open loop
};

/// What the device writes at the end of each step: the one device-to-host copy of an iteration.
template <class S, int NX, int NU>
struct StepOutput {
  Vec<S, NU> u_applied = Vec<S, NU>::Zero();
  Vec<S, NX> x_nominal = Vec<S, NX>::Zero();
  /// One entry per sampling pass, indexed by PassSlot.
  FreeEnergy<S> free_energy[3];
  S contraction = S(-1);  ///< RMPPI: max over rollouts of the augmented-rollout contraction estimate
  int candidate = -1;
  int nominal_reset = 0;
  int feedback_ok = 1;    ///< 0: the feedback provider's update failed (e.g. Quu not positive definite)
  S candidate_free_energies[kMaxCandidates] = {};
};

namespace detail {

struct SumOp {
  template <class S>
  __device__ S operator()(S a, S b) const { return a + b; }
};
struct MinOp {
  template <class S>
  __device__ S operator()(S a, S b) const { return b < a ? b : a; }
};
struct MaxOp {
  template <class S>
  __device__ S operator()(S a, S b) const { return b > a ? b : a; }
};

template <class S, class Op>
__device__ inline S warp_reduce(S v, Op op) {
  for (int o = 16; o > 0; o >>= 1) v = op(v, __shfl_down_sync(0xffffffffu, v, o));
  return v;
}

/// Reduction over the block (blockDim.x a multiple of 32, <= 1024); every thread gets the result.
/// `shared` holds 32 values; the function ends with a barrier, so it can be reused at once.
template <class S, class Op>
__device__ inline S block_reduce(S v, S* shared, Op op, S identity) {
  const int lane = threadIdx.x & 31, warp = threadIdx.x >> 5;
  v = warp_reduce(v, op);
  if (lane == 0) shared[warp] = v;
  __syncthreads();
  const int warps = (blockDim.x + 31) >> 5;
  if (warp == 0) {
    S w = lane < warps ? shared[lane] : identity;
    w = warp_reduce(w, op);
    if (lane == 0) shared[0] = w;
  }
  __syncthreads();
  const S r = shared[0];
  __syncthreads();
  return r;
}

}  // namespace detail

/// Open-loop rollouts (MPPI; Tube-MPPI with a second start state): costs[n] from *x_first and,
/// when x_second is not null, costs[N + n] from *x_second with the same noise.
template <class M, class C>
__global__ void open_loop_kernel(M model, C cost, SamplerConstants<typename M::Scalar, M::kNU> c,
                                 const std::uint32_t* iteration, const typename M::State* x_first,
                                 const typename M::State* x_second, const typename M::Control* U, int T, int N,
                                 typename M::Scalar* costs) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  if (n >= N) return;
  c.key.iteration = *iteration;
  costs[n] = open_loop_rollout(model, cost, c, *x_first, U, T, n, nullptr).total;
  if (x_second != nullptr) costs[N + n] = open_loop_rollout(model, cost, c, *x_second, U, T, n, nullptr).total;
}

/// Algorithm 3's candidate rollouts: thread k = i * Nc + j rolls out candidate i with sample j of
/// the candidate stream, around U (i = 0) or the shifted sequence U + 1 (U[T] holds the fill).
template <class M, class C>
__global__ void candidate_kernel(M model, C cost, SamplerConstants<typename M::Scalar, M::kNU> c,
                                 const std::uint32_t* iteration, const StepInput<typename M::Scalar, M::kNX>* in,
                                 const typename M::State* x_nom, const typename M::Control* U, int T, int R, int Nc,
                                 typename M::Scalar* costs) {
  const int k = blockIdx.x * blockDim.x + threadIdx.x;
  if (k >= R * Nc || !in->propagate) return;
  c.key.iteration = *iteration;
  const int i = k / Nc, j = k % Nc;
  const typename M::State x_prop = model.step(*x_nom, clamp_box(U[0], c));
  const typename M::State p = nominal_candidate(*x_nom, x_prop, in->x, i, R);
  costs[k] = open_loop_rollout(model, cost, c, p, i == 0 ? U : U + 1, T, j, nullptr).total;
}

/// Algorithm 2's augmented rollouts: real (with feedback) and nominal systems per sample.
/// costs[n] = S^real, costs[N + n] = S^nom (mixed), costs[2N + n] = nominal open-loop total;
/// likelihood_ratio_gap[n] = the rollout's AugmentedCosts::likelihood_ratio_gap (Lemma 3).
template <class M, class C, class Provider>
__global__ void augmented_kernel(M model, C cost, Provider provider, SamplerConstants<typename M::Scalar, M::kNU> c,
                                 const std::uint32_t* iteration, const StepInput<typename M::Scalar, M::kNX>* in,
                                 const typename M::State* x_nom, const typename M::Control* U, int T, int N,
                                 typename M::Scalar* costs, typename M::Scalar* contraction,
                                 typename M::Scalar* likelihood_ratio_gap) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  if (n >= N) return;
  c.key.iteration = *iteration;
  const auto r = augmented_rollout(model, cost, provider.feedback(), c, in->x, *x_nom, U, T, n, nullptr);
  costs[n] = r.real;
  costs[N + n] = r.nominal;
  costs[2 * N + n] = r.nominal_open_loop;
  contraction[n] = r.contraction;
  likelihood_ratio_gap[n] = r.likelihood_ratio_gap;
}

/// The same with G lanes per sample sharing each geodesic's quadrature nodes (node_group.cuh):
/// thread i serves sample i / G; every lane of a group runs the rollout, lane 0 writes.
/// blockDim.x must be a multiple of G (it is a multiple of 32).
template <int G, class M, class C, class Provider>
__global__ void augmented_group_kernel(M model, C cost, Provider provider, SamplerConstants<typename M::Scalar, M::kNU> c,
                                       const std::uint32_t* iteration, const StepInput<typename M::Scalar, M::kNX>* in,
                                       const typename M::State* x_nom, const typename M::Control* U, int T, int N,
                                       typename M::Scalar* costs, typename M::Scalar* contraction,
                                       typename M::Scalar* likelihood_ratio_gap) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  const int n = i / G;
  if (n >= N) return;  // whole groups leave together: N * G threads in all, groups aligned to G
  c.key.iteration = *iteration;
  const auto& fb = provider.feedback();
  using FB = std::decay_t<decltype(fb)>;
  const GroupedFeedback<FB, WarpNodeGroup<G>> grouped{fb, WarpNodeGroup<G>::of_this_thread()};
  const auto r = augmented_rollout(model, cost, grouped, c, in->x, *x_nom, U, T, n, nullptr);
  if (grouped.group.lane != 0) return;
  costs[n] = r.real;
  costs[N + n] = r.nominal;
  costs[2 * N + n] = r.nominal_open_loop;
  contraction[n] = r.contraction;
  likelihood_ratio_gap[n] = r.likelihood_ratio_gap;
}

/// Block b: free-energy statistics of costs[b * stride .. b * stride + n) into fe[b] (the formula
/// of sampling.hpp's free_energy_from_sums) and, when bit b of weights_mask is set, the normalised
/// weights into weights[b * stride + i].
template <class S>
__global__ void free_energy_kernel(const S* costs, int stride, int n, S lambda, FreeEnergy<S>* fe, S* weights,
                                   unsigned weights_mask) {
  using std::exp;
  __shared__ S red[32];
  const S* c = costs + static_cast<long long>(blockIdx.x) * stride;
  const S huge = cost_ceiling<S>();
  S m = huge;
  for (int i = threadIdx.x; i < n; i += blockDim.x) {
    const S v = sanitized_cost(c[i]);
    m = v < m ? v : m;
  }
  const S rho = detail::block_reduce(m, red, detail::MinOp{}, huge);
  S eta = S(0), eta2 = S(0);
  for (int i = threadIdx.x; i < n; i += blockDim.x) {
    const S w = unnormalised_weight(c[i], rho, lambda);
    eta += w;
    eta2 += w * w;
  }
  eta = detail::block_reduce(eta, red, detail::SumOp{}, S(0));
  eta2 = detail::block_reduce(eta2, red, detail::SumOp{}, S(0));
  if (threadIdx.x == 0) fe[blockIdx.x] = free_energy_from_sums(rho, eta, eta2, n, lambda);
  if (weights != nullptr && ((weights_mask >> blockIdx.x) & 1u)) {
    S* w = weights + static_cast<long long>(blockIdx.x) * stride;
    for (int i = threadIdx.x; i < n; i += blockDim.x) w[i] = unnormalised_weight(c[i], rho, lambda) / eta;
  }
}

/// Block t: U_out[t] = clamp(U[t] + sum_n w_n eps(n, t)) with the noise regenerated from its key.
/// Tube-MPPI (tube_fe not null): w is the real system's weights when tube_nominal_reset holds,
/// else the nominal's (tube_fe and w indexed by PassSlot). RMPPI (w_first not null): block 0 also
/// writes sum_n w_first_n eps(n, 0) to *first_out.
template <class S, int NU>
__global__ void weighted_update_kernel(SamplerConstants<S, NU> c, const std::uint32_t* iteration, const Vec<S, NU>* U,
                                       const S* w, const FreeEnergy<S>* tube_fe, const S* w_first, int T, int N,
                                       Vec<S, NU>* U_out, Vec<S, NU>* first_out) {
  __shared__ S red[32];
  const int t = blockIdx.x;
  if (t >= T) return;
  c.key.iteration = *iteration;
  if (tube_fe != nullptr)
    w += N * (tube_nominal_reset(tube_fe[PassSlot::kTubeReal].value, tube_fe[PassSlot::kTubeNominal].value, c.alpha)
                  ? PassSlot::kTubeReal
                  : PassSlot::kTubeNominal);
  const bool first = w_first != nullptr && t == 0;
  Vec<S, NU> d = Vec<S, NU>::Zero(), d1 = Vec<S, NU>::Zero();
  for (int n = threadIdx.x; n < N; n += blockDim.x) {
    const Vec<S, NU> eps = sample_noise(c, n, t);
    d += w[n] * eps;
    if (first) d1 += w_first[n] * eps;
  }
  for (int i = 0; i < NU; ++i) {
    d(i) = detail::block_reduce(d(i), red, detail::SumOp{}, S(0));
    if (first) d1(i) = detail::block_reduce(d1(i), red, detail::SumOp{}, S(0));
  }
  if (threadIdx.x == 0) {
    U_out[t] = clamp_box(Vec<S, NU>(U[t] + d), c);
    if (first) *first_out = d1;
  }
}

/// MPPI, end of step: u = U_new[0]; U <- shift(U_new) (U[T] holds the fill); result; iteration++.
template <class S, int NX, int NU>
__global__ void mppi_finalize_kernel(SamplerConstants<S, NU> c, std::uint32_t* iteration,
                                     const StepInput<S, NX>* in, Vec<S, NU>* U, const Vec<S, NU>* U_new, int T,
                                     const FreeEnergy<S>* fe, StepOutput<S, NX, NU>* out) {
  for (int t = threadIdx.x; t < T; t += blockDim.x) U[t] = shifted_control(U_new, t, T, U[T]);
  if (threadIdx.x == 0) {
    out->u_applied = clamp_box(U_new[0], c);
    out->x_nominal = in->x;
    out->free_energy[PassSlot::kMppi] = fe[PassSlot::kMppi];
    *iteration += 1u;
  }
}

/// Tube-MPPI, end of step (one thread): nominal reset, nominal trajectory under the updated U,
/// the provider's update, u = U_0 + k(0, x, x*, U_0), x* <- step(x*, U_0), shift, iteration++.
template <class M, class Provider>
__global__ void tube_finalize_kernel(M model, Provider provider, SamplerConstants<typename M::Scalar, M::kNU> c,
                                     std::uint32_t* iteration, const StepInput<typename M::Scalar, M::kNX>* in,
                                     typename M::State* x_nom, typename M::State* xs_nom, typename M::Control* U,
                                     const typename M::Control* U_new, int T, const FreeEnergy<typename M::Scalar>* fe,
                                     StepOutput<typename M::Scalar, M::kNX, M::kNU>* out) {
  using Control = typename M::Control;
  if (threadIdx.x != 0 || blockIdx.x != 0) return;
  const bool reset = tube_nominal_reset(fe[PassSlot::kTubeReal].value, fe[PassSlot::kTubeNominal].value, c.alpha);
  if (reset) *x_nom = in->x;
  nominal_trajectory(model, c, *x_nom, U_new, T, xs_nom);
  out->feedback_ok = provider.update(xs_nom, U_new, T) ? 1 : 0;
  const Control u0 = U_new[0];
  out->u_applied = clamp_box(Control(u0 + provider.feedback()(0, in->x, *x_nom, u0)), c);
  out->x_nominal = *x_nom;
  out->nominal_reset = reset ? 1 : 0;
  out->free_energy[PassSlot::kTubeNominal] = fe[PassSlot::kTubeNominal];
  out->free_energy[PassSlot::kTubeReal] = fe[PassSlot::kTubeReal];
  *x_nom = model.step(*x_nom, clamp_box(u0, c));
  for (int t = 0; t < T; ++t) U[t] = shifted_control(U_new, t, T, U[T]);
  *iteration += 1u;
}

/// RMPPI, before the augmented rollouts (one thread): when propagating, Algorithm 3's choice from the candidate free energies (shifting U in place for a > 0); then the
/// nominal trajectory under U and the provider's update (iLQG gains along it).
template <class M, class Provider>
__global__ void rmppi_prepare_kernel(M model, Provider provider, SamplerConstants<typename M::Scalar, M::kNU> c,
                                     const StepInput<typename M::Scalar, M::kNX>* in, const FreeEnergy<typename M::Scalar>* fe_cand,
                                     int R, typename M::State* x_nom, typename M::State* xs_nom, typename M::Control* U,
                                     int T, StepOutput<typename M::Scalar, M::kNX, M::kNU>* out) {
  using S = typename M::Scalar;
  using State = typename M::State;
  if (threadIdx.x != 0 || blockIdx.x != 0) return;
  int chosen = -1;
  if (in->propagate) {
    const State x_prop = model.step(*x_nom, clamp_box(U[0], c));
    S F[kMaxCandidates];
    for (int i = 0; i < R; ++i) F[i] = out->candidate_free_energies[i] = fe_cand[i].value;
    chosen = choose_nominal_candidate(F, R, c.alpha, *x_nom, x_prop, in->x);
    const State xn = nominal_candidate(*x_nom, x_prop, in->x, chosen, R);
    if (chosen > 0)
      for (int t = 0; t < T; ++t) U[t] = shifted_control(U, t, T, U[T]);  // in place; U[T] is the fill
    *x_nom = xn;
  }
  out->candidate = chosen;
  out->nominal_reset = chosen == R - 1 ? 1 : 0;
  nominal_trajectory(model, c, *x_nom, U, T, xs_nom);
  out->feedback_ok = provider.update(xs_nom, U, T) ? 1 : 0;
}

/// RMPPI, end of step: u = clamp(U_0 + k(0, x, x*, U_0) + sum_n w^real_n eps^n_0) with the
/// pre-update U_0, U <- U_new, the maximum contraction estimate, the result; iteration++.
template <class M, class Provider>
__global__ void rmppi_finalize_kernel(Provider provider, SamplerConstants<typename M::Scalar, M::kNU> c,
                                      std::uint32_t* iteration, const StepInput<typename M::Scalar, M::kNX>* in,
                                      const typename M::State* x_nom, typename M::Control* U,
                                      const typename M::Control* U_new, const typename M::Control* first, int T, int N,
                                      const typename M::Scalar* contraction, const FreeEnergy<typename M::Scalar>* fe,
                                      StepOutput<typename M::Scalar, M::kNX, M::kNU>* out) {
  using S = typename M::Scalar;
  using Control = typename M::Control;
  __shared__ S red[32];
  S g = S(-1);
  for (int n = threadIdx.x; n < N; n += blockDim.x) g = contraction[n] > g ? contraction[n] : g;
  g = detail::block_reduce(g, red, detail::MaxOp{}, S(-1));
  if (threadIdx.x == 0) {
    const Control u0 = U[0];
    out->u_applied = clamp_box(Control(u0 + provider.feedback()(0, in->x, *x_nom, u0) + *first), c);
    out->x_nominal = *x_nom;
    out->free_energy[PassSlot::kRmppiReal] = fe[PassSlot::kRmppiReal];
    out->free_energy[PassSlot::kRmppiNominal] = fe[PassSlot::kRmppiNominal];
    out->free_energy[PassSlot::kRmppiOpenLoop] = fe[PassSlot::kRmppiOpenLoop];
    out->contraction = g;
  }
  __syncthreads();  // U[0] read before it is overwritten
  for (int t = threadIdx.x; t < T; t += blockDim.x) U[t] = U_new[t];
  if (threadIdx.x == 0) *iteration += 1u;
}

}  // namespace ccmkit::rmppi::cuda
