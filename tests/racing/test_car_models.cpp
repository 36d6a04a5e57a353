// Car models of the racing benchmark: the plant stays finite under extreme inputs, reproduces the
// kinematic (low-speed) steady-state yaw rate and the exact kinematics, rolls outwards; the
// network model evaluates exactly the documented 6-32-32-4 tanh forward pass.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "ccmkit/racing/autorally_plant.hpp"
#include "ccmkit/racing/neural_car_model.hpp"

using namespace ccmkit;
using Plant = AutorallyPlant<double>;
using State = Plant::State;
using Control = Plant::Control;

namespace {
State moving(double vx) {
  State x = State::Zero();
  x(Plant::kVx) = vx;
  return x;
}
}  // namespace

TEST_CASE("plant stays finite under full lock and full throttle (and brake) for 60 s", "[racing]") {
  for (const Plant& plant : {Plant{}, autorally_mismatched_model<double>()}) {
    for (double steer : {-0.99, 0.99, 5.0}) {         // 5.0: out of range, must be clamped
      for (double throttle : {0.65, -0.99, 3.0}) {
        for (double v0 : {0.0, 10.0, 20.0}) {
          State x = moving(v0);
          double max_speed = 0;
          CarDisturbance<double> dist;
          dist.friction_scale = 0.3;
          dist.lateral_accel = 8.0;
          for (int k = 0; k < 3000; ++k) {
            Control u(steer, throttle);
            // Alternate pushes and slippery ground in the second half.
            x = k < 1500 ? plant.step(x, u) : plant.step(x, u, (k / 50) % 2 ? dist : CarDisturbance<double>{});
            REQUIRE(x.allFinite());
            max_speed = std::max(max_speed, std::hypot(x(4), x(5)));
          }
          INFO("steer " << steer << " throttle " << throttle << " v0 " << v0 << " max speed " << max_speed);
          CHECK(max_speed < 25.0);
        }
      }
    }
  }
}

TEST_CASE("plant: straight-line acceleration, top speed and braking without reversing", "[racing]") {
  const Plant plant;
  State x = State::Zero();
  for (int k = 0; k < 2500; ++k) x = plant.step(x, Control(0.0, 0.65));
  // Top speed where drive force balances drag and rolling resistance (drive below saturation).
  CHECK(std::abs(x(Plant::kVy)) < 1e-9);
  CHECK(x(Plant::kVx) > 12.0);
  CHECK(x(Plant::kVx) < 20.0);
  for (int k = 0; k < 500; ++k) x = plant.step(x, Control(0.0, -0.99));
  CHECK(x(Plant::kVx) > -0.05);
  CHECK(x(Plant::kVx) < 0.3);
  // Kinematics: px advanced, py did not, yaw unchanged.
  CHECK(x(Plant::kPx) > 100.0);
  CHECK(std::abs(x(Plant::kPy)) < 1e-9);
}

TEST_CASE("plant: slow steady cornering matches the kinematic bicycle yaw rate and rolls outwards", "[racing]") {
  const Plant plant;
  const double steer = 0.3;
  State x = moving(2.0);
  for (int k = 0; k < 1500; ++k) {
    // Hold about 2 m/s with a simple speed loop.
    const double throttle = 0.1 + 0.5 * (2.0 - x(Plant::kVx));
    x = plant.step(x, Control(steer, throttle));
  }
  const double delta = steer * plant.max_steer_angle;
  const double speed = std::hypot(x(Plant::kVx), x(Plant::kVy));
  const double kinematic_rate = speed * std::tan(delta) / (plant.lf + plant.lr);
  INFO("yaw rate " << x(Plant::kYawRate) << " kinematic " << kinematic_rate);
  CHECK(x(Plant::kYawRate) == Approx(kinematic_rate).epsilon(0.08));
  CHECK(x(Plant::kRoll) > 0.0);  // left turn: body leans right (positive roll)
  // Quasi-static roll: m h a_y + m g h sin(roll) = M_s(roll) with a_y = v r.
  const double a_y = speed * x(Plant::kYawRate);
  const double roll = x(Plant::kRoll);
  const double residual = plant.mass * plant.cg_height * (a_y + plant.gravity * std::sin(roll)) -
                          plant.roll_moment_max * std::tanh(plant.roll_stiffness * roll / plant.roll_moment_max);
  CHECK(std::abs(residual) < 0.05 * plant.mass * plant.cg_height * a_y);
}

