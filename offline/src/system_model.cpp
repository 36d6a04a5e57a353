#include "ccmkit/offline/system_model.hpp"

#include <stdexcept>

#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/flexible_link.hpp"
#include "ccmkit/systems/kinematic_car.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "ccmkit/systems/pvtol.hpp"

namespace ccmkit::offline {

std::vector<int> SystemModel::actuated_states() const {
  std::vector<int> out;
  for (int i = 0; i < nx; ++i)
    if (B.row(i).cwiseAbs().maxCoeff() > 0.0) out.push_back(i);
  return out;
}

std::vector<std::string> known_system_names() {
  return {"double_integrator", "manchester3", "pvtol", "flexible_link", "kinematic_car"};
}

SystemModel system_model_by_name(const std::string& name) {
  if (name == "double_integrator") return make_system_model(DoubleIntegrator<double>{});
  if (name == "manchester3") return make_system_model(Manchester3<double>{});
  if (name == "pvtol") return make_system_model(Pvtol<double>{});
  if (name == "flexible_link") return make_system_model(FlexibleLink<double>{});
  if (name == "kinematic_car") return make_system_model(KinematicCar<double>{});
  std::string known;
  for (const auto& n : known_system_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown system '" + name + "', expected one of: " + known);
}

}  // namespace ccmkit::offline
