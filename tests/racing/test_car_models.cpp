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
