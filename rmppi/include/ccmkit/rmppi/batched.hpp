#pragma once
// The batched SIMD executor of the CPU controllers (Mppi, TubeMppi, Rmppi with Exec = SimdRollouts;
// the aliases BatchedMppi, BatchedTubeMppi, BatchedRmppi at the end of this file). Host code only.
//
// What it does differently from the scalar executor (ScalarRollouts, the reference):
//  - Rollouts run W = 16 samples at a time with AVX2, 8 with SSE2 (FloatLanes: two batches of 8 or
//    4 floats): the model, cost and feedback law are cast to the lane scalar (their cast<L>() members)
//    and the ONE implementation of a rollout in sampling.hpp (open_loop_rollout_noise,
//    augmented_rollout_noise) runs on them: lane j of block b is sample b W + j, with that sample's
//    noise (simd_noise.hpp). Laws without a lane form (ccm::CcmFeedback: an iterative geodesic solve
//    per lane) are evaluated lane by lane through LaneWiseFeedback, each lane warm-starting its own
//    geodesic.
//  - No noise buffer of N x T entries: each block draws its T noise vectors (T x NU lanes, 12.8 KB
//    for T = 100, NU = 2: L1-resident) before its rollout, keeps them only until its costs are known,
//    and folds them into the weighted sums the update needs, sum_n exp(-(S_n - rho)/lambda) eps_{n,t},
//    with a running baseline rho per group of blocks (rescaled when a block lowers it; the
//    log-sum-exp trick, streamed). The sequence update U + sum_n w_n eps_n is then T x NU divisions:
//    the update is fused into the sampling pass instead of streaming a stored noise buffer again.
//  - The blocks form a fixed number of groups (kGroups) with one accumulator each, merged in group
//    order, so the results do not depend on the number of threads.
//  - Tube-MPPI's two passes (nominal and real start, same noise) run in the same block, so the
//    noise is drawn once.
// Results agree with the scalar executor to float rounding (tests/rmppi/test_batched.cpp): the
// costs differ only through xsimd's sin/cos/log against libm's, the sums through their order.
// last_noise() stays empty with this executor (there is no stored noise); every other report
// (costs, weights, free energies, augmented costs, propagation) is filled as by the scalar one.
//
// Requires float controllers (the lanes are float lanes) and models and costs with cast<L>() (the
// built-in systems, DiscretizedSystem, DiffDriveModel, CircleCost, DiffDriveCost,
// QuadraticTrackingCost without a reference trajectory).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <type_traits>
#include <utility>
#include <vector>

#include <xsimd/xsimd.hpp>

#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/rmppi/sampling.hpp"
#include "ccmkit/rmppi/simd_lanes.hpp"
#include "ccmkit/rmppi/thread_pool.hpp"

namespace ccmkit::rmppi {

/// The lane scalar of the batched executor: a pair (lane_pair.hpp) of the widest float batch the
/// translation unit is compiled for, 16 samples with AVX2 (8 with SSE2). Two batches per rollout
/// give the core two independent chains to overlap (docs/benchmarks.md: 1 batch against 2).
using FloatLanes = LanePair<xsimd::batch<float>>;

template <class T, class L>
using LaneCastOf = decltype(std::declval<const T&>().template cast<L>());

/// SamplerConstants broadcast to lanes.
template <class L, int NU>
SamplerConstants<L, NU> lane_constants(const SamplerConstants<lane_scalar_t<L>, NU>& c) {
  SamplerConstants<L, NU> r;
  r.sigma_chol = c.sigma_chol.template cast<L>();
  r.sigma_inv = c.sigma_inv.template cast<L>();
  r.lambda = L(c.lambda);
  r.control_cost = L(c.control_cost);
  r.nominal_control_cost = L(c.nominal_control_cost);
  r.alpha = L(c.alpha);
  r.lower = c.lower.template cast<L>();
  r.upper = c.upper.template cast<L>();
  r.key = c.key;
  return r;
}

/// A law without a lane form, evaluated lane by lane (each lane with its own RolloutState, e.g.
/// CcmFeedback's warm-started geodesic).
template <class FB, class M, class L>
struct LaneWiseFeedback {
  static constexpr int kW = lane_width<L>;
  using Scalar = typename M::Scalar;
  using LaneState = Vec<L, M::kNX>;
  using LaneControl = Vec<L, M::kNU>;
  using RolloutState = std::array<typename RolloutFeedbackState<FB>::type, static_cast<std::size_t>(kW)>;
  FB fb;

