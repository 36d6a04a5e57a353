// The free-energy estimator against the closed form of a linear-Gaussian problem, and MPPI's
// first control against the LQR control of the equivalent deterministic problem. Also (issue 34) the
// ThreadPool's thread bound and interruption, kept here to avoid a new translation unit.
#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>

#include "ccmkit/rmppi/thread_pool.hpp"
#include "ccmkit/systems/interrupt.hpp"
#include "rmppi_test_helpers.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;
using namespace ccmkit::rmppi::test;

namespace {

// Stacked linear map of the Euler double integrator: X = (x_1..x_T) = Phi x0 + G V.
struct LinearStack {
  Eigen::MatrixXd Phi, G, Qblk;
};

LinearStack stack(const DIModel& m, int T, const Eigen::Matrix4d& Q, const Eigen::Matrix4d& Qf) {
  const Eigen::Matrix4d A = Eigen::Matrix4d::Identity() + m.system.A(State4::Zero()) * m.dt;
  const Eigen::Matrix<double, 4, 2> B = m.system.B(State4::Zero()) * m.dt;
  LinearStack s;
  s.Phi = Eigen::MatrixXd::Zero(4 * T, 4);
  s.G = Eigen::MatrixXd::Zero(4 * T, 2 * T);
  s.Qblk = Eigen::MatrixXd::Zero(4 * T, 4 * T);
  Eigen::Matrix4d Ak = Eigen::Matrix4d::Identity();
  for (int t = 1; t <= T; ++t) {
    Ak = A * Ak;
    s.Phi.block(4 * (t - 1), 0, 4, 4) = Ak;
    for (int j = 0; j < t; ++j) {
      Eigen::Matrix4d P = Eigen::Matrix4d::Identity();
      for (int k = 0; k < t - 1 - j; ++k) P = A * P;
      s.G.block(4 * (t - 1), 2 * j, 4, 2) = P * B;
    }
    s.Qblk.block(4 * (t - 1), 4 * (t - 1), 4, 4) = Q + (t == T ? Qf : Eigen::Matrix4d::Zero());
  }
  return s;
}

}  // namespace

TEST_CASE("Free-energy estimate matches the linear-Gaussian closed form (3 sigma)", "[rmppi][free_energy]") {
  const int T = 8;
  const DIModel model = di_model(0.1);
  QuadraticTrackingCost<double, 4> cost;
  cost.Q = Vec<double, 4>(2.0, 1.0, 0.5, 0.5).asDiagonal();
  cost.Qf = Vec<double, 4>(4.0, 4.0, 1.0, 1.0).asDiagonal();
  Settings<double, 2> s;
  s.samples = 20000;
  s.horizon = T;
  s.lambda = 2.0;
  s.sigma << 1.0, 0.3, 0.3, 0.6;
  s.beta = 0.0;
  const State4 x0 = state(1.0, -0.5, 0.3, 0.2);

  // Closed form: S(V) = 1/2 V^T H V + g^T V + c with V ~ P = N(0, Sigma_blk);
  // F = c + lambda/2 log det(I + Sigma_blk H / lambda) - 1/(2 lambda) g^T (Sigma_blk^-1 + H/lambda)^-1 g.
  const LinearStack L = stack(model, T, cost.Q, cost.Qf);
  const Eigen::MatrixXd H = L.G.transpose() * L.Qblk * L.G;
  const Eigen::VectorXd z = L.Phi * x0;
  const Eigen::VectorXd g = L.G.transpose() * L.Qblk * z;
  const double c = 0.5 * z.dot(L.Qblk * z);
  Eigen::MatrixXd Sb = Eigen::MatrixXd::Zero(2 * T, 2 * T);
  for (int t = 0; t < T; ++t) Sb.block(2 * t, 2 * t, 2, 2) = s.sigma;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(2 * T, 2 * T);
  const double logdet = Eigen::PartialPivLU<Eigen::MatrixXd>(I + Sb * H / s.lambda).determinant();
  const Eigen::MatrixXd P = Sb.inverse() + H / s.lambda;
  const double F_exact = c + 0.5 * s.lambda * std::log(logdet) - g.dot(P.ldlt().solve(g)) / (2 * s.lambda);

  // Sample around a non-zero sequence, so the likelihood-ratio term (and its sign) matters. (Far
  // from the optimum the weights become heavy-tailed: positive Jensen bias, se underestimated.)
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    s.seed = seed;
    Mppi<DIModel, QuadraticTrackingCost<double, 4>> mppi(model, cost, s);
    std::vector<Control2> U(T);
    for (int t = 0; t < T; ++t) U[static_cast<std::size_t>(t)] = Control2(-0.3 + 0.02 * t, 0.2);
    mppi.set_control_sequence(U);
    const FreeEnergy<double> f = mppi.optimize(x0);
    INFO("seed " << seed << " F_MC " << f.value << " +- " << f.std_error << " exact " << F_exact);
    CHECK(std::abs(f.value - F_exact) < 3 * f.std_error + 1e-9);
    CHECK(f.std_error < 0.05 * std::abs(F_exact));  // the test has power
  }
}

