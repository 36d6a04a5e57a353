// The batched SIMD executor (batched.hpp) against the scalar reference executor, in float, with the
// same noise stream (same seed, iteration and sample indices):
//  - lane operations and the lane forms of the models and costs against the scalar code, lane by
//    lane, on random inputs (the map read and the circle cost bit-identically: the same operations
//    with exact square roots, floors and gathers; the models' sin/cos to float rounding);
//  - one MPPI iteration (differential drive, 1000 samples: not a multiple of the 16 lanes, so the
//    tail block is partial), one Tube-MPPI and two RMPPI steps (double-integrator circle, iLQG
//    gains; the second RMPPI step runs the nominal state propagation) with 1 and 2 threads: costs,
//    free energies, normalised weights, the updated sequences and the applied controls agree to
//    1e-5 relative; and the batched results are the same for 1 and 2 threads, bit for bit.
// Weights: a weight's relative change is the change of its total cost divided by lambda. The
// differential drive's costs are about 6000, so one float ulp of cost (5e-4), which the last-bit
// differences of xsimd's sin/cos in the dynamics produce, is 5e-4 of weight at lambda = 1 whatever
// the implementation; and with a non-zero sequence U the likelihood-ratio term lambda sum 1/2 u^T
// Sigma^-1 (u + 2 eps) grows with lambda, so a larger lambda does not help. The differential-drive
// weights are checked from the benchmark's zero sequence at lambda = 1000 (1-ulp cost differences,
// 6e-7 of weight); the other checks there are at lambda = 1 from a non-zero sequence. The
// double-integrator tests check the weights at the benchmark's lambda = 5.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "ccmkit/examples/diff_drive_benchmark.hpp"
#include "ccmkit/rmppi/batched.hpp"
#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/systems/double_integrator.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {

using L = FloatLanes;
constexpr int W = lane_width<L>;

float lane(const L& x, int j) {
  alignas(64) float v[W];
  x.store_aligned(v);
  return v[j];
}
template <int N>
Vec<L, N> pack(const std::vector<Vec<float, N>>& xs) {  // xs.size() == W
  Vec<L, N> r;
  for (int i = 0; i < N; ++i) {
    alignas(64) float v[W];
    for (int j = 0; j < W; ++j) v[j] = xs[static_cast<std::size_t>(j)](i);
    r(i) = L::load_aligned(v);
  }
  return r;
}

double rel(double a, double b) { return std::abs(a - b) / std::max(1.0, std::max(std::abs(a), std::abs(b))); }
double rel_exact(double a, double b) {
  const double m = std::max(std::abs(a), std::abs(b));
  return m == 0 ? 0 : std::abs(a - b) / m;
}

double worst_rel(const std::vector<float>& a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  double w = 0;
  for (std::size_t i = 0; i < a.size(); ++i) w = std::max(w, rel_exact(a[i], b[i]));
  return w;
}
template <int N>
double worst_rel(const std::vector<Vec<float, N>>& a, const std::vector<Vec<float, N>>& b, double scale) {
  REQUIRE(a.size() == b.size());
  double w = 0;
  for (std::size_t i = 0; i < a.size(); ++i) w = std::max(w, double((a[i] - b[i]).norm()) / scale);
  return w;
}

using DI = DiscretizedSystem<DoubleIntegrator<float>, ForwardEuler>;
using Ilqg = IlqgTrackingFeedback<DI>;

DI circle_model() {
  DI m;
  m.dt = 0.02f;
  return m;
}
Settings<float, 2> circle_settings(int threads, int samples) {
  Settings<float, 2> s;
  s.samples = samples;
  s.horizon = 100;
  s.candidates = 9;
  s.candidate_samples = 64;
  s.lambda = 5.0f;
  s.sigma = 0.5f * Mat<float, 2, 2>::Identity();
  s.alpha = 1000.0f;
  s.control_lower = Vec<float, 2>::Constant(-5);
  s.control_upper = Vec<float, 2>::Constant(5);
  s.threads = threads;
  s.seed = 77;
  return s;
}
CircleCost<float> circle_cost() {
  CircleCost<float> c;
  c.robust = true;
  return c;
}
Ilqg circle_ilqg() {
  Ilqg fb;
  fb.model = circle_model();
  fb.Q = Vec<float, 4>(20.0f, 20.0f, 2.0f, 2.0f).asDiagonal();
  fb.R = 0.2f * Mat<float, 2, 2>::Identity();
  fb.Qf = fb.Q;
  return fb;
}
Vec<float, 4> circle_state(float vr) { return Vec<float, 4>(2.0f, 0.0f, vr, 2.0f); }

}  // namespace

