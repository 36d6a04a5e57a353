// LQR tracking gains for general step models: on a scalar linear model the gains equal the
// closed-form discrete algebraic Riccati solution; on the car model the feedback makes a
// perturbed car converge to the nominal trajectory where the open loop does not.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include "ccmkit/racing/lqr_feedback.hpp"
#include "ccmkit/racing/autorally_plant.hpp"

using namespace ccmkit;
using namespace ccmkit::racing;

namespace {
struct ScalarLinear {
  using Scalar = double;
  static constexpr int kNX = 1, kNU = 1;
  using State = Vec<double, 1>;
  using Control = Vec<double, 1>;
  double a = 1.1, b = 0.5;
  State step(const State& x, const Control& u) const { return State(a * x(0) + b * u(0)); }
  Control control_lower() const { return Control::Constant(-std::numeric_limits<double>::infinity()); }
  Control control_upper() const { return Control::Constant(std::numeric_limits<double>::infinity()); }
};
}  // namespace

TEST_CASE("LQR gains on a scalar linear model equal the closed-form DARE gain", "[racing]") {
  const ScalarLinear m;
  const double q = 2.0, r = 0.7, a = m.a, b = m.b;
  // b^2 P^2 + (r - q b^2 - a^2 r) P - q r = 0, positive root; K = -a b P / (r + b^2 P).
  const double c1 = r - q * b * b - a * a * r;
  const double P = (-c1 + std::sqrt(c1 * c1 + 4 * b * b * q * r)) / (2 * b * b);
  const double K = -a * b * P / (r + b * b * P);
  LqrTrackingProvider<ScalarLinear>::Weights w;
  w.Q(0, 0) = q;
  w.R(0, 0) = r;
  w.Qf(0, 0) = P;  // the stationary cost-to-go: every gain equals K
  const int T = 30;
  std::vector<ScalarLinear::State> xs(T + 1, ScalarLinear::State(0.3));
  std::vector<ScalarLinear::Control> us(T, ScalarLinear::Control(-0.1));
  LqrTrackingProvider<ScalarLinear> prov(m, w, -1);
  prov.update(xs.data(), us.data(), T);
  REQUIRE(prov.gains().size() == static_cast<std::size_t>(T));
  for (const auto& g : prov.gains()) CHECK(g(0, 0) == Approx(K).epsilon(1e-6));
  // Zero terminal weight: the first gain converges to K over a long horizon.
  w.Qf(0, 0) = 0;
  LqrTrackingProvider<ScalarLinear> prov0(m, w, -1);
  prov0.update(xs.data(), us.data(), T);
  CHECK(prov0.gains().front()(0, 0) == Approx(K).epsilon(1e-6));
  CHECK(prov0.gains().back()(0, 0) == Approx(0).margin(1e-9));  // last step: P_T = 0
  // The view: u correction = K_t (x - x_nom), t clamped to the horizon.
  const auto fb = prov0.feedback();
  CHECK(fb(0, ScalarLinear::State(1.0), ScalarLinear::State(0.5), ScalarLinear::Control(0))(0) == Approx(0.5 * K).epsilon(1e-6));
  CHECK(fb(1000, ScalarLinear::State(1.0), ScalarLinear::State(0.5), ScalarLinear::Control(0))(0) == Approx(0).margin(1e-9));
  w.R(0, 0) = -1;
  CHECK_THROWS_WITH(LqrTrackingProvider<ScalarLinear>(m, w, -1), Catch::Contains("R must be positive definite"));
}

TEST_CASE("LQR feedback brings a perturbed car back to the nominal trajectory", "[racing]") {
  using Car = AutorallyPlant<double>;
  const Car car = autorally_mismatched_model<double>();
  const int T = 100;
  std::vector<Car::State> xs(T + 1);
  std::vector<Car::Control> us(T);
  xs[0] = Car::State::Zero();
  xs[0](4) = 6.0;
  for (int t = 0; t < T; ++t) {
    us[t] = Car::Control(0.25 * std::sin(0.05 * t), 0.2);  // gentle S-bends
    xs[t + 1] = car.step(xs[t], us[t]);
  }
  LqrTrackingProvider<Car>::Weights w;
  w.Q.diagonal() << 2.0, 2.0, 4.0, 0.0, 1.0, 0.5, 0.2;
  w.R.diagonal() << 20.0, 20.0;
  w.Qf = w.Q;
  LqrTrackingProvider<Car> prov(car, w);
  prov.update(xs.data(), us.data(), T);
  const auto fb = prov.feedback();
  Car::State open = xs[0], closed = xs[0];
  open(1) = closed(1) = 0.8;    // 0.8 m to the left
  open(2) = closed(2) = 0.15 + 2 * 3.141592653589793;  // heading error (plus a full turn: wrapped)
  for (int t = 0; t < T; ++t) {
    open = car.step(open, us[t]);
    Car::Control u = us[t] + fb(t, closed, xs[t], us[t]);
    closed = car.step(closed, car.clamp(u));
  }
  auto pos_err = [&](const Car::State& x) { return (x.head<2>() - xs[T].head<2>()).norm(); };
  INFO("position error after 2 s: open loop " << pos_err(open) << ", with feedback " << pos_err(closed));
  CHECK(pos_err(closed) < 0.2);
  CHECK(pos_err(open) > 1.0);
}