TEST_CASE("plant: the RK4 step converges at fourth order in the sub-step", "[racing]") {
  Plant coarse, fine;
  coarse.substeps = 2;
  fine.substeps = 4;
  Plant ref;
  ref.substeps = 256;
  State x0 = moving(8.0);
  x0(Plant::kVy) = 0.5;
  x0(Plant::kYawRate) = 0.8;
  x0(Plant::kRoll) = 0.05;
  const Control u(0.5, 0.4);
  const double e_coarse = (coarse.step(x0, u) - ref.step(x0, u)).norm();
  const double e_fine = (fine.step(x0, u) - ref.step(x0, u)).norm();
  INFO("errors " << e_coarse << " " << e_fine);
  CHECK(e_coarse / e_fine > 10.0);  // 16 for an exact fourth-order method
}

TEST_CASE("plant: lower friction lowers the steady lateral acceleration at full lock", "[racing]") {
  const Plant plant;
  auto lateral_accel = [&](double friction) {
    CarDisturbance<double> d;
    d.friction_scale = friction;
    State x = moving(6.0);
    double sum = 0;
    for (int k = 0; k < 400; ++k) {
      const double throttle = 0.1 + 0.5 * (6.0 - x(Plant::kVx));
      x = plant.step(x, Control(0.99, throttle), d);
      if (k >= 200) sum += std::hypot(x(Plant::kVx), x(Plant::kVy)) * std::abs(x(Plant::kYawRate));
    }
    return sum / 200.0;
  };
  const double grip = lateral_accel(1.0), slippery = lateral_accel(0.5);
  INFO("lateral accel " << grip << " vs " << slippery);
  CHECK(grip <= plant.mu * plant.gravity * 1.05);
  CHECK(slippery < 0.7 * grip);
}

TEST_CASE("the mismatched analytic model differs from the plant but agrees qualitatively", "[racing]") {
  const Plant plant;
  const Plant model = autorally_mismatched_model<double>();
  State x = moving(7.0);
  x(Plant::kVy) = 0.3;
  const Control u(0.4, 0.3);
  const State a = plant.step(x, u), b = model.step(x, u);
  CHECK((a - b).norm() > 1e-3);
  CHECK((a - b).norm() < 0.5);
  CHECK(a(Plant::kYawRate) * b(Plant::kYawRate) > 0);
}

TEST_CASE("neural model: forward pass, normalisation and kinematics match a hand-written loop", "[racing]") {
  using Net = NeuralCarModel<double>;
  Net net;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> N(0.0, 0.4);
  auto fill = [&](auto& m) {
    for (int i = 0; i < m.rows(); ++i)
      for (int j = 0; j < m.cols(); ++j) m(i, j) = N(rng);
  };
  fill(net.W1), fill(net.b1), fill(net.W2), fill(net.b2), fill(net.W3), fill(net.b3), fill(net.input_mean), fill(net.output_mean);
  net.input_scale << 0.1, 5, 1, 2, 0.5, 0.4;
  net.output_scale << 1, 3, 2, 4;
  State x;
  x << 1.0, -2.0, 0.7, 0.05, 6.0, 0.4, 0.9;
  const Control u(0.3, 0.9);  // throttle above 0.65: must be clamped
  const double z[6] = {0.05, 6.0, 0.4, 0.9, 0.3, 0.65};
  double zn[6], h1[32], h2[32], out[4];
  for (int i = 0; i < 6; ++i) zn[i] = (z[i] - net.input_mean(i)) / net.input_scale(i);
  for (int i = 0; i < 32; ++i) {
    double a = net.b1(i);
    for (int j = 0; j < 6; ++j) a += net.W1(i, j) * zn[j];
    h1[i] = std::tanh(a);
  }
  for (int i = 0; i < 32; ++i) {
    double a = net.b2(i);
    for (int j = 0; j < 32; ++j) a += net.W2(i, j) * h1[j];
    h2[i] = std::tanh(a);
  }
  for (int i = 0; i < 4; ++i) {
    double a = net.b3(i);
    for (int j = 0; j < 32; ++j) a += net.W3(i, j) * h2[j];
    out[i] = net.output_mean(i) + net.output_scale(i) * a;
  }
  const State xn = net.step(x, u);
  const double dt = net.dt;
  CHECK(xn(0) == Approx(x(0) + dt * (x(4) * std::cos(x(2)) - x(5) * std::sin(x(2)))).epsilon(1e-12));
  CHECK(xn(1) == Approx(x(1) + dt * (x(4) * std::sin(x(2)) + x(5) * std::cos(x(2)))).epsilon(1e-12));
  CHECK(xn(2) == Approx(x(2) + dt * x(6)).epsilon(1e-12));
  for (int i = 0; i < 4; ++i) CHECK(xn(3 + i) == Approx(x(3 + i) + dt * out[i]).epsilon(1e-12));
  // Float evaluation agrees to single precision.
  const NeuralCarModel<float> netf = net.cast<float>();
  const Vec<float, 7> xf = netf.step(x.cast<float>(), u.cast<float>());
  CHECK((xf.cast<double>() - xn).cwiseAbs().maxCoeff() < 1e-4);
}

