// The CPU back end of ccmkit_controller_comparison with the batched SIMD executor (built where
// xsimd is found; the program's default CPU executor, --executor simd): the same tasks, closed loop
// and driver (comparison_loop.hpp) as the scalar CPU back end, with rmppi::BatchedMppi /
// BatchedTubeMppi / BatchedRmppi in float (rmppi/batched.hpp) in place of the double controllers:
//  - Tube-MPPI and RMPPI-iLQG: IlqgTrackingFeedback in float (the task's weights, gains recomputed
//    along the nominal every step);
//  - RMPPI-CCM: the min-norm CCM law of the same metric file and geodesic settings in float,
//    evaluated lane by lane inside the batched rollouts.
// Model, cost and settings are float copies of the task's double ones (scalar_cast), as for the GPU
// back end; the plant and every measurement stay in double. This translation unit is compiled for
// AVX2 under CCMKIT_SIMD_AVX2 (Eigen's alignment held at the baseline's, checked by
// simd_layout_signature()).
#include <cstddef>
#include <cstdint>

#include "ccmkit/rmppi/batched.hpp"
#include "ccmkit/systems/scalar_cast.hpp"
#include "controller_comparison/comparison_loop.hpp"
#include "metrics.hpp"

namespace ccmkit::notebooks::comparison {
namespace {

/// run_one of run_seed() with the batched executor: builds the controller of `kind` in float and
/// runs the shared closed loop.
template <class Task>
class SimdRunner {
 public:
  using Sys = typename FloatTypes<Task>::Sys;
  using Model = typename FloatTypes<Task>::Model;
  using Cost = typename FloatTypes<Task>::Cost;
  using Ccm = ccm::CcmFeedback<Sys, Task::kMetricTerms>;
  using Ilqg = rmppi::IlqgTrackingFeedback<Model>;

  explicit SimdRunner(const Task& task)
      : ccm_(unsaturated_ccm_feedback<Sys, Task::kMetricTerms>(load_metric<Sys, Task::kMetricTerms>(task.metric_file),
                                                               task.geodesic)) {}

  RunResult operator()(Kind kind, const Task& task, const rmppi::Settings<double, Task::Model::kNU>& s, const Disturbance& d,
                       std::uint64_t seed) const {
    const Model model = scalar_cast<float>(task.model);
    const Cost cost = scalar_cast<float>(task.cost);
    if (kind == Kind::kMppi) {
      rmppi::BatchedMppi<Model, Cost> c(model, cost, scalar_cast<float>(s));
      return closed_loop(task, c, s, d, seed);
    }
    if (kind == Kind::kTube) {
      rmppi::BatchedTubeMppi<Model, Cost, Ilqg> c(model, cost, scalar_cast<float>(s), scalar_cast<float>(task.ilqg()));
      return closed_loop(task, c, s, d, seed);
    }
    if (kind == Kind::kRmppiIlqg) {
      rmppi::BatchedRmppi<Model, Cost, Ilqg> c(model, cost, scalar_cast<float>(s), scalar_cast<float>(task.ilqg()));
      return closed_loop(task, c, s, d, seed);
    }
    auto sc = s;
    set_ccm_lemma3(sc, task.ccm.metric(), task.model.dt);  // certified gamma (from the double metric, as on the CPU)
    rmppi::BatchedRmppi<Model, Cost, rmppi::FixedFeedback<Ccm>> c(model, cost, scalar_cast<float>(sc),
                                                                  rmppi::FixedFeedback<Ccm>{ccm_});
    return closed_loop(task, c, sc, d, seed);
  }

 private:
  Ccm ccm_;
};

}  // namespace

std::size_t simd_layout_signature() {
  constexpr std::size_t s = layout_signature();
  return s;
}

RunResult run_one_simd(Kind kind, const CircleTask& task, const rmppi::Settings<double, 2>& s, const Disturbance& d,
                       std::uint64_t seed) {
  return SimdRunner<CircleTask>(task)(kind, task, s, d, seed);
}
RunResult run_one_simd(Kind kind, const RegulationTask& task, const rmppi::Settings<double, 1>& s, const Disturbance& d,
                       std::uint64_t seed) {
  return SimdRunner<RegulationTask>(task)(kind, task, s, d, seed);
}

}  // namespace ccmkit::notebooks::comparison
