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
#include <utility>
#include <vector>

#include "backend.hpp"
#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/rmppi/lemma3.hpp"
#include "ccmkit/rmppi/lemma3_metric.hpp"
#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "rmppi_setups.hpp"

namespace ccmkit::notebooks::bound {

/// One form of Lemma 3's right-hand side along a run (docs/lemma3.md): per step t the bound on
/// F_MC(x_{t+1}) - F_MC(x_t) as stated (alpha - F_MC(x*_t)) with the resampling E_M^V (`bound`), as
/// proved (alpha - F_MC(x_t), `bound_proof`), as stated with the delta-method E_M^V (`bound_delta`),
/// and the per-step rate gamma the form used.
struct FormSeries {
  std::string name;  // "CCM Euclidean", "CCM metric", "iLQG empirical", "iLQG worst-case"
  std::vector<double> bound, bound_proof, bound_delta, gamma;
};

struct CaseResult {
  std::string name, gamma_source;
  // Per step t: growth F_MC(x_{t+1}) - F_MC(x_t) of the real system's free energy, the forms of the
  // bound that apply to the case's feedback, and the Monte-Carlo errors E_M^V at step t (delta
  // method as the controllers report it; jackknife; bootstrap; all times mc_error_sigmas).
  std::vector<double> growth;
  std::vector<FormSeries> forms;
  std::vector<double> effective_samples, mc_error_delta, mc_error_jackknife, mc_error_bootstrap;
  bool finite = true;
};

inline double median_of(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// The last step's sample costs of an RMPPI controller of either back end, in double: S^real
/// (F_MC(x)) and the nominal open-loop costs (F_MC(x*)).
template <class Controller>
void last_sample_costs(const Controller& ctrl, std::vector<double>& real, std::vector<double>& nominal) {
  real.clear();
  nominal.clear();
  if constexpr (requires { ctrl.last_open_loop_costs(); }) {  // rmppi::cuda::GpuRmppi (copies from the device)
    for (auto v : ctrl.last_real_costs()) real.push_back(double(v));
    for (auto v : ctrl.last_open_loop_costs()) nominal.push_back(double(v));
  } else {  // rmppi::Rmppi
    for (const auto& a : ctrl.last_augmented_costs()) {
      real.push_back(double(a.real));
      nominal.push_back(double(a.nominal_open_loop));
    }
  }
}

/// Resampling Monte-Carlo errors of F_MC(x) and F_MC(x*) (lemma3.hpp): sigmas times the larger of
/// the two systems' jackknife and bootstrap standard errors (200 resamples seeded with `seed`).
inline std::pair<double, double> resampling_mc_errors(const std::vector<double>& real, const std::vector<double>& nominal,
                                                      double lambda, double sigmas, std::uint64_t seed) {
  const int n = static_cast<int>(real.size());
  const double jack = std::max(rmppi::free_energy_jackknife_std_error(real.data(), n, lambda),
                               rmppi::free_energy_jackknife_std_error(nominal.data(), n, lambda));
  const double boot = std::max(rmppi::free_energy_bootstrap_std_error(real.data(), n, lambda, 200, 2 * seed),
                               rmppi::free_energy_bootstrap_std_error(nominal.data(), n, lambda, 200, 2 * seed + 1));
  return {sigmas * jack, sigmas * boot};
}

/// The host's iLQG worst-case rate at one step: gains recomputed by a copy of the CPU provider along
/// the nominal trajectory from x*_t under the controller's sequence U (after the step's update, which
/// the GPU and CPU controllers both expose), then closed_loop_worst_case_rate over the nominal
/// states, x*_t +- e_t and 4 states per step in the ball of radius ||e_t||, e_t = x_t - x*_t.
template <class Model, class Ilqg>
double ilqg_worst_case_rate(const Model& model, Ilqg provider, const typename Model::State& x_nom,
                            const std::vector<typename Model::Control>& U, const typename Model::State& x, std::uint64_t seed) {
  const int T = static_cast<int>(U.size());
  std::vector<typename Model::State> xs(static_cast<std::size_t>(T + 1));
  std::vector<typename Model::Control> us(U.size());
  xs[0] = x_nom;
  for (int t = 0; t < T; ++t) {
    us[static_cast<std::size_t>(t)] = clamp_control(model.system, U[static_cast<std::size_t>(t)]);
    xs[static_cast<std::size_t>(t + 1)] = model.step(xs[static_cast<std::size_t>(t)], us[static_cast<std::size_t>(t)]);
  }
  provider.update(xs.data(), us.data(), T);
  const typename Model::State e0 = x - x_nom;
  return rmppi::closed_loop_worst_case_rate(model, xs, us, provider.gains.K, e0, e0.norm(), 4, seed);
}

// Closed loop of one feedback of `sys`: the plant adds control noise of sys.noise_ratio times the
// assumed covariance; every step evaluates the forms of Lemma 3 that apply (CCM: Euclidean and
// metric; iLQG: empirical and worst-case rate) with the same library functions on either back end.
template <class System, class Controller>
CaseResult run_case(const System& sys, Controller& ctrl, bool use_ccm, int steps, std::uint64_t seed) {
  using Model = typename System::Model;
  using State = typename Model::State;
  using Control = typename Model::Control;
  const auto& model = sys.model;
  const auto& settings = use_ccm ? sys.ccm_settings : sys.ilqg_settings;
  const auto& l3 = settings.lemma3;
  const int T = settings.horizon;
  CaseResult r;
  r.name = sys.name + (use_ccm ? "_ccm" : "_ilqg");
  r.forms.resize(2);
  r.forms[0].name = use_ccm ? "CCM Euclidean" : "iLQG empirical";
  r.forms[1].name = use_ccm ? "CCM metric" : "iLQG worst-case";
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const Mat<double, Model::kNU, Model::kNU> L = plant_noise_factor(sys.noise_ratio, settings.sigma);
  State x = sys.x0;
  double prev_F = 0;
  std::vector<double> real, nominal;
  struct Pending {
    double rhs[2], rhs_proof[2], rhs_delta[2], gamma[2];
  } prev{};
  for (int k = 0; k <= steps; ++k) {
    const auto rep = ctrl.step(controller_state<Controller>(x));
    const Control u = rep.u_applied.template cast<double>();
    const State x_nom = rep.x_nominal.template cast<double>();
    const double F = double(rep.free_energy_real), F_nom = double(rep.free_energy_nominal);
    if (!std::isfinite(F) || !std::isfinite(F_nom) || !u.allFinite() || !x_nom.allFinite()) r.finite = false;
    // Monte-Carlo errors.
    last_sample_costs(ctrl, real, nominal);
    // Lemma 3's terms of this report (the diagnostics in the controller's scalar).
    const auto terms = rmppi::lemma3_terms(l3.template cast<decltype(rep.free_energy_real)>(), rep);
    const double e_delta = double(terms.mc_error_bound);
    const auto [e_jack, e_boot] = resampling_mc_errors(real, nominal, settings.lambda, l3.mc_error_sigmas, seed * 100003u + unsigned(k));
    const double e_res = std::max(e_jack, e_boot);
    // The forms' distances and growth factors.
    const State x_next_nominal = model.step(x, u);
    Pending cur{};
    double growth[2], d_step[2], d_track[2];
    if (use_ccm) {
      growth[0] = rmppi::lemma3_growth_factor(l3.lipschitz_terminal, l3.lipschitz_running, l3.gamma, T, l3.tracking_constant);
      d_step[0] = (x_next_nominal - x).norm();
      d_track[0] = (x_nom - x).norm();
      growth[1] = rmppi::lemma3_growth_factor(sys.lipschitz_terminal_metric, sys.lipschitz_running_metric, l3.gamma, T, 1.0);
      d_step[1] = rmppi::geodesic_distance_upper(sys.ccm.metric(), sys.ccm.solver(), x, x_next_nominal);
      d_track[1] = rmppi::geodesic_distance_upper(sys.ccm.metric(), sys.ccm.solver(), x_nom, x);
      cur.gamma[0] = cur.gamma[1] = l3.gamma;
    } else {
      std::vector<Control> U;
      for (const auto& v : ctrl.control_sequence()) U.push_back(v.template cast<double>());
      cur.gamma[0] = double(terms.gamma);
      cur.gamma[1] = ilqg_worst_case_rate(model, sys.ilqg, x_nom, U, x, seed * 100003u + unsigned(k));
      for (int f = 0; f < 2; ++f) {
        growth[f] = rmppi::lemma3_growth_factor(l3.lipschitz_terminal, l3.lipschitz_running, cur.gamma[f], T, 1.0);
        d_step[f] = (x_next_nominal - x).norm();
        d_track[f] = (x_nom - x).norm();
      }
    }
    for (int f = 0; f < 2; ++f) {
      const auto b = rmppi::lemma3_bound(settings.alpha, F_nom, F, e_res, growth[f], d_step[f], d_track[f]);
      cur.rhs[f] = b.rhs;
      cur.rhs_proof[f] = b.rhs_proof;
      cur.rhs_delta[f] = b.rhs - 2 * e_res + 2 * e_delta;
      if (!std::isfinite(b.rhs) && !(b.rhs > 0)) r.finite = false;
    }
    if (k > 0) {
      r.growth.push_back(F - prev_F);
      for (int f = 0; f < 2; ++f) {
        r.forms[static_cast<std::size_t>(f)].bound.push_back(prev.rhs[f]);
        r.forms[static_cast<std::size_t>(f)].bound_proof.push_back(prev.rhs_proof[f]);
        r.forms[static_cast<std::size_t>(f)].bound_delta.push_back(prev.rhs_delta[f]);
        r.forms[static_cast<std::size_t>(f)].gamma.push_back(prev.gamma[f]);
      }
    }
    if (k < steps) {
      r.effective_samples.push_back(double(rep.effective_samples));
      r.mc_error_delta.push_back(e_delta);
      r.mc_error_jackknife.push_back(e_jack);
      r.mc_error_bootstrap.push_back(e_boot);
    }
    prev_F = F;
    prev = cur;
    if (k == steps) break;
    Control n;
    for (int i = 0; i < Model::kNU; ++i) n(i) = g(rng);
    x = model.step(x, clamp_control(model.system, Control(u + L * n)));
    if (!x.allFinite()) {
      r.finite = false;
      break;
    }
  }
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
  using Model = DiscretizedSystem<Sys, Integ>;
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
  // The metric form's Lipschitz constants L_q^W, L_phi^W (lemma3_metric.hpp; how each is obtained is
  // in the report). The Euclidean ones are in the settings' lemma3.
  double lipschitz_running_metric = 0, lipschitz_terminal_metric = 0;
};

using Manchester3System = BoundSystem<Manchester3<double>, RungeKutta4, rmppi::QuadraticTrackingCost<double, 3>, 8>;
using DoubleIntegratorSystem = BoundSystem<DoubleIntegrator<double>, ForwardEuler, rmppi::CircleCost<double>, 1>;

/// The case of one feedback (use_ccm: the CCM case, else iLQG) of `sys` with an RMPPI controller of
/// either back end built from sys.ccm_settings / sys.ilqg_settings.
template <class System, class Controller>
CaseResult run_feedback_case(const System& sys, Controller& ctrl, bool use_ccm, int steps, std::uint64_t seed) {
  if (!sys.initial_sequence.empty()) set_control_sequence_from(ctrl, sys.initial_sequence);
  return run_case(sys, ctrl, use_ccm, steps, seed);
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

#if defined(CCMKIT_HAVE_XSIMD)
// The CPU back end with the batched SIMD executor (free_energy_bound_simd.cpp, compiled for AVX2
// under CCMKIT_SIMD_AVX2; built where xsimd is found).
/// layout_signature() as free_energy_bound_simd.cpp's compilation sees it.
std::size_t simd_layout_signature();
/// One case with rmppi::BatchedRmppi in float (the GPU back end's float model, cost, settings and CCM law).
CaseResult run_case_simd(const Manchester3System& sys, bool use_ccm, int steps, std::uint64_t seed);
CaseResult run_case_simd(const DoubleIntegratorSystem& sys, bool use_ccm, int steps, std::uint64_t seed);
#endif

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