TEST_CASE("MPPI on a linear-quadratic problem approaches the LQR control as samples grow", "[rmppi][lqr]") {
  // With V ~ N(U, Sigma) and P = N(0, Sigma), MPPI's fixed point is the mean of
  // q* ∝ exp(-S/lambda) p: the minimiser of S(V) + lambda/2 sum v^T Sigma^-1 v, i.e. the LQ problem
  // with stage cost 1/2 x^T Q x (x_1..x_T), terminal 1/2 x^T Qf x and control cost 1/2 u^T R u,
  // R = lambda Sigma^-1. Its first control is the finite-horizon LQR control -K_0 x0.
  const int T = 20;
  const DIModel model = di_model(0.05);
  QuadraticTrackingCost<double, 4> cost;
  cost.Q = Vec<double, 4>(5.0, 5.0, 0.5, 0.5).asDiagonal();
  cost.Qf = Vec<double, 4>(20.0, 20.0, 2.0, 2.0).asDiagonal();
  Settings<double, 2> s;
  s.horizon = T;
  s.lambda = 1.0;
  s.sigma << 0.5, 0.1, 0.1, 0.4;
  const State4 x0 = state(1.0, -0.5, 0.0, 0.3);

  const Eigen::Matrix4d A = Eigen::Matrix4d::Identity() + model.system.A(x0) * model.dt;
  const Eigen::Matrix<double, 4, 2> B = model.system.B(x0) * model.dt;
  const Eigen::Matrix2d R = s.lambda * s.sigma.inverse();
  Eigen::Matrix4d V = cost.Q + cost.Qf;  // value Hessian at x_T
  Eigen::Matrix<double, 2, 4> K;
  for (int t = T - 1; t >= 0; --t) {
    K = (R + B.transpose() * V * B).ldlt().solve(B.transpose() * V * A);
    if (t > 0) V = cost.Q + A.transpose() * V * (A - B * K);
  }
  const Control2 u_lqr = -K * x0;

  auto error_for = [&](int samples) {
    double err = 0;
    for (std::uint64_t seed = 0; seed < 3; ++seed) {
      s.samples = samples;
      s.seed = seed;
      Mppi<DIModel, QuadraticTrackingCost<double, 4>> mppi(model, cost, s);
      for (int it = 0; it < 4; ++it) mppi.optimize(x0);
      err += (mppi.control_sequence()[0] - u_lqr).norm() / 3;
    }
    return err;
  };
  const double e_small = error_for(64), e_mid = error_for(512), e_large = error_for(8192);
  INFO("u_lqr " << u_lqr.transpose() << " errors " << e_small << " " << e_mid << " " << e_large);
  CHECK(e_mid < e_small);
  CHECK(e_large < e_mid);
  CHECK(e_large < 0.03 * u_lqr.norm());
}

// ---- ThreadPool: thread bound and interruption (issue 34; here to avoid a new translation unit) ----

namespace {
std::atomic<int> g_polls_before_stop{-1};  // < 0: never stop
bool test_interrupt_hook() {
  const int left = g_polls_before_stop.load();
  if (left < 0) return false;
  if (left == 0) return true;
  g_polls_before_stop.store(left - 1);
  return false;
}
struct HookGuard {
  explicit HookGuard(int polls) {
    g_polls_before_stop.store(polls);
    ccmkit::set_interrupt_hook(&test_interrupt_hook);
  }
  ~HookGuard() { ccmkit::set_interrupt_hook(nullptr); }
};
}  // namespace

TEST_CASE("ThreadPool: thread count bounded, interruption stops parallel_for and the pool stays usable", "[rmppi][thread_pool]") {
  using ccmkit::rmppi::ThreadPool;
  REQUIRE_THROWS_WITH(ThreadPool(0), Catch::Contains("threads = 0, expected 1..256"));
  REQUIRE_THROWS_WITH(ThreadPool(ThreadPool::kMaxThreads + 1), Catch::Contains("expected 1..256"));
  for (int threads : {1, 3}) {
    ThreadPool pool(threads);
    std::vector<int> hits(1000, 0);
    auto count = [&](int b, int e) {
      for (int i = b; i < e; ++i) ++hits[static_cast<std::size_t>(i)];
    };
    {
      // With a hook that never stops: pieces of kInterruptPiece, every item exactly once.
      HookGuard hook(-1);
      pool.parallel_for(1000, count);
      for (int h : hits) REQUIRE(h == 1);
    }
    {
      // A hook that stops after a few polls: Interrupted, not every item done.
      HookGuard hook(3);
      REQUIRE_THROWS_AS(pool.parallel_for(1000, count), ccmkit::Interrupted);
      int done = 0;
      for (int h : hits) done += h - 1;
      REQUIRE(done < 1000);
    }
    // Without a hook the pool works as before.
    std::fill(hits.begin(), hits.end(), 0);
    pool.parallel_for(1000, count);
    for (int h : hits) REQUIRE(h == 1);
  }
}
