#include "ccmkit/racing/training.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>

#include "ccmkit/systems/atomic_file.hpp"

namespace ccmkit::racing {
namespace {

using Model = NeuralCarModel<double>;
constexpr double kPi = 3.141592653589793;

double wrap_angle(double a) { return std::remainder(a, 2.0 * kPi); }

Vec<double, 6> raw_input(const Transition& tr) {
  Model m;  // only for the clamping convention of input()
  return m.input(tr.x, tr.u);
}

Vec<double, 4> raw_target(const Transition& tr, double dt) { return (tr.x_next - tr.x).tail<4>() / dt; }

// Glorot-uniform initialisation.
template <class M>
void glorot(M& w, std::mt19937_64& rng) {
  const double a = std::sqrt(6.0 / static_cast<double>(w.rows() + w.cols()));
  std::uniform_real_distribution<double> U(-a, a);
  for (int i = 0; i < w.rows(); ++i)
    for (int j = 0; j < w.cols(); ++j) w(i, j) = U(rng);
}

struct AdamState {
  Eigen::MatrixXd m, v;
  void init(Eigen::Index r, Eigen::Index c) {
    m = Eigen::MatrixXd::Zero(r, c);
    v = Eigen::MatrixXd::Zero(r, c);
  }
};

template <class P, class G>
void adam_update(P& param, const G& grad, AdamState& st, double lr, const TrainingSettings& s, int step) {
  st.m = s.beta1 * st.m + (1 - s.beta1) * grad;
  st.v = s.beta2 * st.v + (1 - s.beta2) * grad.cwiseProduct(grad);
  const double c1 = 1 - std::pow(s.beta1, step), c2 = 1 - std::pow(s.beta2, step);
  const Eigen::MatrixXd upd = (lr / c1) * st.m.array() / ((st.v.array() / c2).sqrt() + s.epsilon);
  param -= upd;
}

}  // namespace

CarControl PurePursuitDriver::operator()(const Track& track, const CarState& x, double target_speed, double s_hint) const {
  const Eigen::Vector2d p(x(0), x(1));
  const Track::Projection proj = track.project_near(p, s_hint, 10.0);
  const double lookahead = lookahead_base + lookahead_per_speed * std::abs(x(4));
  const Eigen::Vector2d goal = track.position(proj.s + lookahead);
  const Eigen::Vector2d d = goal - p;
  const double c = std::cos(x(2)), s = std::sin(x(2));
  const double bx = c * d.x() + s * d.y(), by = -s * d.x() + c * d.y();
  const double alpha = std::atan2(by, bx);
  const double steer_angle = std::atan(2.0 * wheelbase * std::sin(alpha) / std::max(d.norm(), 0.5));
  CarControl u;
  u(0) = std::clamp(steer_angle / max_steer_angle, -0.99, 0.99);
  u(1) = std::clamp(throttle_feedforward + speed_gain * (target_speed - x(4)), -0.99, 0.65);
  return u;
}

std::vector<Transition> collect_plant_data(const AutorallyPlant<double>& plant, const Track& track,
                                           const DataCollectionSettings& st) {
  if (!(st.duration > 0)) throw std::invalid_argument("collect_plant_data: duration must be > 0, got " + std::to_string(st.duration));
  if (!(st.speed_period > 0)) throw std::invalid_argument("collect_plant_data: speed_period must be > 0, got " + std::to_string(st.speed_period));
  if (!(st.noise_time > 0)) throw std::invalid_argument("collect_plant_data: noise_time must be > 0, got " + std::to_string(st.noise_time));
  if (!(st.speed_min >= 0 && st.speed_min <= st.speed_max))
    throw std::invalid_argument("collect_plant_data: need 0 <= speed_min <= speed_max, got " + std::to_string(st.speed_min) + ", " +
                                std::to_string(st.speed_max));
  const double dt = plant.dt;
  std::mt19937_64 rng(st.seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> N(0.0, 1.0);
  PurePursuitDriver driver;
  driver.wheelbase = plant.lf + plant.lr;
  driver.max_steer_angle = plant.max_steer_angle;

  auto place = [&](double& s_hint) {
    const double s0 = U(rng) * track.length();
    CarState x = CarState::Zero();
    const Eigen::Vector2d p = track.position(s0);
    x(0) = p.x();
    x(1) = p.y();
    x(2) = track.heading(s0);
    // Half of the restarts from (nearly) standstill so that the log covers launching the car.
    x(4) = U(rng) < 0.5 ? 0.0 : st.speed_min + (st.speed_max - st.speed_min) * U(rng);
    s_hint = s0;
    return x;
  };
  double s_hint = 0;
  CarState x = place(s_hint);
  double target = x(4);
  // OU noise, discretised exactly: n' = a n + sqrt(1 - a^2) sigma xi.
  const double a = std::exp(-dt / st.noise_time);
  const double b = std::sqrt(1 - a * a);
  Eigen::Vector2d noise = Eigen::Vector2d::Zero();

  const int steps = static_cast<int>(std::ceil(st.duration / dt));
  const int period_steps = std::max(1, static_cast<int>(std::lround(st.speed_period / dt)));
  std::vector<Transition> out;
  out.reserve(static_cast<std::size_t>(steps));
  for (int k = 0; k < steps; ++k) {
    if (k % period_steps == 0) target = st.speed_min + (st.speed_max - st.speed_min) * U(rng);
    noise(0) = a * noise(0) + b * st.steer_noise * N(rng);
    noise(1) = a * noise(1) + b * st.throttle_noise * N(rng);
    CarControl u = driver(track, x, target, s_hint);
    u(0) = std::clamp(u(0) + noise(0), -0.99, 0.99);
    u(1) = std::clamp(u(1) + noise(1), -0.99, 0.65);
    const CarState xn = plant.step(x, u);
    if (!xn.allFinite()) throw std::runtime_error("collect_plant_data: plant produced a non-finite state");
    out.push_back({x, u, xn});
    x = xn;
    x(2) = wrap_angle(x(2));
    const Track::Projection proj = track.project_near(x.head<2>(), s_hint, 10.0);
    s_hint = proj.s;
    if (proj.distance > track.half_width() + 1.0 || std::abs(x(3)) > 1.0 || x(4) < -0.5) x = place(s_hint);
  }
  return out;
}

Vec<double, 4> target_scale(const std::vector<Transition>& data, double dt) {
  if (data.empty()) throw std::invalid_argument("target_scale: empty data");
  Vec<double, 4> mean = Vec<double, 4>::Zero(), sq = Vec<double, 4>::Zero();
  for (const auto& tr : data) {
    const Vec<double, 4> t = raw_target(tr, dt);
    mean += t;
    sq += t.cwiseProduct(t);
  }
  const double n = static_cast<double>(data.size());
  mean /= n;
  Vec<double, 4> sd = (sq / n - mean.cwiseProduct(mean)).cwiseMax(0.0).cwiseSqrt();
  return sd.cwiseMax(1e-6);
}

double network_loss(const Model& model, const Eigen::MatrixXd& Zn, const Eigen::MatrixXd& Tn, NetworkGradient* grad) {
  const Eigen::Index B = Zn.cols();
  const Eigen::MatrixXd H1 = ((model.W1 * Zn).colwise() + model.b1).array().tanh().matrix();
  const Eigen::MatrixXd H2 = ((model.W2 * H1).colwise() + model.b2).array().tanh().matrix();
  const Eigen::MatrixXd Y = (model.W3 * H2).colwise() + model.b3;
  const Eigen::MatrixXd E = Y - Tn;
  const double loss = 0.5 * E.squaredNorm() / static_cast<double>(B);
  if (grad) {
    const Eigen::MatrixXd dY = E / static_cast<double>(B);
    grad->W3 = dY * H2.transpose();
    grad->b3 = dY.rowwise().sum();
    const Eigen::MatrixXd dA2 = ((model.W3.transpose() * dY).array() * (1.0 - H2.array().square())).matrix();
    grad->W2 = dA2 * H1.transpose();
    grad->b2 = dA2.rowwise().sum();
    const Eigen::MatrixXd dA1 = ((model.W2.transpose() * dA2).array() * (1.0 - H1.array().square())).matrix();
    grad->W1 = dA1 * Zn.transpose();
    grad->b1 = dA1.rowwise().sum();
  }
  return loss;
}

Model train_network(const std::vector<Transition>& train, const std::vector<Transition>& holdout, double dt,
                    const TrainingSettings& st, TrainingReport* report) {
  if (train.empty()) throw std::invalid_argument("train_network: empty training data");
  if (!(dt > 0)) throw std::invalid_argument("train_network: dt must be > 0, got " + std::to_string(dt));
  if (st.epochs < 0) throw std::invalid_argument("train_network: epochs must be >= 0, got " + std::to_string(st.epochs));
  if (st.batch_size < 1) throw std::invalid_argument("train_network: batch_size must be >= 1, got " + std::to_string(st.batch_size));
  if (!(st.learning_rate > 0)) throw std::invalid_argument("train_network: learning_rate must be > 0, got " + std::to_string(st.learning_rate));

  const Eigen::Index n = static_cast<Eigen::Index>(train.size());
  Eigen::MatrixXd Z(6, n), T(4, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    Z.col(i) = raw_input(train[static_cast<std::size_t>(i)]);
    T.col(i) = raw_target(train[static_cast<std::size_t>(i)], dt);
  }
  Model model;
  model.dt = dt;
  model.input_mean = Z.rowwise().mean();
  model.output_mean = T.rowwise().mean();
  model.input_scale = ((Z.colwise() - Eigen::VectorXd(model.input_mean)).array().square().rowwise().mean().sqrt().matrix()).cwiseMax(1e-6);
  model.output_scale = ((T.colwise() - Eigen::VectorXd(model.output_mean)).array().square().rowwise().mean().sqrt().matrix()).cwiseMax(1e-6);
  const Eigen::MatrixXd Zn = (Z.colwise() - Eigen::VectorXd(model.input_mean)).array().colwise() / Eigen::ArrayXd(model.input_scale);
  const Eigen::MatrixXd Tn = (T.colwise() - Eigen::VectorXd(model.output_mean)).array().colwise() / Eigen::ArrayXd(model.output_scale);

  std::mt19937_64 rng(st.seed);
  glorot(model.W1, rng);
  glorot(model.W2, rng);
  glorot(model.W3, rng);

  const Vec<double, 4> scale = target_scale(train, dt);
  if (report) {
    report->initial_train_error = one_step_error(model, train, dt, scale);
    report->initial_holdout_error = holdout.empty() ? 0.0 : one_step_error(model, holdout, dt, scale);
    report->holdout_error_per_epoch.clear();
  }

  AdamState aW1, aW2, aW3, ab1, ab2, ab3;
  aW1.init(model.W1.rows(), model.W1.cols());
  aW2.init(model.W2.rows(), model.W2.cols());
  aW3.init(model.W3.rows(), model.W3.cols());
  ab1.init(model.b1.rows(), 1);
  ab2.init(model.b2.rows(), 1);
  ab3.init(model.b3.rows(), 1);

  std::vector<Eigen::Index> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), Eigen::Index{0});
  int step = 0;
  NetworkGradient g;
  const Eigen::Index bs = std::min<Eigen::Index>(st.batch_size, n);
  Eigen::MatrixXd Zb(6, bs), Tb(4, bs);
  for (int epoch = 0; epoch < st.epochs; ++epoch) {
    std::shuffle(order.begin(), order.end(), rng);
    const double lr = st.learning_rate * (1.0 - 0.9 * static_cast<double>(epoch) / std::max(1, st.epochs));
    for (Eigen::Index start = 0; start + bs <= n; start += bs) {
      for (Eigen::Index k = 0; k < bs; ++k) {
        Zb.col(k) = Zn.col(order[static_cast<std::size_t>(start + k)]);
        Tb.col(k) = Tn.col(order[static_cast<std::size_t>(start + k)]);
      }
      network_loss(model, Zb, Tb, &g);
      ++step;
      adam_update(model.W1, g.W1, aW1, lr, st, step);
      adam_update(model.W2, g.W2, aW2, lr, st, step);
      adam_update(model.W3, g.W3, aW3, lr, st, step);
      adam_update(model.b1, g.b1, ab1, lr, st, step);
      adam_update(model.b2, g.b2, ab2, lr, st, step);
      adam_update(model.b3, g.b3, ab3, lr, st, step);
    }
    if (report && !holdout.empty()) report->holdout_error_per_epoch.push_back(one_step_error(model, holdout, dt, scale));
  }
  if (report) {
    report->final_train_error = one_step_error(model, train, dt, scale);
    report->final_holdout_error = holdout.empty() ? 0.0 : one_step_error(model, holdout, dt, scale);
  }
  return model;
}

