// The CPU back end of ccmkit_free_energy_bound with the batched SIMD executor (built where xsimd is
// found; the program's default CPU executor, --executor simd): the same systems and closed loop
// (bound_loop.hpp) as the scalar CPU back end, with rmppi::BatchedRmppi in float (rmppi/batched.hpp)
// in place of rmppi::Rmppi in double: CCM through FixedFeedback (the min-norm law of the same metric
// file and geodesic settings in float, evaluated lane by lane inside the batched rollouts), iLQG
// through IlqgTrackingFeedback in float (gains recomputed along the nominal every step). Model,
// cost and settings are float copies of the system's double ones (scalar_cast), as for the GPU back
// end; the plant stays in double. Compiled for AVX2 under CCMKIT_SIMD_AVX2 (Eigen's alignment held at
// the baseline's, checked by simd_layout_signature()).
#include <cstddef>
#include <cstdint>

#include "ccmkit/rmppi/batched.hpp"
#include "ccmkit/systems/scalar_cast.hpp"
#include "free_energy_bound/bound_loop.hpp"
#include "metrics.hpp"

namespace ccmkit::notebooks::bound {
namespace {

template <class System>
CaseResult run_case_simd_impl(const System& sys, bool use_ccm, int steps, std::uint64_t seed) {
  using SysF = decltype(scalar_cast<float>(sys.model.system));
  using Model = DiscretizedSystem<SysF, typename System::Integ>;
  using Cost = decltype(scalar_cast<float>(sys.cost));
  const Model model = scalar_cast<float>(sys.model);
  const Cost cost = scalar_cast<float>(sys.cost);
  if (use_ccm) {
    using Ccm = ccm::CcmFeedback<SysF, System::kMetricTerms>;
    const Ccm fb = unsaturated_ccm_feedback<SysF, System::kMetricTerms>(
        load_metric<SysF, System::kMetricTerms>(sys.metric_file), sys.geodesic);
    rmppi::BatchedRmppi<Model, Cost, rmppi::FixedFeedback<Ccm>> ctrl(model, cost, scalar_cast<float>(sys.ccm_settings),
                                                                     rmppi::FixedFeedback<Ccm>{fb});
    return run_feedback_case(sys, ctrl, true, steps, seed);
  }
  rmppi::BatchedRmppi<Model, Cost, rmppi::IlqgTrackingFeedback<Model>> ctrl(model, cost, scalar_cast<float>(sys.ilqg_settings),
                                                                           scalar_cast<float>(sys.ilqg));
  return run_feedback_case(sys, ctrl, false, steps, seed);
}

}  // namespace

std::size_t simd_layout_signature() {
  constexpr std::size_t s = layout_signature();
  return s;
}

CaseResult run_case_simd(const Manchester3System& sys, bool use_ccm, int steps, std::uint64_t seed) {
  return run_case_simd_impl(sys, use_ccm, steps, seed);
}
CaseResult run_case_simd(const DoubleIntegratorSystem& sys, bool use_ccm, int steps, std::uint64_t seed) {
  return run_case_simd_impl(sys, use_ccm, steps, seed);
}

}  // namespace ccmkit::notebooks::bound