  LaneControl operator()(int t, const LaneState& x, const LaneState& xn, const LaneControl& u, RolloutState& st) const {
    alignas(64) Scalar bx[M::kNX][kW], bn[M::kNX][kW], bu[M::kNU][kW], bk[M::kNU][kW];
    for (int i = 0; i < M::kNX; ++i) {
      x(i).store_aligned(bx[i]);
      xn(i).store_aligned(bn[i]);
    }
    for (int i = 0; i < M::kNU; ++i) u(i).store_aligned(bu[i]);
    for (int j = 0; j < kW; ++j) {
      typename M::State xj, nj;
      typename M::Control uj;
      for (int i = 0; i < M::kNX; ++i) {
        xj(i) = bx[i][j];
        nj(i) = bn[i][j];
      }
      for (int i = 0; i < M::kNU; ++i) uj(i) = bu[i][j];
      const typename M::Control k = evaluate_feedback(fb, t, xj, nj, uj, st[static_cast<std::size_t>(j)]);
      for (int i = 0; i < M::kNU; ++i) bk[i][j] = k(i);
    }
    LaneControl k;
    for (int i = 0; i < M::kNU; ++i) k(i) = L::load_aligned(bk[i]);
    return k;
  }
  /// Without rollout state (a fresh state per call: cold starts).
  LaneControl operator()(int t, const LaneState& x, const LaneState& xn, const LaneControl& u) const {
    RolloutState st{};
    return (*this)(t, x, xn, u, st);
  }
};

/// The noise eps_t = L z_t of samples first .. first + W - 1 for t < T, into eps[0..T): the values
/// of sample_noise, two steps per Philox evaluation (standard_normal_lanes_2steps).
template <class L, int NU>
void block_noise(const SamplerConstants<L, NU>& c, int first, int T, Vec<L, NU>* eps) {
  int t = 0;
  for (; t + 1 < T; t += 2) {
    L z0[NU], z1[NU];
    LaneNoise<L>::template two_steps<NU>(c.key, first, t, z0, z1);
    Vec<L, NU> a, b;
    for (int i = 0; i < NU; ++i) {
      a(i) = z0[i];
      b(i) = z1[i];
    }
    eps[t] = c.sigma_chol * a;
    eps[t + 1] = c.sigma_chol * b;
  }
  if (t < T) eps[t] = sample_noise(c, first, t);
}

/// The lane form of a law for model M: its `cast<L>()` where it has one, else LaneWiseFeedback.
template <class L, class M, class FB>
auto lane_law(const FB& fb) {
  if constexpr (requires { fb.template cast<L>(); }) {
    return fb.template cast<L>();
  } else {
    return LaneWiseFeedback<FB, M, L>{fb};
  }
}

/// sum_n exp(-(S_n - rho)/lambda) eps_{n,t} for t < T (the unnormalised weighted noise of the
/// update), with its baseline rho: the result of a pass, merged over workers.
template <class S, int NU>
struct WeightedNoiseSum {
  S rho = std::numeric_limits<S>::infinity();
  std::vector<Vec<S, NU>> sum;
  /// sum_n w_n eps_{n,t} with w_n the normalised weights of free energy f (f.min_cost and
  /// f.normalizer from the same costs).
  Vec<S, NU> weighted_noise(int t, const FreeEnergy<S>& f, S lambda) const {
    using std::exp;
    const S scale = rho < std::numeric_limits<S>::infinity() ? exp(-(rho - f.min_cost) / lambda) / f.normalizer : S(0);
    return scale * sum[static_cast<std::size_t>(t)];
  }
};

/// One worker's running weighted noise sum in lanes.
template <class L, int NU>
struct LaneNoiseAccumulator {
  using S = lane_scalar_t<L>;
  static constexpr int kW = lane_width<L>;
  S rho = std::numeric_limits<S>::infinity();
  std::vector<Vec<L, NU>> acc;

  /// (acc is not zeroed: the first block assigns it.)
  explicit LaneNoiseAccumulator(int T) : acc(static_cast<std::size_t>(T)) {}

