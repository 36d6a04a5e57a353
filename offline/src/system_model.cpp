#include "ccmkit/offline/system_model.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <stdexcept>

#include "ccmkit/systems/builtin_systems.hpp"

namespace ccmkit::offline {

std::vector<int> SystemModel::actuated_states() const {
  std::vector<int> out;
  for (int i = 0; i < nx; ++i)
    if (B.row(i).cwiseAbs().maxCoeff() > 0.0) out.push_back(i);
  return out;
}

Eigen::MatrixXd SystemModel::input_matrix(const Eigen::VectorXd& x) const { return B_of_x ? B_of_x(x) : B; }

Eigen::MatrixXd SystemModel::annihilator(const Eigen::VectorXd& x) const {
  if (!B_of_x) return B_perp;
  const Eigen::MatrixXd b = B_of_x(x);
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(b);
  const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(nx, nx);
  return Q.rightCols(nx - nu);  // orthogonal to the column space of B(x) (B(x) has full column rank)
}

std::vector<Eigen::MatrixXd> SystemModel::input_column_jacobians(const Eigen::VectorXd& x) const {
  std::vector<Eigen::MatrixXd> out(static_cast<std::size_t>(nu), Eigen::MatrixXd::Zero(nx, nx));
  if (!B_of_x) return out;
  for (int k = 0; k < nx; ++k) {
    const double h = 1e-6 * std::max(1.0, std::abs(x(k)));
    Eigen::VectorXd xp = x, xm = x;
    xp(k) += h;
    xm(k) -= h;
    const Eigen::MatrixXd d = (B_of_x(xp) - B_of_x(xm)) / (2.0 * h);
    for (int j = 0; j < nu; ++j) out[static_cast<std::size_t>(j)].col(k) = d.col(j);
  }
  return out;
}

std::vector<std::string> known_system_names() {
  std::vector<std::string> names = builtin_system_names();
  names.emplace_back(Quadrotor10<double>::name());
  names.emplace_back(CartPendulum<double>::name());
  return names;
}

std::string known_system_names_joined() {
  std::string out;
  for (const auto& n : known_system_names()) out += (out.empty() ? "" : ", ") + n;
  return out;
}

SystemModel system_model_by_name(const std::string& name) {
  // Throws "unknown system '<name>', expected one of: ..." for names not in the registry.
  try {
    return visit_offline_system(name, [](auto sys) { return make_system_model(sys); });
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument("unknown system '" + name + "', expected one of: " + known_system_names_joined());
  }
}

}  // namespace ccmkit::offline