TEST_CASE("lane operations agree with the scalar ones lane by lane", "[rmppi][batched]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> U(-40.0f, 40.0f);
  std::vector<float> table(100);
  for (auto& v : table) v = U(rng);
  for (int trial = 0; trial < 200; ++trial) {
    alignas(64) float x[W], y[W];
    alignas(64) int idx[W];
    for (int j = 0; j < W; ++j) {
      x[j] = U(rng);
      y[j] = U(rng);
      idx[j] = static_cast<int>(std::abs(x[j])) % 100;
    }
    const L lx = L::load_aligned(x), ly = L::load_aligned(y);
    const L sel = where(lx < ly, lx, ly);
    const LaneIndex<L> li = lane_index(lx);
    alignas(64) std::int32_t gi[W];
    li.store_aligned(gi);
    const L g = lane_gather<L>(table.data(), LaneIndex<L>::load_aligned(idx));
    L s, c;
    lane_sincos(lx, s, c);
    for (int j = 0; j < W; ++j) {
      CHECK(lane(sel, j) == (x[j] < y[j] ? x[j] : y[j]));
      CHECK(gi[j] == static_cast<int>(x[j]));  // truncation towards zero, as static_cast<int>
      CHECK(lane(g, j) == table[static_cast<std::size_t>(idx[j])]);
      CHECK(std::abs(lane(s, j) - std::sin(x[j])) <= 2e-7f);
      CHECK(std::abs(lane(c, j) - std::cos(x[j])) <= 2e-7f);
      CHECK(lane(lane_abs(lx), j) == std::abs(x[j]));
    }
    bool any = false, all = true;
    for (int j = 0; j < W; ++j) {
      any = any || x[j] < y[j];
      all = all && x[j] < y[j];
    }
    CHECK(lane_any<L>(lx < ly) == any);
    CHECK(lane_all<L>(lx < ly) == all);
  }
}

TEST_CASE("lane forms of the differential drive and the circle cost agree with the scalar code", "[rmppi][batched]") {
  const DiffDriveBenchmark<float> bench;
  const auto model = bench.model();
  const auto cost = bench.cost();
  const auto model_l = model.cast<L>();
  const auto cost_l = cost.cast<L>();
  CircleCost<float> circle = circle_cost(), standard = circle_cost();
  standard.robust = false;
  const auto circle_l = circle.cast<L>(), standard_l = standard.cast<L>();
  std::mt19937 rng(9);
  // Points on and off the 11 m map (off: the map value 1, including NaN lanes).
  std::uniform_real_distribution<float> P(-1.0f, 12.0f), A(-4.0f, 4.0f), V(-3.0f, 3.0f);
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<Vec<float, 3>> xs(W);
    std::vector<Vec<float, 4>> zs(W);
    std::vector<Vec<float, 2>> us(W);
    for (int j = 0; j < W; ++j) {
      xs[static_cast<std::size_t>(j)] = Vec<float, 3>(P(rng), P(rng), A(rng));
      zs[static_cast<std::size_t>(j)] = Vec<float, 4>(A(rng), A(rng), V(rng), V(rng));
      us[static_cast<std::size_t>(j)] = Vec<float, 2>(V(rng), V(rng));
    }
    if (trial == 0) xs[1](0) = std::nanf("");
    const Vec<L, 3> xl = pack(xs);
    const Vec<L, 4> zl = pack(zs);
    const Vec<L, 3> next = model_l.step(xl, pack(us));
    const L map_l = cost_l.map.at(xl(0), xl(1)), q_l = cost_l.running(xl, 1);
    const L c_l = circle_l.running(zl, 1), s_l = standard_l.running(zl, 1);
    for (int j = 0; j < W; ++j) {
      const auto& x = xs[static_cast<std::size_t>(j)];
      const auto& z = zs[static_cast<std::size_t>(j)];
      const Vec<float, 3> ref = model.step(x, us[static_cast<std::size_t>(j)]);
      for (int i = 0; i < 3; ++i) CHECK((rel(lane(next(i), j), ref(i)) <= 1e-6 || (std::isnan(ref(i)) && std::isnan(lane(next(i), j)))));
      const float m = cost.map.at(x(0), x(1));
      CHECK((lane(map_l, j) == m || (std::isnan(m) && std::isnan(lane(map_l, j)))));
      const float q = cost.running(x, 1);
      CHECK((rel(lane(q_l, j), q) <= 1e-6 || (std::isnan(q) && std::isnan(lane(q_l, j)))));
      CHECK(lane(c_l, j) == circle.running(z, 1));
      CHECK(lane(s_l, j) == standard.running(z, 1));
    }
  }
}