TEST_CASE("LQR provider: a non-finite nominal trajectory gives zero gains for the pass", "[racing]") {
  using Car = AutorallyPlant<float>;
  const Car car = autorally_mismatched_model<float>();
  const int T = 20;
  std::vector<Car::State> xs(T + 1, Car::State::Zero());
  std::vector<Car::Control> us(T, Car::Control(0.1f, 0.2f));
  xs[0](4) = 6.0f;
  for (int t = 0; t < T; ++t) xs[t + 1] = car.step(xs[t], us[t]);
  LqrTrackingProvider<Car>::Weights w;
  LqrTrackingProvider<Car> prov(car, w);
  prov.update(xs.data(), us.data(), T);
  double norm = 0;
  for (const auto& g : prov.gains()) norm = std::max(norm, double(g.cwiseAbs().maxCoeff()));
  CHECK(norm > 0.01);  // finite trajectory: gains
  // The shared update function (also the GPU provider's) reports the same gains.
  std::vector<Mat<double, 2, 7>> work(T);
  std::vector<LqrJacobians<7, 2>> jac(T);
  std::vector<LqrTrackingProvider<Car>::Gain> gains(T);
  CHECK(lqr_tracking_gains(car, w, xs.data(), us.data(), T, jac.data(), work.data(), gains.data()));
  for (int t = 0; t < T; ++t) CHECK(gains[t] == prov.gains()[t]);
  xs[7](5) = std::numeric_limits<float>::quiet_NaN();
  prov.update(xs.data(), us.data(), T);
  REQUIRE(prov.gains().size() == static_cast<std::size_t>(T));
  for (const auto& g : prov.gains()) CHECK(g.isZero(0.0f));
  CHECK_FALSE(lqr_tracking_gains(car, w, xs.data(), us.data(), T, jac.data(), work.data(), gains.data()));
  for (const auto& g : gains) CHECK(g.isZero(0.0f));
  xs[7](5) = 0.0f;
  us[3](1) = std::numeric_limits<float>::infinity();
  prov.update(xs.data(), us.data(), T);
  for (const auto& g : prov.gains()) CHECK(g.isZero(0.0f));
}

TEST_CASE("LQR update in phases: Jacobian items in any order, then the recursion, give the gains of the one-pass recursion", "[racing]") {
  // The GPU's parallel update computes phase 1 (one item per nominal point and Jacobian column) in
  // threads of unknown order; the reference is ilqg::tracking_gain_recursion linearising inside its
  // own backward loop (FiniteDifferenceModel), the provider update before the phases existed.
  using Car = AutorallyPlant<float>;
  const Car car = autorally_mismatched_model<float>();
  const int T = 30;
  std::vector<Car::State> xs(T + 1, Car::State::Zero());
  std::vector<Car::Control> us(T);
  xs[0](4) = 7.0f;
  for (int t = 0; t < T; ++t) {
    us[static_cast<std::size_t>(t)] = Car::Control(0.4f * std::sin(0.3f * float(t)), 0.3f);
    xs[static_cast<std::size_t>(t + 1)] = car.step(xs[static_cast<std::size_t>(t)], us[static_cast<std::size_t>(t)]);
  }
  LqrWeights<7, 2> w;
  w.Q.diagonal() << 2, 2, 4, 0, 1, 0.5, 0.2;
  w.R *= 20;
  const FiniteDifferenceModel<Car> fd{&car, w.state_step, w.control_step};
  std::vector<Mat<double, 2, 7>> K_ref(T), K_work(T);
  REQUIRE(ilqg::tracking_gain_recursion(fd, xs.data(), us.data(), T, w.Q, w.R, w.Qf, K_ref.data()));
  // Phase 1 items in a scrambled order (i -> i * 37 mod n visits every item once: 37 and n coprime).
  const int n = T * 9;
  REQUIRE(std::gcd(37, n) == 1);
  std::vector<LqrJacobians<7, 2>> jac(T);
  for (auto& J : jac) J.A.setConstant(-1), J.B.setConstant(-1);
  for (int k = 0; k < n; ++k) lqr_linearise_item(car, w, xs.data(), us.data(), (k * 37) % n, jac.data());
  for (int t = 0; t < T; t += 7) {
    Mat<double, 7, 7> A;
    Mat<double, 7, 2> B;
    finite_difference_jacobians(car, xs[static_cast<std::size_t>(t)], us[static_cast<std::size_t>(t)], w.state_step, w.control_step, A, B);
    CHECK(jac[static_cast<std::size_t>(t)].A == A);
    CHECK(jac[static_cast<std::size_t>(t)].B == B);
  }
  std::vector<Mat<float, 2, 7>> gains(T);
  REQUIRE(lqr_inputs_finite<Car>(w, xs.data(), us.data(), T));
  REQUIRE(lqr_gains_from_jacobians(car, w, xs.data(), us.data(), T, jac.data(), K_work.data(), gains.data()));
  for (int t = 0; t < T; ++t) {
    CHECK(K_work[static_cast<std::size_t>(t)] == K_ref[static_cast<std::size_t>(t)]);  // bit for bit
    CHECK(gains[static_cast<std::size_t>(t)] == K_ref[static_cast<std::size_t>(t)].cast<float>());
  }
  // A Jacobian left non-finite (an item not computed) is a breakdown: zero gains.
  jac[5].A(2, 3) = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(lqr_gains_from_jacobians(car, w, xs.data(), us.data(), T, jac.data(), K_work.data(), gains.data()));
  for (const auto& g : gains) CHECK(g.isZero(0.0f));
}