  /// Folds in a block: total costs per lane (lanes >= valid are not samples), its noise eps[0..T).
  void add(const L& cost, int valid, const Vec<L, NU>* eps, S lambda) {
    alignas(64) S c[kW];
    cost.store_aligned(c);
    S block_min = std::numeric_limits<S>::infinity();
    for (int j = 0; j < kW; ++j) {
      c[j] = j < valid ? sanitized_cost(c[j]) : std::numeric_limits<S>::infinity();
      block_min = std::min(block_min, c[j]);
    }
    if (!(block_min < std::numeric_limits<S>::infinity())) return;
    const bool first = !(rho < std::numeric_limits<S>::infinity());
    if (block_min < rho) {
      if (!first) {
        const L scale(std::exp(-(rho - block_min) / lambda));
        for (auto& a : acc) a *= scale;
      }
      rho = block_min;
    }
    using std::exp;
    const L w = exp(-(L::load_aligned(c) - L(rho)) / L(lambda));  // 0 for lanes past valid
    if (first) {
      for (std::size_t t = 0; t < acc.size(); ++t) acc[t] = w * eps[t];
    } else {
      for (std::size_t t = 0; t < acc.size(); ++t) acc[t] += w * eps[t];
    }
  }

  /// Merges the accumulators of all workers into one sum.
  static WeightedNoiseSum<S, NU> merge(const std::vector<LaneNoiseAccumulator>& parts, int T, S lambda) {
    WeightedNoiseSum<S, NU> r;
    r.sum.assign(static_cast<std::size_t>(T), Vec<S, NU>::Zero());
    for (const auto& p : parts) r.rho = std::min(r.rho, p.rho);
    for (const auto& p : parts) {
      if (!(p.rho < std::numeric_limits<S>::infinity())) continue;
      const S scale = std::exp(-(p.rho - r.rho) / lambda);
      for (int t = 0; t < T; ++t)
        for (int i = 0; i < NU; ++i) r.sum[static_cast<std::size_t>(t)](i) += scale * lane_sum(p.acc[static_cast<std::size_t>(t)](i));
    }
    return r;
  }
};

/// The batched executor (see the header comment).
struct SimdRollouts {
  static constexpr bool kBatched = true;
  static constexpr const char* name() { return "simd"; }
  template <class S, int NU>
  using NoiseSum = WeightedNoiseSum<S, NU>;

  template <class S>
  static void require_float() {
    static_assert(std::is_same_v<S, float>, "SimdRollouts: the batched executor runs float controllers (float lanes)");
  }

  /// Part k of P parts of [0, n): [k n / P, (k + 1) n / P).
  static std::pair<int, int> chunk(int k, int P, int n) {
    return {static_cast<int>(static_cast<long long>(k) * n / P), static_cast<int>(static_cast<long long>(k + 1) * n / P)};
  }

  /// The blocks of a pass form min(nb, kGroups) groups of consecutive blocks, each with its own
  /// accumulator, merged in group order; the threads share out whole groups. So the result does
  /// not depend on the thread count (the sums are formed in the same order for any).
  static constexpr int kGroups = 8;
  template <class Fn>
  static void for_each_block(ThreadPool& pool, int nb, const Fn& fn) {
    const int G = groups(nb);
    pool.parallel_for(G, [&](int g0, int g1) {
      for (int g = g0; g < g1; ++g) {
        const auto [b0, b1] = chunk(g, G, nb);
        for (int b = b0; b < b1; ++b) fn(g, b);
      }
    });
  }
  static int groups(int nb) { return std::max(1, std::min(nb, kGroups)); }

