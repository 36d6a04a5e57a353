#include "ccmkit/offline/system_model.hpp"

#include <stdexcept>

#include "ccmkit/systems/builtin_systems.hpp"

namespace ccmkit::offline {

std::vector<int> SystemModel::actuated_states() const {
  std::vector<int> out;
  for (int i = 0; i < nx; ++i)
    if (B.row(i).cwiseAbs().maxCoeff() > 0.0) out.push_back(i);
  return out;
}

std::vector<std::string> known_system_names() { return builtin_system_names(); }

SystemModel system_model_by_name(const std::string& name) {
  // Throws "unknown system '<name>', expected one of: ..." for names not in the registry.
  return visit_builtin_system(name, [](auto sys) { return make_system_model(sys); });
}

}  // namespace ccmkit::offline