#if defined(CCMKIT_RACING_TEST_LANES)
// The lane forms (one sample per SIMD lane, rmppi's batched executor) against the scalar float
// models, cost, cost map and gain view, sample by sample. xsimd's atan/tanh/sin/cos differ from
// libm's by a few ulp, so the tolerances are float rounding amplified by the 4 RK4 sub-steps.
#include "ccmkit/racing/costs.hpp"
#include "ccmkit/racing/lqr_feedback.hpp"
#include "ccmkit/rmppi/batched.hpp"

namespace {
using L = rmppi::FloatLanes;
constexpr int kW = lane_width<L>;

template <int N>
struct LaneBatch {
  std::array<Vec<float, N>, kW> samples;
  Vec<L, N> lanes() const {
    Vec<L, N> v;
    alignas(64) float buf[kW];
    for (int i = 0; i < N; ++i) {
      for (int j = 0; j < kW; ++j) buf[j] = samples[static_cast<std::size_t>(j)](i);
      v(i) = L::load_aligned(buf);
    }
    return v;
  }
};
template <int N>
Vec<float, N> lane_of(const Vec<L, N>& v, int j) {
  Vec<float, N> r;
  alignas(64) float buf[kW];
  for (int i = 0; i < N; ++i) {
    v(i).store_aligned(buf);
    r(i) = buf[j];
  }
  return r;
}
float lane_of(const L& v, int j) {
  alignas(64) float buf[kW];
  v.store_aligned(buf);
  return buf[j];
}

// Racing-like states (speeds up to 12 m/s, slip, roll, yaw rates) and controls beyond the box.
LaneBatch<7> random_states(std::mt19937_64& rng) {
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  LaneBatch<7> b;
  for (auto& x : b.samples) x << 20 * U(rng), 20 * U(rng), 3.f * U(rng), 0.3f * U(rng), 6.f + 6.f * U(rng), 2.f * U(rng), 3.f * U(rng);
  return b;
}
LaneBatch<2> random_controls(std::mt19937_64& rng) {
  std::uniform_real_distribution<float> U(-1.2f, 1.2f);
  LaneBatch<2> b;
  for (auto& u : b.samples) u << U(rng), U(rng);
  return b;
}

template <class Model>
void check_model_lanes(const Model& model, std::mt19937_64& rng, double tol) {
  const auto lanes = model.template cast<L>();
  for (int rep = 0; rep < 8; ++rep) {
    const LaneBatch<7> x = random_states(rng);
    const LaneBatch<2> u = random_controls(rng);
    const Vec<L, 7> xl = lanes.step(x.lanes(), u.lanes());
    for (int j = 0; j < kW; ++j) {
      const Vec<float, 7> ref = model.step(x.samples[static_cast<std::size_t>(j)], u.samples[static_cast<std::size_t>(j)]);
      const Vec<float, 7> got = lane_of(xl, j);
      for (int i = 0; i < 7; ++i) CHECK(std::abs(got(i) - ref(i)) <= tol * (1 + std::abs(ref(i))));
    }
  }
}
}  // namespace

