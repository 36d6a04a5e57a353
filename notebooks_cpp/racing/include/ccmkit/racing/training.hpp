#pragma once
// Logging plant data and fitting the 6-32-32-4 tanh network of NeuralCarModel with plain
// Eigen (no ML framework).
//
// Data: the plant is driven around the track by a pure-pursuit driver whose steering and throttle
// are perturbed by Ornstein-Uhlenbeck noise and whose target speed is redrawn every few seconds,
// so the log covers slip, braking and the friction-circle regime; the car is put back on the centre
// line (half of the time at standstill, so that launches are logged) when it leaves the track,
// tips or rolls backwards. Each logged transition is (x_t, u_t, x_{t+1}).
// Targets: finite-difference derivatives (x_{t+1} - x_t)_{3:6} / dt of (roll, vx, vy, yaw_rate),
// which is exactly what the model's forward-Euler step needs to reproduce x_{t+1}.
// Loss (normalised units): L = (1 / (2 B)) sum_b || net(z_n,b) - t_n,b ||^2 over a minibatch of B,
// with t_n = (target - output_mean) ./ output_scale and z_n likewise from the training data's
// mean and standard deviation. Optimiser: Adam (Kingma & Ba) with bias correction.

#include <cstdint>
#include <string>
#include <vector>

#include "ccmkit/racing/track.hpp"
#include "ccmkit/racing/autorally_plant.hpp"
#include "ccmkit/racing/neural_car_model.hpp"

namespace ccmkit::racing {

using CarState = Vec<double, 7>;
using CarControl = Vec<double, 2>;

struct Transition {
  CarState x;
  CarControl u;
  CarState x_next;
};

/// Pure pursuit on the centre line with a proportional speed loop (used to log data, to start
/// races and as a sanity baseline).
struct PurePursuitDriver {
  double lookahead_base = 2.0;     // [m]
  double lookahead_per_speed = 0.3;  // [s]: lookahead = base + this * |vx|
  double wheelbase = 0.57;         // [m]
  double max_steer_angle = 0.38;   // road-wheel angle at command 1 [rad]
  double speed_gain = 0.25;        // throttle per m/s of speed error
  double throttle_feedforward = 0.1;

  /// Control for state x at target speed; s_hint is the car's previous centre-line arc length.
  CarControl operator()(const Track& track, const CarState& x, double target_speed, double s_hint) const;
};

struct DataCollectionSettings {
  double duration = 300.0;        // simulated seconds of driving [s]
  double speed_min = 3.0;         // target speeds drawn uniformly in [min, max] [m/s]
  double speed_max = 11.0;
  double speed_period = 4.0;      // a new target speed every this many seconds [s]
  double steer_noise = 0.25;      // stationary std of the OU perturbation of steering [-]
  double throttle_noise = 0.25;   // ... of throttle [-]
  double noise_time = 0.3;        // OU correlation time [s]
  std::uint64_t seed = 7;
};

/// Drives `plant` (its dt is the logging period) and returns the transitions. Throws
/// std::invalid_argument on a non-positive duration/period or speed_min > speed_max.
std::vector<Transition> collect_plant_data(const AutorallyPlant<double>& plant, const Track& track,
                                           const DataCollectionSettings& settings);

struct TrainingSettings {
  int epochs = 40;
  int batch_size = 128;
  double learning_rate = 3e-3;   // Adam step size, decayed linearly to 10 % over the epochs
  double beta1 = 0.9, beta2 = 0.999, epsilon = 1e-8;
  std::uint64_t seed = 11;       // initialisation (Glorot uniform) and shuffling
};

struct TrainingReport {
  double initial_train_error = 0, initial_holdout_error = 0;
  double final_train_error = 0, final_holdout_error = 0;
  std::vector<double> holdout_error_per_epoch;
};

/// Gradient of the minibatch loss with respect to every weight (same shapes as the model).
struct NetworkGradient {
  Eigen::MatrixXd W1, W2, W3;
  Eigen::VectorXd b1, b2, b3;
};

/// Loss L (see header comment) of the raw network on normalised inputs Zn (6 x B) and targets
/// Tn (4 x B), and its gradient when `grad` is non-null (backpropagation).
double network_loss(const NeuralCarModel<double>& model, const Eigen::MatrixXd& Zn, const Eigen::MatrixXd& Tn,
                    NetworkGradient* grad);

/// Fits a NeuralCarModel (dt taken from the data's plant, passed in) to `train`; the report's
/// errors are one_step_error() on `train` / `holdout`. Throws std::invalid_argument on empty data
/// or bad settings.
NeuralCarModel<double> train_network(const std::vector<Transition>& train, const std::vector<Transition>& holdout,
                                     double dt, const TrainingSettings& settings, TrainingReport* report = nullptr);

/// Per-component standard deviations of the finite-difference targets of `data` (used to
/// normalise errors so that 1 means "as bad as predicting the mean").
Vec<double, 4> target_scale(const std::vector<Transition>& data, double dt);

/// Normalised one-step prediction error of any car model with step(x, u):
///   mean over samples and the four dynamic states of ((step(x,u) - x_next)_{3:6} / (dt scale))^2.
template <class Model>
double one_step_error(const Model& model, const std::vector<Transition>& data, double dt, const Vec<double, 4>& scale) {
  double sum = 0;
  for (const auto& tr : data) {
    const CarState pred = model.step(tr.x, tr.u);
    const Vec<double, 4> e = (pred - tr.x_next).template tail<4>().cwiseQuotient(scale) / dt;
    sum += e.squaredNorm();
  }
  return data.empty() ? 0.0 : sum / (4.0 * static_cast<double>(data.size()));
}

/// JSON persistence of the network (weights, normalisation, dt). load throws std::runtime_error
/// when the file is missing or its shapes do not match 6-32-32-4.
void save_network(const NeuralCarModel<double>& model, const std::string& path);
NeuralCarModel<double> load_network(const std::string& path);

}  // namespace ccmkit::racing
