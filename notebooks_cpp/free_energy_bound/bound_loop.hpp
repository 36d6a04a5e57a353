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

/// One form of Lemma 3's right-hand side along a run (docs/lemma3.md). Per step t the bound on
/// F_MC(x_{t+1}) - F_MC(x_t), every one with the measured disturbance D_t = dist(x_{t+1}, F(x_t, u_t))
/// and the likelihood-ratio gap G_LR(t+1) of the step that estimates F_MC(x_{t+1}):
///  - `bound`: the lemma's statement, alpha - F_MC(x*_t), with E_M^V the larger of the 99% bootstrap
///    error and 3 delta-method standard errors;
///  - `bound_proof`: what the proof gives, alpha - F_MC(x_t) in its place;
///  - `bound_delta`: the statement with the delta-method E_M^V (3 standard errors), for comparison;
///  - `ordering`: 1 where Step 5's d(x_{t+1}, x*_{t+1}) <= d(x_{t+1}, x*_t) held in the form's distance;
///  - `gamma`: the per-step rate the form used.
struct FormSeries {
  std::string name;  // "CCM Euclidean", "CCM metric", "iLQG empirical", "iLQG sampled"
  std::vector<double> bound, bound_proof, bound_delta, ordering, gamma;
};

struct CaseResult {
  std::string name;
  // Per step t: growth F_MC(x_{t+1}) - F_MC(x_t) of the real system's free energy, the forms of the
  // bound that apply to the case's feedback, and the terms measured at step t + 1: the
  // likelihood-ratio gap G_LR, the premises of the derivation (`premise_candidate`: the chosen
  // candidate's estimate was <= alpha, i.e. Algorithm 3 did not fall back; `premise_nominal`: the
  // N-sample F_MC(x*_{t+1}) < alpha), the plant's disturbance in the Euclidean norm, the effective
  // sample size, and the Monte-Carlo errors E_M^V (delta method: 3 lambda sqrt(1/ESS - 1/N) as the
  // controllers report it; bootstrap: the larger of that and the 99% quantile of the resampled
  // deviations of F_MC(x), F_MC(x*) and the chosen candidate's estimate, the largest of the three).
  std::vector<double> growth;
  std::vector<FormSeries> forms;
  std::vector<double> likelihood_ratio_gap, premise_candidate, premise_nominal, disturbance;
  std::vector<double> effective_samples, mc_error_delta, mc_error_bootstrap;
  bool finite = true;
};

/// The level of the bootstrap E_M^V (free_energy_bootstrap_error) and its resample count.
inline constexpr double kMcErrorLevel = 0.99;
inline constexpr int kMcErrorResamples = 500;