namespace {
template <class M>
nlohmann::json to_json_matrix(const M& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int i = 0; i < m.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (int j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    rows.push_back(row);
  }
  return rows;
}
template <class M>
void from_json_matrix(const nlohmann::json& j, M& m, const char* name) {
  if (!j.is_array() || static_cast<int>(j.size()) != m.rows())
    throw std::runtime_error(std::string("load_network: '") + name + "' must have " + std::to_string(m.rows()) + " rows");
  for (int r = 0; r < m.rows(); ++r) {
    const auto& row = j[static_cast<std::size_t>(r)];
    if (!row.is_array() || static_cast<int>(row.size()) != m.cols())
      throw std::runtime_error(std::string("load_network: '") + name + "' row " + std::to_string(r) + " must have " +
                               std::to_string(m.cols()) + " columns");
    for (int c = 0; c < m.cols(); ++c) {
      const auto& v = row[static_cast<std::size_t>(c)];
      // Type-checked (a string here made get<double>() throw nlohmann::type_error: fuzz_network_file).
      if (!v.is_number())
        throw std::runtime_error(std::string("load_network: '") + name + "' [" + std::to_string(r) + "][" +
                                 std::to_string(c) + "] is not a number");
      m(r, c) = v.get<double>();
      if (!std::isfinite(m(r, c)))
        throw std::runtime_error(std::string("load_network: '") + name + "' [" + std::to_string(r) + "][" +
                                 std::to_string(c) + "] is not finite");
    }
  }
}
}  // namespace