TEST_CASE("batched MPPI iteration agrees with the scalar executor (differential drive)", "[rmppi][batched]") {
  const DiffDriveBenchmark<float> bench;
  for (const float lambda : {1.0f, 1000.0f}) {
    for (const int threads : {1, 2}) {
      CAPTURE(lambda, threads);
      const bool from_zero = lambda > 1;  // the weight check (see the top of the file)
      auto s = bench.settings(1000, threads, 2409);
      s.lambda = lambda;
      Mppi<DiffDriveModel<float>, DiffDriveCost<float>> ref(bench.model(), bench.cost(), s);
      BatchedMppi<DiffDriveModel<float>, DiffDriveCost<float>> bat(bench.model(), bench.cost(), s);
      std::vector<Vec<float, 2>> U0(100);
      for (int t = 0; t < 100; ++t) U0[static_cast<std::size_t>(t)] = Vec<float, 2>(0.3f, 0.2f * std::sin(0.1f * static_cast<float>(t)));
      if (!from_zero) {
        ref.set_control_sequence(U0);
        bat.set_control_sequence(U0);
      }
      const auto x = bench.start();
      const FreeEnergy<float> fr = ref.optimize(x), fb = bat.optimize(x);
      CHECK(worst_rel(ref.last_costs(), bat.last_costs()) <= 1e-5);
      CHECK(rel_exact(fr.value, fb.value) <= 1e-5);
      CHECK(rel_exact(fr.effective_samples, fb.effective_samples) <= (from_zero ? 1e-5 : 1e-2));
      CHECK(worst_rel(ref.control_sequence(), bat.control_sequence(), 0.5) <= 1e-5);  // 0.5: the box's scale
      if (from_zero) CHECK(worst_rel(ref.last_weights(), bat.last_weights()) <= 1e-5);
      CHECK(bat.last_noise().empty());  // the batched executor keeps no noise buffer
      const auto rr = ref.step(x), rb = bat.step(x);
      CHECK((rr.u_applied - rb.u_applied).norm() <= 1e-5 * 0.5);
      CHECK(rel_exact(rr.free_energy_real, rb.free_energy_real) <= 1e-5);
    }
  }
}

