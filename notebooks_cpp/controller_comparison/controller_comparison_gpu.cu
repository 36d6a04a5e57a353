// The GPU back end of ccmkit_controller_comparison (compiled only with CCMKIT_ENABLE_CUDA): the same
// tasks, closed loop and per-seed driver (comparison_loop.hpp) as the CPU back end, with
// rmppi::cuda::GpuMppi / GpuTubeMppi / GpuRmppi in float in place of the CPU controllers:
//  - Tube-MPPI and RMPPI-iLQG: GpuIlqgFeedback (the CPU provider's weights; gains recomputed on the
//    device along the nominal every step, as IlqgTrackingFeedback does on the CPU);
//  - RMPPI-CCM: GpuFixedFeedback around the min-norm CCM law of the same metric file and geodesic
//    settings in float (the geodesic solved in every rollout step on the device).
// Model, cost and settings are float copies of the task's double ones (scalar_cast, systems/scalar_cast.hpp); the plant
// and every measurement stay in double on the host.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "ccmkit/rmppi/cuda/gpu_controllers.cuh"
#include "ccmkit/systems/scalar_cast.hpp"
#include "controller_comparison/comparison_loop.hpp"
#include "gpu_probe.cuh"
#include "metrics.hpp"

namespace ccmkit::notebooks::comparison {
namespace {

namespace rc = rmppi::cuda;

/// The float types of a task's GPU controllers (comparison_loop.hpp).
template <class Task>
using GpuTypes = FloatTypes<Task>;

/// run_one of run_seed() for the GPU: builds the controller of `kind` in float and runs the shared
/// closed loop. The float CCM feedback is built once (all settings of a task share the metric).
template <class Task>
class GpuRunner {
 public:
  using Sys = typename GpuTypes<Task>::Sys;
  using Model = typename GpuTypes<Task>::Model;
  using Cost = typename GpuTypes<Task>::Cost;
  using Ccm = ccm::CcmFeedback<Sys, Task::kMetricTerms>;
  using Ilqg = rc::GpuIlqgFeedback<Model>;

  explicit GpuRunner(const Task& task)
      : ccm_(unsaturated_ccm_feedback<Sys, Task::kMetricTerms>(load_metric<Sys, Task::kMetricTerms>(task.metric_file),
                                                               task.geodesic)) {}

  RunResult operator()(Kind kind, const Task& task, const rmppi::Settings<double, Task::Model::kNU>& s, const Disturbance& d,
                       std::uint64_t seed) const {
    const Model model = scalar_cast<float>(task.model);
    const Cost cost = scalar_cast<float>(task.cost);
    if (kind == Kind::kMppi) {
      rc::GpuMppi<Model, Cost> c(model, cost, scalar_cast<float>(s));
      return closed_loop(task, c, s, d, seed);
    }
    if (kind == Kind::kTube) {
      rc::GpuTubeMppi<Model, Cost, Ilqg> c(model, cost, scalar_cast<float>(s), Ilqg::like(task.ilqg(), model));
      return closed_loop(task, c, s, d, seed);
    }
    if (kind == Kind::kRmppiIlqg) {
      rc::GpuRmppi<Model, Cost, Ilqg> c(model, cost, scalar_cast<float>(s), Ilqg::like(task.ilqg(), model));
      return closed_loop(task, c, s, d, seed);
    }
    auto sc = s;
    set_ccm_lemma3(sc, task.ccm.metric(), task.model.dt);  // certified gamma (from the double metric, as on the CPU)
    rc::GpuRmppi<Model, Cost, rc::GpuFixedFeedback<Ccm>> c(model, cost, scalar_cast<float>(sc),
                                                           rc::GpuFixedFeedback<Ccm>{ccm_});
    return closed_loop(task, c, sc, d, seed);
  }

 private:
  Ccm ccm_;
};

}  // namespace

std::size_t gpu_layout_signature() {
  constexpr std::size_t s = layout_signature();
  return s;
}

GpuProbe gpu_probe() { return probe_gpu(); }

RunResult run_one_gpu(Kind kind, const CircleTask& task, const rmppi::Settings<double, 2>& s, const Disturbance& d,
                      std::uint64_t seed) {
  return GpuRunner<CircleTask>(task)(kind, task, s, d, seed);
}
RunResult run_one_gpu(Kind kind, const RegulationTask& task, const rmppi::Settings<double, 1>& s, const Disturbance& d,
                      std::uint64_t seed) {
  return GpuRunner<RegulationTask>(task)(kind, task, s, d, seed);
}

}  // namespace ccmkit::notebooks::comparison