  /// Open-loop pass of N samples around U from each of the n_starts start states, with the same
  /// noise (stream of c.key): costs[s][n] = total cost from start s, sums[s] = its weighted noise.
  template <RolloutModel M, class C>
  static void open_loop_pass(const M& model, const C& cost, const SamplerConstants<typename M::Scalar, M::kNU>& c,
                             const typename M::State* starts, int n_starts, const std::vector<typename M::Control>& U,
                             int N, ThreadPool& pool, std::vector<typename M::Scalar>* costs,
                             WeightedNoiseSum<typename M::Scalar, M::kNU>* sums) {
    using S = typename M::Scalar;
    require_float<S>();
    using L = FloatLanes;
    constexpr int W = lane_width<L>;
    constexpr int NU = M::kNU;
    const auto model_l = model.template cast<L>();
    const auto cost_l = cost.template cast<L>();
    const SamplerConstants<L, NU> cl = lane_constants<L>(c);
    const int T = static_cast<int>(U.size());
    const std::vector<Vec<L, NU>> Ul = broadcast_sequence<L>(U);
    const int nb = (N + W - 1) / W;
    std::vector<std::vector<LaneNoiseAccumulator<L, NU>>> acc(static_cast<std::size_t>(n_starts));
    for (auto& a : acc) a.assign(static_cast<std::size_t>(groups(nb)), LaneNoiseAccumulator<L, NU>(T));
    for (int s = 0; s < n_starts; ++s) costs[s].resize(static_cast<std::size_t>(N));
    for_each_block(pool, nb, [&](int g, int b) {
      std::vector<Vec<L, NU>>& eps = noise_buffer<L, NU>(T);
      alignas(64) S out[W];
      const int first = b * W, valid = std::min(W, N - first);
      block_noise(cl, first, T, eps.data());
      for (int s = 0; s < n_starts; ++s) {
        const Vec<L, M::kNX> x0 = starts[s].template cast<L>();
        const OpenLoopCosts<L> r = open_loop_rollout_with_noise(model_l, cost_l, cl, x0, Ul.data(), T, eps.data());
        r.total.store_aligned(out);
        std::copy(out, out + valid, costs[s].begin() + first);
        acc[static_cast<std::size_t>(s)][static_cast<std::size_t>(g)].add(r.total, valid, eps.data(), c.lambda);
      }
    });
    for (int s = 0; s < n_starts; ++s) sums[s] = LaneNoiseAccumulator<L, NU>::merge(acc[static_cast<std::size_t>(s)], T, c.lambda);
  }

  /// Algorithm 3's candidate rollouts: costs[i Nc + j] = total cost of sample j (stream of c.key)
  /// from candidate i around sequence[i] (no noise kept).
  template <RolloutModel M, class C>
  static void candidate_pass(const M& model, const C& cost, const SamplerConstants<typename M::Scalar, M::kNU>& c,
                             const std::vector<typename M::State>& candidates,
                             const std::vector<const std::vector<typename M::Control>*>& sequences, int Nc,
                             ThreadPool& pool, std::vector<typename M::Scalar>& costs) {
    using S = typename M::Scalar;
    require_float<S>();
    using L = FloatLanes;
    constexpr int W = lane_width<L>;
    constexpr int NU = M::kNU;
    const auto model_l = model.template cast<L>();
    const auto cost_l = cost.template cast<L>();
    const SamplerConstants<L, NU> cl = lane_constants<L>(c);
    const int R = static_cast<int>(candidates.size());
    const int T = static_cast<int>(sequences[0]->size());
    std::vector<std::vector<Vec<L, NU>>> Ul(static_cast<std::size_t>(R));
    for (int i = 0; i < R; ++i) {
      if (i > 0 && sequences[static_cast<std::size_t>(i)] == sequences[static_cast<std::size_t>(i - 1)]) continue;
      Ul[static_cast<std::size_t>(i)] = broadcast_sequence<L>(*sequences[static_cast<std::size_t>(i)]);
    }
    for (int i = 1; i < R; ++i)
      if (Ul[static_cast<std::size_t>(i)].empty()) Ul[static_cast<std::size_t>(i)] = Ul[static_cast<std::size_t>(i - 1)];
    const int nbc = (Nc + W - 1) / W, nb = R * nbc;
    costs.resize(static_cast<std::size_t>(R * Nc));
    for_each_block(pool, nb, [&](int, int b) {
      std::vector<Vec<L, NU>>& eps = noise_buffer<L, NU>(T);
      alignas(64) S out[W];
      const int i = b / nbc, first = (b % nbc) * W, valid = std::min(W, Nc - first);
      const Vec<L, M::kNX> x0 = candidates[static_cast<std::size_t>(i)].template cast<L>();
      block_noise(cl, first, T, eps.data());
      const OpenLoopCosts<L> r =
          open_loop_rollout_with_noise(model_l, cost_l, cl, x0, Ul[static_cast<std::size_t>(i)].data(), T, eps.data());
      r.total.store_aligned(out);
      std::copy(out, out + valid, costs.begin() + static_cast<std::ptrdiff_t>(i * Nc + first));
    });
  }

