#pragma once
// The experiment of ccmkit_free_energy_bound, shared by the CPU (free_energy_bound.cpp) and GPU
// (free_energy_bound_gpu.cu) back ends: the two systems' set-ups (BoundSystem, in double) and one
// closed loop templated on the controller type (rmppi::Rmppi in double or rmppi::cuda::GpuRmppi in
// float, which have the same step/report API). The plant and its noise are simulated in double on
// the host by both back ends. Private to the program (not installed); compiled by the host compiler
// and nvcc.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <random>
#include <string>
#include <vector>

#include "backend.hpp"
#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "rmppi_setups.hpp"

namespace ccmkit::notebooks::bound {

struct CaseResult {
  std::string name, gamma_source;
  // Per step t: growth F_MC(x_{t+1}) - F_MC(x_t), and Lemma 3's right-hand side at step t as stated
  // (alpha - F_MC(x*_t), `bound`) and as proved (alpha - F_MC(x_t), `bound_proof`; settings.hpp).
  std::vector<double> growth, bound, bound_proof;
  double fraction_held = 0, median_ratio = 0, mean_ratio = 0, gamma_mean = 0;
  double fraction_held_proof = 0, median_ratio_proof = 0;
  int positive_steps = 0;
  bool finite = true;
};

inline double median_of(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Closed loop: the plant adds control noise of `noise_ratio` times the assumed covariance.
template <class Controller, class Model>
CaseResult run_case(const std::string& name, Controller& ctrl, const Model& model, typename Model::State x,
                    const Mat<double, Model::kNU, Model::kNU>& sigma, double noise_ratio, int steps, std::uint64_t seed) {
  using Control = typename Model::Control;
  CaseResult r;
  r.name = name;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const Mat<double, Model::kNU, Model::kNU> L = plant_noise_factor(noise_ratio, sigma);
  double prev_F = 0, prev_bound = 0, prev_bound_proof = 0, gamma_sum = 0;
  for (int k = 0; k <= steps; ++k) {
    const auto rep = ctrl.step(controller_state<Controller>(x));
    const Control u = rep.u_applied.template cast<double>();
    const double F = double(rep.free_energy_real), rhs = double(rep.lemma3.rhs);
    const double rhs_proof = double(rep.lemma3.rhs_proof);
    if (!std::isfinite(F) || !std::isfinite(rhs) || !std::isfinite(rhs_proof) || !u.allFinite()) r.finite = false;
    if (k > 0) {
      r.growth.push_back(F - prev_F);
      r.bound.push_back(prev_bound);
      r.bound_proof.push_back(prev_bound_proof);
    }
    prev_F = F;
    prev_bound = rhs;
    prev_bound_proof = rhs_proof;
    gamma_sum += double(rep.lemma3.gamma);
    if (k == steps) break;
    Control n;
    for (int i = 0; i < Model::kNU; ++i) n(i) = g(rng);
    x = model.step(x, clamp_control(model.system, Control(u + L * n)));
    if (!x.allFinite()) {
      r.finite = false;
      break;
    }
  }
  std::vector<double> ratios, ratios_proof;
  int held = 0, held_proof = 0;
  for (std::size_t i = 0; i < r.growth.size(); ++i) {
    held += r.growth[i] <= r.bound[i] ? 1 : 0;
    held_proof += r.growth[i] <= r.bound_proof[i] ? 1 : 0;
    if (r.growth[i] > 0) {
      ratios.push_back(r.bound[i] / r.growth[i]);
      ratios_proof.push_back(r.bound_proof[i] / r.growth[i]);
    }
  }
  r.positive_steps = static_cast<int>(ratios.size());
  r.fraction_held = r.growth.empty() ? 0 : double(held) / double(r.growth.size());
  r.fraction_held_proof = r.growth.empty() ? 0 : double(held_proof) / double(r.growth.size());
  r.median_ratio = median_of(ratios);
  r.median_ratio_proof = median_of(ratios_proof);
  double sum = 0;
  for (double v : ratios) sum += v;
  r.mean_ratio = ratios.empty() ? std::nan("") : sum / double(ratios.size());
  r.gamma_mean = gamma_sum / double(steps + 1);
  return r;
}

/// One system of the program, everything in double: model, cost, the two feedbacks and RMPPI's
/// settings for each (CCM: the certified gamma; iLQG: gamma estimated every step). A back end that
/// runs its controllers in another scalar builds the CCM feedback from metric_file and geodesic
/// (which `ccm` was built from).
template <class SysT, class IntegT, class CostT, int MetricTerms>
struct BoundSystem {
  using Sys = SysT;
  using Integ = IntegT;
  using Model = rmppi::ControlAffineModel<Sys, Integ>;
  using Cost = CostT;
  static constexpr int kMetricTerms = MetricTerms;
  using Ccm = ccm::CcmFeedback<Sys, MetricTerms>;
  using Settings = rmppi::Settings<double, Model::kNU>;

  std::string name;  // case names are name + "_ccm" / "_ilqg"
  Model model;
  Cost cost;
  Ccm ccm;
  std::string metric_file;        // the metric `ccm` uses
  ccm::GeodesicSettings geodesic;  // and its geodesic settings
  rmppi::IlqgTrackingFeedback<Model> ilqg;
  Settings ccm_settings, ilqg_settings;
  typename Model::State x0;
  std::vector<typename Model::Control> initial_sequence;  // empty: the controller's default (zeros)
  double noise_ratio = 0;
};

using Manchester3System = BoundSystem<Manchester3<double>, RungeKutta4, rmppi::QuadraticTrackingCost<double, 3>, 8>;
using DoubleIntegratorSystem = BoundSystem<DoubleIntegrator<double>, ForwardEuler, rmppi::CircleCost<double>, 1>;

/// The case of one feedback (use_ccm: the CCM case, else iLQG) of `sys` with an RMPPI controller of
/// either back end built from sys.ccm_settings / sys.ilqg_settings.
template <class System, class Controller>
CaseResult run_feedback_case(const System& sys, Controller& ctrl, bool use_ccm, int steps, std::uint64_t seed) {
  if (!sys.initial_sequence.empty()) set_control_sequence_from(ctrl, sys.initial_sequence);
  const auto& s = use_ccm ? sys.ccm_settings : sys.ilqg_settings;
  return run_case(sys.name + (use_ccm ? "_ccm" : "_ilqg"), ctrl, sys.model, sys.x0, s.sigma, sys.noise_ratio, steps, seed);
}

/// Sizes and alignments of the types that cross from free_energy_bound.cpp (host compiler) to
/// free_energy_bound_gpu.cu (nvcc and its host compiler), evaluated in each translation unit.
constexpr std::size_t layout_signature() {
  std::size_t h = 1469598103934665603ull;
  for (std::size_t v : {sizeof(CaseResult), alignof(CaseResult), sizeof(Manchester3System), alignof(Manchester3System),
                        sizeof(DoubleIntegratorSystem), alignof(DoubleIntegratorSystem)})
    h = (h ^ v) * 1099511628211ull;
  return h;
}

#if defined(CCMKIT_NOTEBOOK_CUDA)
// The GPU back end (free_energy_bound_gpu.cu, built with CCMKIT_ENABLE_CUDA).
/// layout_signature() as the .cu file's compilation sees it.
std::size_t gpu_layout_signature();
/// The device probe (gpu_probe.cuh).
GpuProbe gpu_probe();
/// run_feedback_case with rmppi::cuda::GpuRmppi in float: CCM through GpuFixedFeedback, iLQG gains
/// recomputed on the device by GpuIlqgFeedback.
CaseResult run_case_gpu(const Manchester3System& sys, bool use_ccm, int steps, std::uint64_t seed);
CaseResult run_case_gpu(const DoubleIntegratorSystem& sys, bool use_ccm, int steps, std::uint64_t seed);
#endif

}  // namespace ccmkit::notebooks::bound
