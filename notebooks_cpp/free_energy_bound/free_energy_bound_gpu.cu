// The GPU back end of ccmkit_free_energy_bound (compiled only with CCMKIT_ENABLE_CUDA): the same
// systems and closed loop (bound_loop.hpp) as the CPU back end, with rmppi::cuda::GpuRmppi in float
// in place of rmppi::Rmppi: CCM through GpuFixedFeedback (the min-norm law of the same metric file
// and geodesic settings in float, a geodesic per rollout step on the device), iLQG through
// GpuIlqgFeedback (the CPU provider's weights; gains recomputed on the device along the nominal
// every step). Model, cost and settings are float copies of the system's double ones
// (scalar_cast, systems/scalar_cast.hpp); the plant stays in double on the host.
#include <cstddef>
#include <cstdint>

#include "ccmkit/rmppi/cuda/gpu_controllers.cuh"
#include "ccmkit/systems/scalar_cast.hpp"
#include "free_energy_bound/bound_loop.hpp"
#include "gpu_probe.cuh"
#include "metrics.hpp"

namespace ccmkit::notebooks::bound {
namespace {

namespace rc = rmppi::cuda;

template <class System>
CaseResult run_case_gpu_impl(const System& sys, bool use_ccm, int steps, std::uint64_t seed) {
  using SysF = decltype(scalar_cast<float>(sys.model.system));
  using Model = DiscretizedSystem<SysF, typename System::Integ>;
  using Cost = decltype(scalar_cast<float>(sys.cost));
  const Model model = scalar_cast<float>(sys.model);
  const Cost cost = scalar_cast<float>(sys.cost);
  if (use_ccm) {
    using Ccm = ccm::CcmFeedback<SysF, System::kMetricTerms>;
    const Ccm fb = unsaturated_ccm_feedback<SysF, System::kMetricTerms>(
        load_metric<SysF, System::kMetricTerms>(sys.metric_file), sys.geodesic);
    rc::GpuRmppi<Model, Cost, rc::GpuFixedFeedback<Ccm>> ctrl(model, cost, scalar_cast<float>(sys.ccm_settings),
                                                              rc::GpuFixedFeedback<Ccm>{fb});
    return run_feedback_case(sys, ctrl, true, steps, seed);
  }
  using Ilqg = rc::GpuIlqgFeedback<Model>;
  rc::GpuRmppi<Model, Cost, Ilqg> ctrl(model, cost, scalar_cast<float>(sys.ilqg_settings), Ilqg::like(sys.ilqg, model));
  return run_feedback_case(sys, ctrl, false, steps, seed);
}

}  // namespace

std::size_t gpu_layout_signature() {
  constexpr std::size_t s = layout_signature();
  return s;
}

GpuProbe gpu_probe() { return probe_gpu(); }

CaseResult run_case_gpu(const Manchester3System& sys, bool use_ccm, int steps, std::uint64_t seed) {
  return run_case_gpu_impl(sys, use_ccm, steps, seed);
}
CaseResult run_case_gpu(const DoubleIntegratorSystem& sys, bool use_ccm, int steps, std::uint64_t seed) {
  return run_case_gpu_impl(sys, use_ccm, steps, seed);
}

}  // namespace ccmkit::notebooks::bound