TEST_CASE("lane forms: plant, analytic model and network step as the scalar float models, lane by lane", "[racing]") {
  std::mt19937_64 rng(11);
  check_model_lanes(AutorallyPlant<float>{}, rng, 2e-5);
  check_model_lanes(autorally_mismatched_model<float>(), rng, 2e-5);
  NeuralCarModel<double> net;
  std::normal_distribution<double> N(0.0, 0.4);
  auto fill = [&](auto& m) {
    for (int i = 0; i < m.rows(); ++i)
      for (int j = 0; j < m.cols(); ++j) m(i, j) = N(rng);
  };
  fill(net.W1), fill(net.b1), fill(net.W2), fill(net.b2), fill(net.W3), fill(net.b3), fill(net.input_mean), fill(net.output_mean);
  net.input_scale << 0.1, 5, 1, 2, 0.5, 0.4;
  net.output_scale << 1, 3, 2, 4;
  check_model_lanes(net.cast<float>(), rng, 2e-5);
  // The lane network keeps float weights (not 16 broadcast copies).
  static_assert(std::is_same_v<decltype(net.cast<float>().cast<L>().W2), Mat<float, 32, 32>>);
}

TEST_CASE("lane forms: AutoRally costs, cost map and LQR gain view as the scalar float ones, lane by lane", "[racing]") {
  // A 40 x 30 grid of 0.5 m: distance-like values and a rotating tangent, some nodes beyond 1.
  const int nx = 40, ny = 30;
  std::vector<float> d(nx * ny), tx(nx * ny), ty(nx * ny);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      d[j * nx + i] = 0.05f * float((i * 7 + j * 3) % 25);
      tx[j * nx + i] = std::cos(0.2f * float(i));
      ty[j * nx + i] = std::sin(0.2f * float(j));
    }
  racing::CostMapView<float> map{d.data(), tx.data(), ty.data(), nx, ny, -10.f, -8.f, 2.f};
  std::mt19937_64 rng(5);
  for (bool robust : {true, false}) {
    racing::AutorallyCost<float> cost;
    cost.map = map;
    cost.robust = robust;
    cost.p.target_speed = 7.f;
    const auto cost_l = cost.cast<L>();
    for (int rep = 0; rep < 16; ++rep) {
      const LaneBatch<7> x = random_states(rng);  // positions beyond the grid too (clamped reads)
      const Vec<L, 7> xl = x.lanes();
      const L c = cost_l.running(xl, rep);
      const auto crashed = cost_l.crashed(xl);
      const L m = cost_l.map(xl(0), xl(1));
      for (int j = 0; j < kW; ++j) {
        const Vec<float, 7>& xs = x.samples[static_cast<std::size_t>(j)];
        const float ref = cost.running(xs, rep);
        CHECK(std::abs(lane_of(c, j) - ref) <= 1e-4f * (1 + std::abs(ref)));
        CHECK(lane_of(m, j) == Approx(map(xs(0), xs(1))).margin(1e-6));
        alignas(64) float mask[kW];
        where<L>(crashed, L(1.f), L(0.f)).store_aligned(mask);
        CHECK((mask[j] == 1.f) == cost.crashed(xs));
      }
    }
  }
  std::vector<Mat<float, 2, 7>> gains(5);
  for (auto& g : gains) g = Mat<double, 2, 7>::Random().cast<float>();
  const racing::GainScheduleView<float, 7, 2> view{gains.data(), 5, 2};
  const auto view_l = view.cast<L>();
  for (int t : {0, 3, 9}) {
    const LaneBatch<7> x = random_states(rng), xn = random_states(rng);
    const Vec<L, 2> k = view_l(t, x.lanes(), xn.lanes(), Vec<L, 2>::Zero());
    for (int j = 0; j < kW; ++j) {
      const Vec<float, 2> ref = view(t, x.samples[static_cast<std::size_t>(j)], xn.samples[static_cast<std::size_t>(j)], Vec<float, 2>::Zero());
      CHECK((lane_of(k, j) - ref).cwiseAbs().maxCoeff() <= 1e-4f * (1 + ref.cwiseAbs().maxCoeff()));
    }
  }
}
#endif