TEST_CASE("batched Tube-MPPI and RMPPI steps agree with the scalar executor (double integrator, iLQG)", "[rmppi][batched]") {
  for (const int threads : {1, 2}) {
    CAPTURE(threads);
    const auto s = circle_settings(threads, 1000);
    {
      TubeMppi<DI, CircleCost<float>, Ilqg> ref(circle_model(), circle_cost(), s, circle_ilqg());
      BatchedTubeMppi<DI, CircleCost<float>, Ilqg> bat(circle_model(), circle_cost(), s, circle_ilqg());
      ref.set_nominal_state(circle_state(0.0f));
      bat.set_nominal_state(circle_state(0.0f));
      const auto rr = ref.step(circle_state(0.3f)), rb = bat.step(circle_state(0.3f));
      CHECK(rr.nominal_reset == rb.nominal_reset);
      CHECK(worst_rel(ref.last_costs(), bat.last_costs()) <= 1e-5);
      CHECK(worst_rel(ref.last_real_costs(), bat.last_real_costs()) <= 1e-5);
      CHECK(worst_rel(ref.last_weights(), bat.last_weights()) <= 1e-5);
      CHECK(rel_exact(rr.free_energy_real, rb.free_energy_real) <= 1e-5);
      CHECK(rel_exact(rr.free_energy_nominal, rb.free_energy_nominal) <= 1e-5);
      CHECK(worst_rel(ref.control_sequence(), bat.control_sequence(), 5.0) <= 1e-5);
      CHECK((rr.u_applied - rb.u_applied).norm() <= 1e-5 * 5.0);
    }
    {
      Rmppi<DI, CircleCost<float>, Ilqg> ref(circle_model(), circle_cost(), s, circle_ilqg());
      BatchedRmppi<DI, CircleCost<float>, Ilqg> bat(circle_model(), circle_cost(), s, circle_ilqg());
      for (int k = 0; k < 2; ++k) {
        CAPTURE(k);
        const Vec<float, 4> x = circle_state(k == 0 ? 0.0f : 0.3f);
        const auto rr = ref.step(x), rb = bat.step(x);
        CHECK(rr.candidate == rb.candidate);
        const auto& ar = ref.last_augmented_costs();
        const auto& ab = bat.last_augmented_costs();
        REQUIRE(ar.size() == ab.size());
        double worst = 0, worst_contraction = 0;
        for (std::size_t n = 0; n < ar.size(); ++n) {
          for (const auto& [a, b] : {std::pair{ar[n].real, ab[n].real}, std::pair{ar[n].nominal, ab[n].nominal},
                                     std::pair{ar[n].nominal_open_loop, ab[n].nominal_open_loop},
                                     std::pair{ar[n].hat, ab[n].hat}})
            worst = std::max(worst, rel_exact(a, b));
          worst_contraction = std::max(worst_contraction, rel(ar[n].contraction, ab[n].contraction));
        }
        CHECK(worst <= 1e-5);
        CHECK(worst_contraction <= 1e-5);
        CHECK(worst_rel(ref.last_weights(), bat.last_weights()) <= 1e-5);
        CHECK(rel_exact(rr.free_energy_real, rb.free_energy_real) <= 1e-5);
        CHECK(rel_exact(rr.free_energy_nominal, rb.free_energy_nominal) <= 1e-5);
        CHECK(rel_exact(rr.contraction_estimate, rb.contraction_estimate) <= 1e-5);
        CHECK(worst_rel(ref.control_sequence(), bat.control_sequence(), 5.0) <= 1e-5);
        CHECK((rr.u_applied - rb.u_applied).norm() <= 1e-5 * 5.0);
        if (k == 1) {
          const auto& pr = ref.last_propagation();
          const auto& pb = bat.last_propagation();
          REQUIRE(pr.free_energies.size() == pb.free_energies.size());
          CHECK(worst_rel(pr.free_energies, pb.free_energies) <= 1e-5);
          CHECK(pr.chosen == pb.chosen);
        }
      }
    }
  }
}

TEST_CASE("batched results do not depend on the thread count", "[rmppi][batched]") {
  // The blocks form a fixed number of groups whose sums are merged in order (batched.hpp).
  const auto s1 = circle_settings(1, 1000), s2 = circle_settings(2, 1000);
  BatchedRmppi<DI, CircleCost<float>, Ilqg> a(circle_model(), circle_cost(), s1, circle_ilqg());
  BatchedRmppi<DI, CircleCost<float>, Ilqg> b(circle_model(), circle_cost(), s2, circle_ilqg());
  for (int k = 0; k < 3; ++k) {
    const Vec<float, 4> x = circle_state(k % 2 == 0 ? 0.0f : 0.3f);
    const auto ra = a.step(x), rb = b.step(x);
    CHECK(ra.u_applied == rb.u_applied);
    CHECK(a.control_sequence() == b.control_sequence());
    CHECK(a.last_weights() == b.last_weights());
  }
}

TEST_CASE("batched executor: strong guarantee and clear errors as the scalar one", "[rmppi][batched]") {
  const DiffDriveBenchmark<float> bench;
  BatchedMppi<DiffDriveModel<float>, DiffDriveCost<float>> bat(bench.model(), bench.cost(), bench.settings(64, 1, 3));
  const auto before = bat.control_sequence();
  Vec<float, 3> bad = bench.start();
  bad(1) = std::nanf("");
  CHECK_THROWS_AS(bat.step(bad), std::invalid_argument);
  CHECK(bat.control_sequence() == before);
  CHECK(bat.iteration() == 0);
  // Every rollout diverges (a NaN cost): uniform weights, finite controls, as the scalar executor.
  auto cost = bench.cost();
  cost.goal_weight = std::nanf("");
  BatchedMppi<DiffDriveModel<float>, DiffDriveCost<float>> nan_cost(bench.model(), cost, bench.settings(40, 2, 3));
  const auto r = nan_cost.step(bench.start());
  CHECK(r.u_applied.allFinite());
  for (const float w : nan_cost.last_weights()) CHECK(w == Approx(1.0f / 40));
}