inline double median_of(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// What Lemma 3 needs of the last step of an RMPPI controller of either back end, in double.
struct StepSamples {
  std::vector<double> real, nominal;  // S^real (F_MC(x)) and the nominal open-loop costs (F_MC(x*))
  std::vector<double> candidate;      // the chosen candidate's costs (empty on the first step)
  double candidate_free_energy = std::nan("");  // its estimate F_i
  double likelihood_ratio_gap = 0;              // G_LR of the step
};
template <class Controller, class Report>
StepSamples last_step_samples(const Controller& ctrl, const Report& rep, int chosen) {
  StepSamples s;
  (void)rep;
  const auto to_double = [](const auto& v, std::vector<double>& out) {
    for (auto x : v) out.push_back(double(x));
  };
  if constexpr (requires { ctrl.last_open_loop_costs(); }) {  // rmppi::cuda::GpuRmppi (copies from the device)
    to_double(ctrl.last_real_costs(), s.real);
    to_double(ctrl.last_open_loop_costs(), s.nominal);
    s.likelihood_ratio_gap = double(ctrl.last_likelihood_ratio_gap());
    if (chosen >= 0) {
      const auto costs = ctrl.last_candidate_costs();
      const std::size_t Nc = costs.size() / ctrl.last_candidate_free_energies().size();
      for (std::size_t j = 0; j < Nc; ++j) s.candidate.push_back(double(costs[std::size_t(chosen) * Nc + j]));
      s.candidate_free_energy = double(ctrl.last_candidate_free_energies()[std::size_t(chosen)]);
    }
  } else {  // rmppi::Rmppi (scalar or batched executor): the report carries G_LR
    s.likelihood_ratio_gap = double(rep.likelihood_ratio_gap);
    for (const auto& a : ctrl.last_augmented_costs()) {
      s.real.push_back(double(a.real));
      s.nominal.push_back(double(a.nominal_open_loop));
    }
    if (chosen >= 0) {
      const auto& p = ctrl.last_propagation();
      const std::size_t Nc = p.candidate_costs.size() / p.free_energies.size();
      for (std::size_t j = 0; j < Nc; ++j) s.candidate.push_back(double(p.candidate_costs[std::size_t(chosen) * Nc + j]));
      s.candidate_free_energy = double(p.free_energies[std::size_t(chosen)]);
    }
  }
  return s;
}

/// E_M^V of one step (docs/lemma3.md): the largest 99% bootstrap error of the estimates the bound
/// compares, F_MC(x), F_MC(x*) and the chosen candidate's F_i (kMcErrorResamples resamples each).
inline double bootstrap_mc_error(const StepSamples& s, double lambda, std::uint64_t seed) {
  const auto at = [&](const std::vector<double>& c, std::uint64_t k) {
    return c.size() < 2 ? 0.0
                        : rmppi::free_energy_bootstrap_error(c.data(), int(c.size()), lambda, kMcErrorLevel,
                                                             kMcErrorResamples, 3 * seed + k);
  };
  return std::max({at(s.real, 0), at(s.nominal, 1), at(s.candidate, 2)});
}

/// The iLQG sampled rate at one step (closed_loop_sampled_rate): over the trajectory and the gains
/// the step's rollouts used (the CPU provider keeps them), x*_t +- e_t and 4 states per step in the
/// ball of radius ||e_t|| grown with the rate found so far. The GPU provider keeps its gains on the
/// device; there a host copy of the provider recomputes them along the nominal trajectory under
/// the updated sequence U (`fallback`, `U`).
template <class Model, class Controller, class Ilqg>
double ilqg_sampled_rate(const Model& model, const Controller& ctrl, Ilqg fallback, const typename Model::State& x_nom,
                         const typename Model::State& x, std::uint64_t seed) {
  const typename Model::State e0 = x - x_nom;
  if constexpr (requires { ctrl.provider().gains.K; ctrl.provider().xs; }) {
    const auto& p = ctrl.provider();
    std::vector<typename Model::State> xs;
    std::vector<typename Model::Control> us;
    for (const auto& v : p.xs) xs.push_back(v.template cast<double>());
    for (const auto& v : p.us) us.push_back(v.template cast<double>());
    std::vector<Mat<double, Model::kNU, Model::kNX>> K;
    for (const auto& k : p.gains.K) K.push_back(k.template cast<double>());
    return rmppi::closed_loop_sampled_rate(model, xs, us, K, e0, e0.norm(), 4, seed);
  } else {
    std::vector<typename Model::Control> U;
    for (const auto& v : ctrl.control_sequence()) U.push_back(v.template cast<double>());
    const int T = static_cast<int>(U.size());
    std::vector<typename Model::State> xs(static_cast<std::size_t>(T + 1));
    std::vector<typename Model::Control> us(U.size());
    xs[0] = x_nom;
    for (int t = 0; t < T; ++t) {
      us[std::size_t(t)] = clamp_control(model.system, U[std::size_t(t)]);
      xs[std::size_t(t + 1)] = model.step(xs[std::size_t(t)], us[std::size_t(t)]);
    }
    fallback.update(xs.data(), us.data(), T);
    return rmppi::closed_loop_sampled_rate(model, xs, us, fallback.gains.K, e0, e0.norm(), 4, seed);
  }
}

// Step t's part of the bound, completed at step t + 1.
template <class State>
struct PendingStep {
  double F = 0, F_nom = 0, growth[2] = {0, 0}, d_f[2] = {0, 0}, gamma[2] = {0, 0};
  State x, x_nom, x_pred;  // x_t, x*_t, F(x_t, u_t)
};

// Completes the bound on F_MC(x_k) - F_MC(x_{k-1}) at step k > 0: its E_M^V, G_LR and D_t are step
// k's, the rest step k - 1's (`prev`). `dist(f, a, b)` is form f's distance.
template <class Settings, class Report, class State, class Dist>
void complete_bound(const Settings& settings, const Report& rep, const StepSamples& samples, const PendingStep<State>& prev,
                    const State& x, const State& x_nom, double F, double F_nom, const Dist& dist, std::uint64_t seed, int k,
                    CaseResult& r) {
  const auto& l3 = settings.lemma3;
  const double alpha = settings.alpha;
  // E_M^V: the larger of the 99% bootstrap error and the delta method's 3 standard errors (each
  // covers less than its level somewhere, the larger covers at least as often; docs/lemma3.md).
  const double e_delta = l3.mc_error_sigmas * std::max(double(rep.std_error_real), double(rep.std_error_nominal));
  const double e_boot = std::max(e_delta, bootstrap_mc_error(samples, settings.lambda, seed * 100003u + unsigned(k)));
  r.growth.push_back(F - prev.F);
  r.likelihood_ratio_gap.push_back(samples.likelihood_ratio_gap);
  r.premise_candidate.push_back(samples.candidate_free_energy <= alpha ? 1.0 : 0.0);
  r.premise_nominal.push_back(F_nom < alpha ? 1.0 : 0.0);
  r.disturbance.push_back((x - prev.x_pred).norm());
  r.effective_samples.push_back(double(rep.effective_samples));
  r.mc_error_delta.push_back(e_delta);
  r.mc_error_bootstrap.push_back(e_boot);
  if (!std::isfinite(samples.likelihood_ratio_gap)) r.finite = false;
  for (int f = 0; f < 2; ++f) {
    auto& series = r.forms[static_cast<std::size_t>(f)];
    const double D = dist(f, x, prev.x_pred);
    const auto b = rmppi::lemma3_bound(alpha, prev.F_nom, prev.F, e_boot, prev.growth[f], prev.d_f[f], 0.0, D,
                                       std::isfinite(samples.likelihood_ratio_gap) ? samples.likelihood_ratio_gap : 0.0);
    series.bound.push_back(b.rhs);
    series.bound_proof.push_back(b.rhs_proof);
    series.bound_delta.push_back(b.rhs - 2 * e_boot + 2 * e_delta);
    series.ordering.push_back(dist(f, x, x_nom) <= dist(f, x, prev.x_nom) * (1 + 1e-9) + 1e-12 ? 1.0 : 0.0);
    series.gamma.push_back(prev.gamma[f]);
    if (std::isnan(b.rhs)) r.finite = false;  // +inf is a bound (an expanding sampled rate)
  }
}

// Step k's part of the bound: the growth factors, D_F = dist(F(x_k, u), x_k) + dist(x*_k, x_k) per form.
template <class System, class Controller, class Report, class State, class Control, class Dist>
PendingStep<State> start_bound(const System& sys, Controller& ctrl, bool use_ccm, const Report& rep, const State& x,
                               const State& x_nom, const Control& u, double F, double F_nom, const Dist& dist,
                               std::uint64_t seed, int k) {
  const auto& settings = use_ccm ? sys.ccm_settings : sys.ilqg_settings;
  const auto& l3 = settings.lemma3;
  const int T = settings.horizon;
  PendingStep<State> cur{};
  cur.F = F;
  cur.F_nom = F_nom;
  cur.x = x;
  cur.x_nom = x_nom;
  cur.x_pred = sys.model.step(x, u);
  if (use_ccm) {
    cur.gamma[0] = cur.gamma[1] = l3.gamma;
    cur.growth[0] = rmppi::lemma3_growth_factor(l3.lipschitz_terminal, l3.lipschitz_running, l3.gamma, T, l3.tracking_constant);
    cur.growth[1] = rmppi::lemma3_growth_factor(sys.lipschitz_terminal_metric, sys.lipschitz_running_metric, l3.gamma, T, 1.0);
  } else {
    cur.gamma[0] = double(rep.contraction_estimate);
    cur.gamma[1] = ilqg_sampled_rate(sys.model, ctrl, sys.ilqg, x_nom, x, seed * 100003u + unsigned(k));
    for (int f = 0; f < 2; ++f)
      cur.growth[f] = rmppi::lemma3_growth_factor(l3.lipschitz_terminal, l3.lipschitz_running, cur.gamma[f], T, 1.0);
  }
  for (int f = 0; f < 2; ++f) cur.d_f[f] = dist(f, cur.x_pred, x) + dist(f, x_nom, x);
  return cur;
}

// Closed loop of one feedback of `sys`: the plant adds control noise of sys.noise_ratio times the
// assumed covariance; every step evaluates the forms of Lemma 3 that apply (CCM: Euclidean and
// metric; iLQG: empirical and sampled rate) with the same library functions on either back end.
// The bound on the growth from step t to t + 1 is assembled at step t + 1: its alpha - F_MC, growth
// factor and D_F are step t's, its E_M^V, G_LR and D_t (the plant's disturbance) step t + 1's.
template <class System, class Controller>
CaseResult run_case(const System& sys, Controller& ctrl, bool use_ccm, int steps, std::uint64_t seed) {
  using Model = typename System::Model;
  using State = typename Model::State;
  using Control = typename Model::Control;
  const auto& model = sys.model;
  const auto& settings = use_ccm ? sys.ccm_settings : sys.ilqg_settings;
  CaseResult r;
  r.name = sys.name + (use_ccm ? "_ccm" : "_ilqg");
  r.forms.resize(2);
  r.forms[0].name = use_ccm ? "CCM Euclidean" : "iLQG empirical";
  r.forms[1].name = use_ccm ? "CCM metric" : "iLQG sampled";
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const Mat<double, Model::kNU, Model::kNU> L = plant_noise_factor(sys.noise_ratio, settings.sigma);
  // The form's distance: f = 0 Euclidean; f = 1 the metric's geodesic distance for CCM, else Euclidean.
  const auto dist = [&](int f, const State& a, const State& b) {
    if (use_ccm && f == 1) return rmppi::geodesic_distance_upper(sys.ccm.metric(), sys.ccm.solver(), a, b);
    return (a - b).norm();
  };
  State x = sys.x0;
  PendingStep<State> prev{};
  for (int k = 0; k <= steps; ++k) {
    const auto rep = ctrl.step(controller_state<Controller>(x));
    const Control u = rep.u_applied.template cast<double>();
    const State x_nom = rep.x_nominal.template cast<double>();
    const double F = double(rep.free_energy_real), F_nom = double(rep.free_energy_nominal);
    if (!std::isfinite(F) || !std::isfinite(F_nom) || !u.allFinite() || !x_nom.allFinite()) r.finite = false;
    const int chosen = k > 0 ? rep.candidate : -1;
    const StepSamples samples = last_step_samples(ctrl, rep, chosen);
    if (k > 0) complete_bound(settings, rep, samples, prev, x, x_nom, F, F_nom, dist, seed, k, r);
    if (k == steps) break;
    prev = start_bound(sys, ctrl, use_ccm, rep, x, x_nom, u, F, F_nom, dist, seed, k);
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
/// settings for each (CCM: the metric's gamma; iLQG: gamma estimated every step). A back end that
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
