// The CPU back end of ccmkit_racing with rmppi's batched SIMD executor (compiled for AVX2 under
// CCMKIT_SIMD_AVX2, only when xsimd is found): rmppi::BatchedMppi / BatchedTubeMppi / BatchedRmppi
// roll out 16 samples per lane block through the lane forms of the car models, the cost and the
// LQR gain view (cast<FloatLanes>(): autorally_plant.hpp, neural_car_model.hpp, costs.hpp,
// lqr_feedback.hpp). The LQR update itself (finite differences and Riccati, in double along the
// nominal trajectory) is the scalar provider's.
#include <memory>
#include <string>

#include "ccmkit/rmppi/batched.hpp"
#include "race_loop.hpp"

namespace ccmkit::racing::detail {
namespace {

template <class Model>
Racer simd_racer_impl(const Model& model, const CostMap& map) {
  using S = typename Model::Scalar;
  using Cost = AutorallyCost<S>;
  using Prov = LqrTrackingProvider<Model>;
  return [model, &map](const std::string& c, double v, const RaceEnv& env) {
    return race_case(map.view<S>(), env, c, v,
                     [&](const std::string& name, double speed, const Cost& cost, const rmppi::Settings<S, 2>& st,
                         const LqrWeights<7, 2>& w) {
                       if (name == "mppi") {
                         rmppi::BatchedMppi<Model, Cost> ctrl(model, cost, st);
                         return race(ctrl, name, speed, env);
                       }
                       if (name == "tube") {
                         rmppi::BatchedTubeMppi<Model, Cost, Prov> ctrl(model, cost, st, Prov(model, w));
                         return race(ctrl, name, speed, env);
                       }
                       rmppi::BatchedRmppi<Model, Cost, Prov> ctrl(model, cost, st, Prov(model, w));
                       return race(ctrl, name, speed, env);
                     });
  };
}

}  // namespace

std::size_t simd_layout_signature() {
  constexpr std::size_t s = layout_signature();
  return s;
}

Racer simd_racer(const NeuralCarModel<float>& model, const CostMap& map) { return simd_racer_impl(model, map); }
Racer simd_racer(const AutorallyPlant<float>& model, const CostMap& map) { return simd_racer_impl(model, map); }

}  // namespace ccmkit::racing::detail