void save_network(const Model& model, const std::string& path) {
  nlohmann::json j;
  j["format"] = "ccmkit-neural-car-6-32-32-4";
  j["dt"] = model.dt;
  j["W1"] = to_json_matrix(model.W1);
  j["b1"] = to_json_matrix(model.b1);
  j["W2"] = to_json_matrix(model.W2);
  j["b2"] = to_json_matrix(model.b2);
  j["W3"] = to_json_matrix(model.W3);
  j["b3"] = to_json_matrix(model.b3);
  j["input_mean"] = to_json_matrix(model.input_mean);
  j["input_scale"] = to_json_matrix(model.input_scale);
  j["output_mean"] = to_json_matrix(model.output_mean);
  j["output_scale"] = to_json_matrix(model.output_scale);
  write_file_atomically(path, j.dump());  // temporary file + rename: never a truncated network file
}

Model load_network(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("load_network: cannot open '" + path + "'");
  nlohmann::json j;
  try {
    f >> j;
  } catch (const nlohmann::json::exception& e) {  // parse_error and out_of_range (huge numbers)
    throw std::runtime_error("load_network: '" + path + "' is not valid JSON: " + e.what());
  }
  // json::value() throws type_error when the key holds another type (found by fuzz_network_file:
  // {"format": 1.02}): check the type first.
  const bool format_ok = j.is_object() && j.contains("format") && j["format"].is_string() &&
                         j["format"].get<std::string>() == "ccmkit-neural-car-6-32-32-4";
  if (!format_ok)
    throw std::runtime_error("load_network: '" + path + "' lacks format \"ccmkit-neural-car-6-32-32-4\"");
  Model m;
  for (const char* key : {"dt", "W1", "b1", "W2", "b2", "W3", "b3", "input_mean", "input_scale", "output_mean", "output_scale"})
    if (!j.contains(key)) throw std::runtime_error(std::string("load_network: '") + path + "' misses '" + key + "'");
  if (!j["dt"].is_number()) throw std::runtime_error("load_network: '" + path + "': dt is not a number");
  m.dt = j["dt"].get<double>();
  if (!(m.dt > 0) || !std::isfinite(m.dt))
    throw std::runtime_error("load_network: dt must be finite and > 0, got " + std::to_string(m.dt));
  from_json_matrix(j["W1"], m.W1, "W1");
  from_json_matrix(j["b1"], m.b1, "b1");
  from_json_matrix(j["W2"], m.W2, "W2");
  from_json_matrix(j["b2"], m.b2, "b2");
  from_json_matrix(j["W3"], m.W3, "W3");
  from_json_matrix(j["b3"], m.b3, "b3");
  from_json_matrix(j["input_mean"], m.input_mean, "input_mean");
  from_json_matrix(j["input_scale"], m.input_scale, "input_scale");
  from_json_matrix(j["output_mean"], m.output_mean, "output_mean");
  from_json_matrix(j["output_scale"], m.output_scale, "output_scale");
  if ((m.input_scale.array() <= 0).any() || (m.output_scale.array() <= 0).any())
    throw std::runtime_error("load_network: scales must be > 0");
  return m;
}

}  // namespace ccmkit::racing