  /// Algorithm 2's augmented pass: aug[n] for every sample, nominal = the weighted noise of the
  /// mixed nominal costs (all t), real = that of the real costs at t = 0 (the applied control).
  template <RolloutModel M, class C, class FB>
  static void augmented_pass(const M& model, const C& cost, const FB& fb,
                             const SamplerConstants<typename M::Scalar, M::kNU>& c, const typename M::State& x0,
                             const typename M::State& xn0, const std::vector<typename M::Control>& U, int N,
                             ThreadPool& pool, std::vector<AugmentedCosts<typename M::Scalar>>& aug,
                             WeightedNoiseSum<typename M::Scalar, M::kNU>& nominal,
                             WeightedNoiseSum<typename M::Scalar, M::kNU>& real_first) {
    using S = typename M::Scalar;
    require_float<S>();
    using L = FloatLanes;
    constexpr int W = lane_width<L>;
    constexpr int NU = M::kNU;
    const auto model_l = model.template cast<L>();
    const auto cost_l = cost.template cast<L>();
    const auto fb_l = lane_law<L, M>(fb);
    const SamplerConstants<L, NU> cl = lane_constants<L>(c);
    const int T = static_cast<int>(U.size());
    const std::vector<Vec<L, NU>> Ul = broadcast_sequence<L>(U);
    const Vec<L, M::kNX> x0l = x0.template cast<L>(), xn0l = xn0.template cast<L>();
    const int nb = (N + W - 1) / W, G = groups(nb);
    std::vector<LaneNoiseAccumulator<L, NU>> acc_nom(static_cast<std::size_t>(G), LaneNoiseAccumulator<L, NU>(T));
    std::vector<LaneNoiseAccumulator<L, NU>> acc_real(static_cast<std::size_t>(G), LaneNoiseAccumulator<L, NU>(1));
    aug.resize(static_cast<std::size_t>(N));
    for_each_block(pool, nb, [&](int k, int b) {
      std::vector<Vec<L, NU>>& eps = noise_buffer<L, NU>(T);
      alignas(64) S f[8][W];
      const int first = b * W, valid = std::min(W, N - first);
      block_noise(cl, first, T, eps.data());
      const AugmentedCosts<L> r =
          augmented_rollout_noise(model_l, cost_l, fb_l, cl, x0l, xn0l, Ul.data(), T, GivenNoise<L, NU>{eps.data()});
      r.nominal_state.store_aligned(f[0]);
      r.hat.store_aligned(f[1]);
      r.real_state.store_aligned(f[2]);
      r.real.store_aligned(f[3]);
      r.nominal.store_aligned(f[4]);
      r.nominal_open_loop.store_aligned(f[5]);
      r.contraction.store_aligned(f[6]);
      r.likelihood_ratio_gap.store_aligned(f[7]);
      for (int j = 0; j < valid; ++j) {
        AugmentedCosts<S>& a = aug[static_cast<std::size_t>(first + j)];
        a.nominal_state = f[0][j];
        a.hat = f[1][j];
        a.real_state = f[2][j];
        a.real = f[3][j];
        a.nominal = f[4][j];
        a.nominal_open_loop = f[5][j];
        a.contraction = f[6][j];
        a.likelihood_ratio_gap = f[7][j];
      }
      acc_nom[static_cast<std::size_t>(k)].add(r.nominal, valid, eps.data(), c.lambda);
      acc_real[static_cast<std::size_t>(k)].add(r.real, valid, eps.data(), c.lambda);
    });
    nominal = LaneNoiseAccumulator<L, NU>::merge(acc_nom, T, c.lambda);
    real_first = LaneNoiseAccumulator<L, NU>::merge(acc_real, 1, c.lambda);
  }

 private:
  /// The calling thread's noise buffer of one block (T entries; reused across passes).
  template <class L, int NU>
  static std::vector<Vec<L, NU>>& noise_buffer(int T) {
    thread_local std::vector<Vec<L, NU>> eps;
    if (eps.size() < static_cast<std::size_t>(T)) eps.resize(static_cast<std::size_t>(T));
    return eps;
  }

  template <class L, class Control>
  static std::vector<Vec<L, Control::RowsAtCompileTime>> broadcast_sequence(const std::vector<Control>& U) {
    std::vector<Vec<L, Control::RowsAtCompileTime>> r(U.size());
    for (std::size_t t = 0; t < U.size(); ++t) r[t] = U[t].template cast<L>();
    return r;
  }
};

/// The controllers of controllers.hpp with the batched executor (float controllers).
template <RolloutModel M, class C>
using BatchedMppi = Mppi<M, C, SimdRollouts>;
template <RolloutModel M, class C, class P>
using BatchedTubeMppi = TubeMppi<M, C, P, SimdRollouts>;
template <RolloutModel M, class C, class P>
using BatchedRmppi = Rmppi<M, C, P, SimdRollouts>;

}  // namespace ccmkit::rmppi
