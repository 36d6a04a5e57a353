#include "free_energy_bound/free_energy_bound.hpp"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cmath>
#include <fstream>
#include <iostream>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "ccmkit/rmppi/rmppi.hpp"
#include "ccmkit/systems/systems.hpp"
#include "backend.hpp"
#include "campaign.hpp"
#include "free_energy_bound/bound_loop.hpp"
#include "report.hpp"
#include "rmppi_setups.hpp"
#include "spec_file.hpp"
#include "statistics.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed metric files are read from the source tree)"
#endif

// The program as a pipeline (as controller_comparison):
//   FreeEnergyBoundSettings --resolve_spec--> Spec (every constant of the experiment, once)
//   Spec --build_*_system--> the two systems (fills the Spec's derived facts: metric rates, Lipschitz constants)
//   (systems, seed) --run_seed_record--> one campaign record (four CaseResults, encode_case/decode_cases)
//   records --decode_cases--> cases --summary_table / terms_table--> ResultsTables (typed columns)
//   (Spec, cases) --render_outputs--> report.md, CSV, PNG (prints only the Spec's and the tables' numbers)
// The Spec is written to <out>/spec.txt; --report-only DIR reads it and the records back and renders.

namespace ccmkit::notebooks {

namespace {

using bound::CaseResult;
using bound::DoubleIntegratorSystem;
using bound::Manchester3System;

constexpr int kMedianResamples = 1000;  // the bootstrap interval of the median ratio bound / growth

// The CPU back end: rmppi::Rmppi in double with fs.threads threads.
template <class System>
CaseResult run_case_cpu(const System& sys, bool use_ccm, int steps, std::uint64_t seed) {
  using Model = typename System::Model;
  using Cost = typename System::Cost;
  using Ccm = typename System::Ccm;
  if (use_ccm) {
    rmppi::Rmppi<Model, Cost, rmppi::FixedFeedback<Ccm>> ctrl(sys.model, sys.cost, sys.ccm_settings,
                                                              rmppi::FixedFeedback<Ccm>{sys.ccm});
    return bound::run_feedback_case(sys, ctrl, true, steps, seed);
  }
  rmppi::Rmppi<Model, Cost, rmppi::IlqgTrackingFeedback<Model>> ctrl(sys.model, sys.cost, sys.ilqg_settings, sys.ilqg);
  return bound::run_feedback_case(sys, ctrl, false, steps, seed);
}

GpuProbe probe_gpu_backend() {
#if defined(CCMKIT_NOTEBOOK_CUDA)
  constexpr std::size_t host_layout = bound::layout_signature();
  if (bound::gpu_layout_signature() != host_layout) {
    // A build problem (the host compiler and nvcc disagree on the layout of the shared types).
    GpuProbe p;
    p.built = true;
    p.why = "free_energy_bound.cpp and free_energy_bound_gpu.cu were compiled with different layouts of the shared types";
    return p;
  }
  return bound::gpu_probe();
#else
  return no_gpu_build();
#endif
}

// One case (CCM or iLQG feedback) of one system on the chosen back end.
template <class System>
CaseResult run_on(bool gpu, const std::string& executor, const System& sys, bool use_ccm, int steps, std::uint64_t seed) {
#if defined(CCMKIT_NOTEBOOK_CUDA)
  if (gpu) return bound::run_case_gpu(sys, use_ccm, steps, seed);
#endif
  if (gpu) throw std::logic_error("free_energy_bound: GPU back end chosen in a build without it");
#if defined(CCMKIT_HAVE_XSIMD)
  if (executor == "simd") return bound::run_case_simd(sys, use_ccm, steps, seed);
#endif
  (void)executor;
  return run_case_cpu(sys, use_ccm, steps, seed);
}

void check(const FreeEnergyBoundSettings& s) {
  const auto bad = [](const std::string& name, double v, const char* expected) {
    throw std::invalid_argument("free_energy_bound: " + name + " = " + format_number(v) + "; expected " + expected);
  };
  if (s.steps < 2) bad("steps", s.steps, ">= 2");
  if (s.executor != "simd" && s.executor != "scalar")
    throw std::invalid_argument("free_energy_bound: executor = '" + s.executor + "'; expected simd or scalar");
#if !defined(CCMKIT_HAVE_XSIMD)
  if (s.executor == "simd")
    throw std::invalid_argument("free_energy_bound: executor = 'simd', but this build has no xsimd (the batched "
                                "executor); use --executor scalar or install libxsimd-dev");
#endif
  if (s.seeds < 1) bad("seeds", s.seeds, ">= 1");
  if (s.first_seed < 0) bad("first_seed", double(s.first_seed), ">= 0");
  if (!(s.noise_ratio_manchester >= 0)) bad("noise_ratio_manchester", s.noise_ratio_manchester, ">= 0");
  if (!(s.noise_ratio_double_integrator >= 0)) bad("noise_ratio_double_integrator", s.noise_ratio_double_integrator, ">= 0");
}

void write_case(const CaseResult& c, const std::filesystem::path& out, MarkdownReport& report) {
  CsvTable t({"step", "growth", "bound_0", "bound_1", "bound_proof_0", "bound_proof_1", "ordering_0", "ordering_1", "gamma_0",
              "gamma_1", "likelihood_ratio_gap", "premise_candidate", "premise_nominal", "disturbance", "mc_error_delta",
              "mc_error_bootstrap", "effective_samples"});
  for (std::size_t i = 0; i < c.growth.size(); ++i)
    t.add_row({double(i), c.growth[i], c.forms[0].bound[i], c.forms[1].bound[i], c.forms[0].bound_proof[i],
               c.forms[1].bound_proof[i], c.forms[0].ordering[i], c.forms[1].ordering[i], c.forms[0].gamma[i],
               c.forms[1].gamma[i], c.likelihood_ratio_gap[i], c.premise_candidate[i], c.premise_nominal[i], c.disturbance[i],
               c.mc_error_delta[i], c.mc_error_bootstrap[i], c.effective_samples[i]});
  const auto csv = out / (c.name + ".csv");
  t.write(csv);
  if (plot_png(out / (c.name + ".png"),
               {{csv, 1, 2, "measured growth F(x_{t+1}) - F(x_t) (> 0 only)", "points pt 7 ps 0.5 lc rgb 'blue'"},
                {csv, 1, 3, "Lemma 3 bound, " + c.forms[0].name, "lines lc rgb 'red'"},
                {csv, 1, 4, "Lemma 3 bound, " + c.forms[1].name, "lines lc rgb 'dark-green'"},
                {csv, 1, 11, "likelihood-ratio gap G_LR (its own term)", "lines lc rgb 'orange'"}},
               {c.name + ": free-energy growth and Lemma 3 bounds (first seed)", "step",
                "free energy", true}))
    report.image(c.name, c.name + ".png");
}

// Hash of a file's bytes (the metric a campaign's records were computed with).
std::string file_hash(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("free_energy_bound: cannot read '" + path + "'");
  std::uint64_t h = 1469598103934665603ull;
  for (char c; in.get(c);) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return std::to_string(h);
}

// The series of one case in a seed's record, each as its length and then its values (exactly, so
// the outputs computed from a record are those of the run), and the finite flag.
template <class Case>  // CaseResult or const CaseResult
auto series_of(Case& c) {
  std::vector<decltype(&c.growth)> v{&c.growth};
  for (auto& f : c.forms)
    for (auto* x : {&f.bound, &f.bound_proof, &f.bound_delta, &f.ordering, &f.gamma}) v.push_back(x);
  for (auto* x : {&c.likelihood_ratio_gap, &c.premise_candidate, &c.premise_nominal, &c.disturbance, &c.effective_samples,
                  &c.mc_error_delta, &c.mc_error_bootstrap})
    v.push_back(x);
  return v;
}
void encode_case(const CaseResult& c, std::string& s) {
  const auto put = [&s](const std::string& f) {
    if (!s.empty()) s += ' ';
    s += f;
  };
  put(c.finite ? "1" : "0");
  for (const auto* v : series_of(c)) {
    put(std::to_string(v->size()));
    for (double x : *v) put(campaign::exact(x));
  }
}
// The labels are those bound::run_case gives (the record holds numbers only).
std::vector<CaseResult> decode_cases(const std::string& text, const std::vector<std::string>& system_names, long long seed) {
  const auto f = campaign::fields_of(text);
  std::size_t i = 0;
  const auto need = [&](std::size_t k) {
    if (i + k > f.size())
      throw std::runtime_error("free_energy_bound: the record of seed " + std::to_string(seed) + " is too short (" +
                               std::to_string(f.size()) + " fields)");
  };
  std::vector<CaseResult> out;
  for (const auto& system : system_names)
    for (bool use_ccm : {true, false}) {
      CaseResult c;
      c.name = system + (use_ccm ? "_ccm" : "_ilqg");
      c.forms.resize(2);
      c.forms[0].name = use_ccm ? "CCM Euclidean" : "iLQG empirical";
      c.forms[1].name = use_ccm ? "CCM metric" : "iLQG sampled";
      need(1);
      c.finite = campaign::parse_integer(f[i++]) != 0;
      for (auto* v : series_of(c)) {
        need(1);
        const long long n = campaign::parse_integer(f[i++]);
        if (n < 0) throw std::runtime_error("free_energy_bound: the record of seed " + std::to_string(seed) + " has a negative length");
        const auto len = static_cast<std::size_t>(n);
        need(len);
        for (std::size_t k = 0; k < len; ++k) v->push_back(campaign::parse_double(f[i++]));
      }
      out.push_back(std::move(c));
    }
  if (i != f.size())
    throw std::runtime_error("free_energy_bound: the record of seed " + std::to_string(seed) + " has " + std::to_string(f.size()) +
                             " fields; expected " + std::to_string(i));
  return out;
}

// Pooled statistics of one form over the seeds of one case. "Applicable" steps are those where the
// derivation's premises held (docs/lemma3.md): the chosen candidate passed alpha (no fallback) and
// Step 5's ordering held in the form's distance. held_proof_applicable is the one fraction the proof
// predicts to be 100% for a contracting loop (up to the discrete-time and clamping caveats).
struct FormSummary {
  std::string case_name, form;
  long long steps = 0, held = 0, held_delta = 0, held_proof = 0, positive = 0;
  long long applicable = 0, held_applicable = 0, held_proof_applicable = 0, held_without_gap = 0;
  Interval held_ci{}, held_proof_ci{}, held_proof_applicable_ci{}, median_ci{};
  double median_ratio = 0, p90_ratio = 0, held_min = 1, held_max = 0, gamma_median = 0;
};

FormSummary summarize(const std::vector<CaseResult>& seeds, std::size_t form) {
  FormSummary s;
  s.case_name = seeds.front().name;
  s.form = seeds.front().forms[form].name;
  std::vector<std::vector<double>> ratios_by_seed;
  std::vector<double> ratios, gammas;
  for (const auto& c : seeds) {
    const auto& f = c.forms[form];
    long long held = 0;
    std::vector<double> rs;
    for (std::size_t i = 0; i < c.growth.size(); ++i) {
      const bool h = c.growth[i] <= f.bound[i], hp = c.growth[i] <= f.bound_proof[i];
      held += h ? 1 : 0;
      s.held_delta += c.growth[i] <= f.bound_delta[i] ? 1 : 0;
      s.held_proof += hp ? 1 : 0;
      s.held_without_gap += c.growth[i] <= f.bound[i] - c.likelihood_ratio_gap[i] ? 1 : 0;
      if (c.premise_candidate[i] > 0 && f.ordering[i] > 0) {
        ++s.applicable;
        s.held_applicable += h ? 1 : 0;
        s.held_proof_applicable += hp ? 1 : 0;
      }
      if (c.growth[i] > 0) rs.push_back(f.bound[i] / c.growth[i]);
      gammas.push_back(f.gamma[i]);
    }
    const double frac = c.growth.empty() ? 0 : double(held) / double(c.growth.size());
    s.held_min = std::min(s.held_min, frac);
    s.held_max = std::max(s.held_max, frac);
    s.held += held;
    s.steps += static_cast<long long>(c.growth.size());
    ratios.insert(ratios.end(), rs.begin(), rs.end());
    ratios_by_seed.push_back(std::move(rs));
  }
  s.positive = static_cast<long long>(ratios.size());
  const auto wilson = [](long long k, long long n) { return n > 0 ? wilson_interval(k, n) : Interval{0.0, 1.0}; };
  s.held_ci = wilson(s.held, s.steps);  // no step: no information
  s.held_proof_ci = wilson(s.held_proof, s.steps);
  s.held_proof_applicable_ci = wilson(s.held_proof_applicable, s.applicable);
  s.median_ratio = quantile_of(ratios, 0.5);
  s.p90_ratio = quantile_of(ratios, 0.9);
  s.median_ci = bootstrap_median_interval(ratios_by_seed, kMedianResamples, 7);
  s.gamma_median = quantile_of(gammas, 0.5);
  return s;
}

constexpr const char* kProgram = "free_energy_bound";

// ================================================================ specification

/// The experiment: what the settings choose, the back end, and the two systems' constants. The
/// constants with a value here are defined here only; those marked "resolved" are read by the
/// build_*_system functions from the objects the run builds (the sampler settings, the metric
/// files, the Lipschitz bounds), so the report cannot drift from the run.
struct Spec {
  int steps = 0, seeds = 0, threads = 1;
  long long first_seed = 0;
  unsigned seed = 1;  // seed index i runs with the seed value seed + i
  bool gpu = false;
  std::string executor, device, backend_reason;
  FreeEnergyBoundSizes z;
  double noise_ratio_manchester = 0, noise_ratio_double_integrator = 0;
  int candidates = 0;  // resolved: RMPPI's nominal candidates
  double beta = 0;     // resolved
  // Manchester-3: regulation to the origin (RK4).
  double m3_dt = 0.05, m3_lambda = 10, m3_sigma = 1, m3_u_max = 20, m3_alpha = 200;
  std::vector<double> m3_x0{2.0, -1.5, 1.5};
  // L_q^W: sampled maximum over this many states of the metric's box (and its vertices and centre)
  // from this seed, plus this margin.
  int m3_lipschitz_samples = 20000;
  unsigned m3_lipschitz_seed = 11;
  double m3_lipschitz_margin = 0.1;
  std::string m3_metric_path, m3_metric_hash;  // resolved
  double m3_metric_lambda = 0, m3_gamma = 0, m3_tracking_constant = 0, m3_box = 0, m3_lq = 0, m3_lw = 0, m3_lw_sampled_max = 0,
         m3_lw_certified = 0;  // resolved
  long long m3_lw_states = 0;  // resolved: states the sampled maximum saw
  // Double integrator: the circle task with the robust (Lipschitz) cost (forward Euler).
  double di_dt = 0.02, di_lambda = 5, di_sigma = 0.5, di_u_max = 5, di_alpha = 2000;
  double di_speed_max = 6, di_r_min = 1;  // the robust cost's Lipschitz bound holds on |v| <= speed_max, r >= r_min
  std::vector<double> di_x0{2.0, 0.0, 0.0, 2.0};
  std::string di_metric_path, di_metric_hash;  // resolved
  double di_metric_lambda = 0, di_gamma = 0, di_tracking_constant = 0, di_lq = 0, di_lw = 0, di_gp = 0, di_gv = 0;  // resolved
};

template <class S, class Visit>
void visit_fields(S& s, Visit&& v) {
  v("steps", s.steps), v("seeds", s.seeds), v("threads", s.threads), v("first_seed", s.first_seed), v("seed", s.seed);
  v("gpu", s.gpu), v("executor", s.executor), v("device", s.device), v("backend_reason", s.backend_reason);
  v("samples", s.z.samples), v("horizon", s.z.horizon), v("candidate_samples", s.z.candidate_samples);
  v("noise_ratio_manchester", s.noise_ratio_manchester), v("noise_ratio_double_integrator", s.noise_ratio_double_integrator);
  v("candidates", s.candidates), v("beta", s.beta);
  v("m3_dt", s.m3_dt), v("m3_lambda", s.m3_lambda), v("m3_sigma", s.m3_sigma), v("m3_u_max", s.m3_u_max);
  v("m3_alpha", s.m3_alpha), v("m3_x0", s.m3_x0), v("m3_lipschitz_samples", s.m3_lipschitz_samples);
  v("m3_lipschitz_seed", s.m3_lipschitz_seed), v("m3_lipschitz_margin", s.m3_lipschitz_margin);
  v("m3_metric_path", s.m3_metric_path), v("m3_metric_hash", s.m3_metric_hash), v("m3_metric_lambda", s.m3_metric_lambda);
  v("m3_gamma", s.m3_gamma), v("m3_tracking_constant", s.m3_tracking_constant), v("m3_box", s.m3_box), v("m3_lq", s.m3_lq);
  v("m3_lw", s.m3_lw), v("m3_lw_sampled_max", s.m3_lw_sampled_max), v("m3_lw_certified", s.m3_lw_certified);
  v("m3_lw_states", s.m3_lw_states);
  v("di_dt", s.di_dt), v("di_lambda", s.di_lambda), v("di_sigma", s.di_sigma), v("di_u_max", s.di_u_max);
  v("di_alpha", s.di_alpha), v("di_speed_max", s.di_speed_max), v("di_r_min", s.di_r_min), v("di_x0", s.di_x0);
  v("di_metric_path", s.di_metric_path), v("di_metric_hash", s.di_metric_hash), v("di_metric_lambda", s.di_metric_lambda);
  v("di_gamma", s.di_gamma), v("di_tracking_constant", s.di_tracking_constant), v("di_lq", s.di_lq), v("di_lw", s.di_lw);
  v("di_gp", s.di_gp), v("di_gv", s.di_gv);
}

Spec resolve_spec(const FreeEnergyBoundSettings& fs) {
  check(fs);
  const Backend backend = choose_backend(kProgram, fs.backend, probe_gpu_backend());
#if defined(CCMKIT_HAVE_XSIMD)
  if (!backend.gpu && fs.executor == "simd" && bound::simd_layout_signature() != bound::layout_signature())
    throw std::logic_error("free_energy_bound: free_energy_bound.cpp and free_energy_bound_simd.cpp were compiled with "
                           "different layouts of the shared types (Eigen's alignment settings)");
#endif
  Spec s;
  s.steps = fs.steps, s.seeds = fs.seeds, s.threads = fs.threads, s.first_seed = fs.first_seed, s.seed = fs.seed;
  s.gpu = backend.gpu, s.executor = fs.executor, s.device = backend.device, s.backend_reason = backend.reason;
  s.z = free_energy_bound_sizes(fs, backend.gpu);
  s.noise_ratio_manchester = fs.noise_ratio_manchester, s.noise_ratio_double_integrator = fs.noise_ratio_double_integrator;
  s.m3_metric_path = metric_path(CCMKIT_SOURCE_DIR, fs.manchester_metric, "manchester3.json");
  s.di_metric_path = metric_path(CCMKIT_SOURCE_DIR, fs.double_integrator_metric, "double_integrator.json");
  s.m3_metric_hash = file_hash(s.m3_metric_path);
  s.di_metric_hash = file_hash(s.di_metric_path);
  return s;
}

/// The records' fingerprint: the text of the program before its pipeline form (recorded campaigns still resume).
std::string fingerprint(const Spec& s) {
  std::ostringstream fp;
  fp << "free_energy_bound v2 seed " << s.seed << " steps " << s.steps << " backend " << (s.gpu ? "GPU" : "CPU") << " "
     << (s.gpu ? s.device : "host " + s.executor) << " sizes " << s.z.samples << " " << s.z.horizon << " "
     << s.z.candidate_samples << " noise " << campaign::exact(s.noise_ratio_manchester) << " "
     << campaign::exact(s.noise_ratio_double_integrator) << " metrics " << s.m3_metric_hash << " " << s.di_metric_hash;
  return fp.str();
}

template <int NU>
rmppi::Settings<double, NU> base_settings(Spec& s, double lambda, double sigma2, double u_max) {
  auto r = sampler_settings<NU>(s.z.samples, s.z.horizon, s.z.candidate_samples, lambda, sigma2, u_max, s.threads);
  r.seed = s.seed;
  s.beta = r.beta, s.candidates = r.candidates;
  return r;
}

/// Manchester-3 (regulation to the origin); writes the resolved facts into `s`.
Manchester3System build_m3_system(Spec& s) {
  using Sys = Manchester3System::Sys;
  using Model = Manchester3System::Model;
  Model model;
  model.dt = s.m3_dt;
  Manchester3System::Cost cost;
  cost.Q = Mat<double, 3, 3>::Identity();
  cost.Qf = Mat<double, 3, 3>::Identity();
  const auto metric = load_metric<Sys, 8>(s.m3_metric_path);
  const ccm::GeodesicSettings geodesic;
  // L_q = L_phi: |grad q| = |Q e| <= sqrt(3) * box on the metric's box |x_i| <= box (Q = I).
  s.m3_box = std::min(-metric.region_lower.minCoeff(), metric.region_upper.minCoeff());
  auto r = base_settings<1>(s, s.m3_lambda, s.m3_sigma, s.m3_u_max);
  r.alpha = s.m3_alpha;
  r.lemma3.lipschitz_running = std::sqrt(3.0) * s.m3_box;
  r.lemma3.lipschitz_terminal = r.lemma3.lipschitz_running;
  s.m3_lq = r.lemma3.lipschitz_running;
  // Metric form: L_q^W = sup sqrt(e^T Q W(x) Q e) on the same box, W(x) state-dependent: a sampled
  // maximum plus a margin, capped by sqrt(w_upper) L_q (W <= w_upper I).
  const Model::State lo = Model::State::Constant(-s.m3_box), hi = Model::State::Constant(s.m3_box);
  const auto lw = rmppi::sampled_metric_lipschitz([&](const Model::State& x) { return Model::State(cost.Q * x); }, metric, lo, hi,
                                                  s.m3_lq, s.m3_lipschitz_samples, s.m3_lipschitz_seed, s.m3_lipschitz_margin);
  s.m3_lw = std::min(lw.value, lw.certified), s.m3_lw_sampled_max = lw.sampled_max, s.m3_lw_certified = lw.certified;
  s.m3_lw_states = static_cast<long long>(lw.samples);
  auto sc = r;
  const auto ci = set_ccm_lemma3(sc, metric, model.dt);
  s.m3_metric_lambda = double(metric.lambda), s.m3_gamma = ci.gamma, s.m3_tracking_constant = ci.tracking_constant;
  auto si = r;
  si.lemma3.gamma = 0;  // estimated every step from the AIS rollouts (no guarantee)
  const Model::State x0(s.m3_x0.at(0), s.m3_x0.at(1), s.m3_x0.at(2));
  // (the controllers clamp the total control: the CCM law is unsaturated)
  return Manchester3System{"manchester3", model,  cost, unsaturated_ccm_feedback<Sys, 8>(metric, geodesic), s.m3_metric_path,
                           geodesic,      manchester3_ilqg(model), sc, si, x0, {}, s.noise_ratio_manchester, s.m3_lw, s.m3_lw};
}

/// The double integrator on the circle task with the robust cost; writes the resolved facts into `s`.
DoubleIntegratorSystem build_di_system(Spec& s) {
  using Sys = DoubleIntegratorSystem::Sys;
  using Model = DoubleIntegratorSystem::Model;
  Model model;
  model.dt = s.di_dt;
  DoubleIntegratorSystem::Cost cost;
  cost.robust = true;
  const auto metric = load_metric<Sys, 1>(s.di_metric_path);
  if (!metric.is_constant())
    throw std::invalid_argument("free_energy_bound: the double-integrator metric " + s.di_metric_path + " is not constant");
  const ccm::GeodesicSettings geodesic;
  auto r = base_settings<2>(s, s.di_lambda, s.di_sigma, s.di_u_max);
  r.alpha = s.di_alpha;
  r.lemma3.lipschitz_running = cost.robust_lipschitz_bound(s.di_speed_max, s.di_r_min);
  r.lemma3.lipschitz_terminal = cost.terminal_weight * r.lemma3.lipschitz_running;
  s.di_lq = r.lemma3.lipschitz_running;
  // Metric form, analytic: the robust circle cost's gradient bound splits into the position block
  // G_p = w_track + w_wall + 2 w_speed dv v_max / r_min and the velocity block G_v = 2 w_speed dv
  // (dv = v_max + |v_target|; G_p + G_v = robust_lipschitz_bound), and for the constant W
  // L^W <= sqrt(lambda_max(W_pp)) G_p + sqrt(lambda_max(W_vv)) G_v (metric_lipschitz_from_blocks).
  const double dv = s.di_speed_max + std::abs(cost.target_speed);
  const double w_wall = cost.crash_weight / (cost.half_width - cost.soft_fraction * cost.half_width);
  s.di_gv = 2 * cost.speed_weight * dv;
  s.di_gp = cost.track_weight + w_wall + 2 * cost.speed_weight * dv * s.di_speed_max / s.di_r_min;
  s.di_lw = rmppi::metric_lipschitz_from_blocks<double, 4>(metric.W(Model::State::Zero().eval()), {{0, 2, s.di_gp}, {2, 2, s.di_gv}});
  auto sc = r;
  const auto ci = set_ccm_lemma3(sc, metric, model.dt);
  s.di_metric_lambda = double(metric.lambda), s.di_gamma = ci.gamma, s.di_tracking_constant = ci.tracking_constant;
  auto si = r;
  si.lemma3.gamma = 0;
  const Model::State x0(s.di_x0.at(0), s.di_x0.at(1), s.di_x0.at(2), s.di_x0.at(3));
  return DoubleIntegratorSystem{"double_integrator",      model, cost, unsaturated_ccm_feedback<Sys, 1>(metric, geodesic),
                                s.di_metric_path,         geodesic, double_integrator_ilqg(model), sc, si, x0,
                                circle_initial_sequence(s.z.horizon, model.dt), s.noise_ratio_double_integrator, s.di_lw,
                                cost.terminal_weight * s.di_lw};
}

const std::vector<std::string> kSystemNames{"manchester3", "double_integrator"};

/// Seed index `index`: the four cases with the seed value spec.seed + index (the controller's
/// noise and the plant's); the record depends on the index alone.
template <class M3, class Di>
std::string run_seed_record(const Spec& spec, const M3& m3, const Di& di, long long index) {
  const unsigned seed = spec.seed + static_cast<unsigned>(index);
  std::string text;
  const auto run_both = [&](auto sys) {
    sys.ccm_settings.seed = sys.ilqg_settings.seed = seed;
    for (bool use_ccm : {true, false}) encode_case(run_on(spec.gpu, spec.executor, sys, use_ccm, spec.steps, seed), text);
  };
  run_both(m3);
  run_both(di);
  return text;
}
std::string pct(double v) { return format_number(100 * v, 3) + "%"; }
std::string number(double v, int digits = 3) { return format_number(v, digits); }

// ================================================================ records -> cases -> tables

/// cases[i][j]: case i (Manchester-3 CCM, iLQG, double integrator CCM, iLQG) of the j-th seed.
std::vector<std::vector<CaseResult>> decode_all(const std::vector<campaign::Record>& records) {
  std::vector<std::vector<CaseResult>> cases(4);
  for (const auto& rec : records) {
    auto four = decode_cases(rec.text, kSystemNames, rec.seed);
    for (std::size_t i = 0; i < 4; ++i) cases[i].push_back(std::move(four[i]));
  }
  return cases;
}

using Col = ResultsTable::Column;
using Type = ResultsTable::Type;
constexpr Type kInt = Type::kInteger, kReal = Type::kReal, kText = Type::kText;

/// summary.csv: one row per case and form of the bound, pooled over the seeds (counts of steps
/// with their Wilson intervals; the ratio bound / growth over the steps with growth > 0).
ResultsTable summary_table(const std::vector<std::vector<CaseResult>>& cases) {
  ResultsTable t({{"case", kText}, {"form", kText}, {"steps", kInt}, {"held", kInt}, {"held_lo", kReal}, {"held_hi", kReal},
                  {"held_proof", kInt}, {"held_proof_lo", kReal}, {"held_proof_hi", kReal}, {"applicable_steps", kInt},
                  {"held_applicable", kInt}, {"held_applicable_lo", kReal}, {"held_applicable_hi", kReal},
                  {"held_proof_applicable", kInt}, {"held_proof_applicable_lo", kReal}, {"held_proof_applicable_hi", kReal},
                  {"held_without_gap", kInt}, {"held_delta_error", kInt}, {"median_ratio", kReal}, {"median_lo", kReal},
                  {"median_hi", kReal}, {"p90_ratio", kReal}, {"positive_steps", kInt}, {"held_min_seed", kReal},
                  {"held_max_seed", kReal}, {"gamma_median", kReal}});
  const auto wilson = [](long long k, long long n) { return n > 0 ? wilson_interval(k, n) : Interval{0.0, 1.0}; };  // no step: no information
  for (const auto& runs : cases)
    for (std::size_t f = 0; f < 2; ++f) {
      const FormSummary s = summarize(runs, f);
      const Interval ha = wilson(s.held_applicable, s.applicable);
      t.add_row({s.case_name, s.form, s.steps, s.held, s.held_ci.lo, s.held_ci.hi, s.held_proof, s.held_proof_ci.lo,
                 s.held_proof_ci.hi, s.applicable, s.held_applicable, ha.lo, ha.hi, s.held_proof_applicable,
                 s.held_proof_applicable_ci.lo, s.held_proof_applicable_ci.hi, s.held_without_gap, s.held_delta,
                 s.median_ratio, s.median_ci.lo, s.median_ci.hi, s.p90_ratio, s.positive, s.held_min, s.held_max,
                 s.gamma_median});
    }
  return t;
}

/// terms.csv: the measured terms of the bound per case, pooled over the seeds' steps.
ResultsTable terms_table(const std::vector<std::vector<CaseResult>>& cases) {
  ResultsTable t({{"case", kText}, {"ess_median", kReal}, {"mc_error_delta_median", kReal}, {"mc_error_median", kReal},
                  {"mc_error_p90", kReal}, {"gap_median", kReal}, {"gap_p90", kReal}, {"disturbance_median", kReal},
                  {"premise_candidate", kReal}, {"premise_nominal", kReal}});
  const auto mean = [](const std::vector<double>& v) {
    double m = 0;
    for (double x : v) m += x / double(v.size());
    return m;
  };
  for (const auto& runs : cases) {
    std::vector<double> ess, ed, eb, gap, pc, pn, dist;
    for (const auto& c : runs) {
      ess.insert(ess.end(), c.effective_samples.begin(), c.effective_samples.end());
      ed.insert(ed.end(), c.mc_error_delta.begin(), c.mc_error_delta.end());
      eb.insert(eb.end(), c.mc_error_bootstrap.begin(), c.mc_error_bootstrap.end());
      gap.insert(gap.end(), c.likelihood_ratio_gap.begin(), c.likelihood_ratio_gap.end());
      pc.insert(pc.end(), c.premise_candidate.begin(), c.premise_candidate.end());
      pn.insert(pn.end(), c.premise_nominal.begin(), c.premise_nominal.end());
      dist.insert(dist.end(), c.disturbance.begin(), c.disturbance.end());
    }
    t.add_row({runs.front().name, quantile_of(ess, 0.5), quantile_of(ed, 0.5), quantile_of(eb, 0.5), quantile_of(eb, 0.9),
               quantile_of(gap, 0.5), quantile_of(gap, 0.9), quantile_of(dist, 0.5), mean(pc), mean(pn)});
  }
  return t;
}

// ================================================================ the report (from the Spec and the tables)

std::string backend_note(const Spec& s) {
  if (s.gpu)
    return "GPU, " + s.device + " (rmppi::cuda::GpuRmppi in float; CCM through GpuFixedFeedback, iLQG gains recomputed on the device)";
  if (s.executor == "simd")
    return "CPU, batched SIMD executor (rmppi::BatchedRmppi in float, two SIMD batches of samples per rollout call, " +
           std::to_string(s.threads) + " thread(s))";
  return "CPU, scalar executor (rmppi::Rmppi in double, " + std::to_string(s.threads) + " thread(s))";
}
std::string vector_text(const std::vector<double>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + number(v[i]);
  return s;
}

void render_setup(const Spec& s, MarkdownReport& report) {
  report.paragraph("Back end: " + backend_note(s) + "; chosen by " + s.backend_reason +
                   ". The plant and its noise are simulated in double on the host; every form of the bound is evaluated "
                   "on the host by the same library functions (rmppi/lemma3.hpp, lemma3_metric.hpp) for either back end.");
  report.paragraph(
      "RMPPI (" + std::to_string(s.z.samples) + " rollouts x " + std::to_string(s.z.horizon) + " steps, " +
      std::to_string(s.candidates) + " candidates x " + std::to_string(s.z.candidate_samples) + " samples, beta " +
      number(s.beta) + ", " + std::to_string(s.steps) + " closed-loop steps, " + std::to_string(s.seeds) + " seed(s) " +
      std::to_string(s.seed + static_cast<unsigned>(s.first_seed)) + ".." +
      std::to_string(s.seed + static_cast<unsigned>(s.first_seed + s.seeds - 1)) +
      " per case) with CCM and with iLQG tracking feedback. The plant's control noise has " + number(s.noise_ratio_manchester) +
      " (Manchester-3) and " + number(s.noise_ratio_double_integrator) +
      " (double integrator) times the variance RMPPI assumes. Manchester-3 regulates from (" + vector_text(s.m3_x0) +
      ") to the origin (dt " + number(s.m3_dt) + " s, RK4, q = phi = |x|^2 / 2, lambda " + number(s.m3_lambda) + ", Sigma " +
      number(s.m3_sigma) + ", |u| <= " + number(s.m3_u_max) + ", alpha " + number(s.m3_alpha, 6) +
      "); the double integrator runs the circle task with the robust cost from (" + vector_text(s.di_x0) + ") (dt " +
      number(s.di_dt) + " s, lambda " + number(s.di_lambda) + ", Sigma " + number(s.di_sigma) + " I, |u_i| <= " +
      number(s.di_u_max) + ", alpha " + number(s.di_alpha, 6) + "). CCM rates: Manchester-3 gamma = exp(-lambda dt) = " +
      number(s.m3_gamma, 5) + " (the committed metric's checked rate, lambda " + number(s.m3_metric_lambda) +
      "; Euclidean c = sqrt(w_upper/w_lower) = " + number(s.m3_tracking_constant) + "), double integrator gamma = " +
      number(s.di_gamma, 5) + " (committed constant metric, lambda " + number(s.di_metric_lambda) + "; Euclidean c = " +
      number(s.di_tracking_constant) + "); metric c = 1. docs/lemma3.md derives the forms.");
}

void render_forms(MarkdownReport& report) {
  report.heading("The forms of the bound");
  report.paragraph(
      "Every form bounds F_MC(x_{t+1}) - F_MC(x_t) by (alpha - F_MC(x*_t)) + 2 E_M^V + c (L_phi gamma^T + L_q sum_{t=1}^{T} "
      "gamma^t) (D_F + D_t) + G_LR (the statement; 'as proved' has alpha - F_MC(x_t) in place of alpha - F_MC(x*_t)). "
      "D_t = dist(x_{t+1}, F(x_t, u_t)) is the plant's disturbance, measured (the statement drops it, the proof needs it). "
      "G_LR is the likelihood-ratio gap of step t + 1, measured: the real rollouts carry the control cost of the mean u + k, "
      "the nominal ones that of u, and no Lipschitz term bounds the difference. E_M^V is the larger of the " +
      number(100 * bound::kMcErrorLevel) + "% bootstrap quantile (" + std::to_string(bound::kMcErrorResamples) +
      " resamples) of the deviations of the three estimates the derivation compares at step t + 1 (F_MC(x_{t+1}), "
      "F_MC(x*_{t+1}) and the chosen candidate's estimate) and the delta method's 3 lambda sqrt(1/ESS - 1/N); its measured "
      "coverage is 98% at a large ESS and about 94% and 87% at ESS 12 and 1.4 (docs/lemma3.md); the delta-method estimate "
      "alone is kept for comparison. CCM Euclidean: norms, gamma = exp(-lambda dt), c = sqrt(w_upper/w_lower), Euclidean L. CCM metric: "
      "distances are geodesic distances (the solver's curve energy, capped by ||.||/sqrt(w_lower)), gamma = exp(-lambda dt), "
      "c = 1, L^W in the metric. iLQG empirical (no guarantee): gamma from the AIS rollouts each step, c = 1. iLQG sampled "
      "(no guarantee): gamma = the largest ||A_t(x) + B_t(x) K_t||_2 over the gains and trajectory the step's rollouts used, "
      "at x*_t, x*_t +- e and 4 states per step in a ball whose radius grows with the rate found (a sampled lower estimate of "
      "the worst case, may exceed 1). The CCM rate exp(-lambda dt) is the continuous-time certificate's; the sampled, "
      "integrated and clamped loop only approximates it (docs/lemma3.md measures the discrete-time rate).");
  report.paragraph(
      "Premises (docs/lemma3.md): the derivation needs the chosen nominal state's estimate below alpha (Algorithm 3 did not "
      "fall back to the least free energy) and Step 5's ordering dist(x_{t+1}, x*_{t+1}) <= dist(x_{t+1}, x*_t), which the "
      "Euclidean candidate choice gives whenever x*_t's candidate passes but which is not implied in the metric. 'Applicable' "
      "steps are those where both held; there the proof's form is a theorem up to the contraction assumption.");
}

void render_lipschitz(const Spec& s, MarkdownReport& report) {
  report.paragraph("Manchester-3: L_q = L_phi = sqrt(3) * " + number(s.m3_box) + " = " + number(s.m3_lq, 4) +
                   " (analytic, |Q e| on the metric's box); L_q^W = L_phi^W = " + number(s.m3_lw, 4) + " = sampled maximum " +
                   number(s.m3_lw_sampled_max, 4) + " over " + std::to_string(s.m3_lw_states) +
                   " states of the box (vertices, centre, uniform) plus a " + number(100 * s.m3_lipschitz_margin) +
                   "% margin (checked on samples, not proved); the upper bound sqrt(w_upper) L_q (proved, given the metric's "
                   "bounds) is " + number(s.m3_lw_certified, 4) + ".");
  report.paragraph("Double integrator: L_q = " + number(s.di_lq, 5) + " (analytic bound of the robust circle cost on |v| <= " +
                   number(s.di_speed_max) + ", r >= " + number(s.di_r_min) + "; L_phi = terminal_weight L_q); L_q^W = " +
                   number(s.di_lw, 5) + " (analytic: position block " + number(s.di_gp, 5) + ", velocity block " +
                   number(s.di_gv, 4) + ", weighted by sqrt(lambda_max) of the blocks of the committed constant W).");
}

// "12.5% [3.2%, 40%]" of the count `k` of `n` with its interval columns `lo`, `hi`.
std::string held_text(const ResultsTable& t, std::size_t r, const std::string& k, const std::string& n, const std::string& ci) {
  const long long kk = t.integer(r, k), nn = t.integer(r, n);
  if (nn == 0) return "- (no step)";
  return pct(double(kk) / double(nn)) + " [" + pct(t.real(r, ci + "_lo")) + ", " + pct(t.real(r, ci + "_hi")) + "]";
}

void render_summary(const ResultsTable& t, MarkdownReport& report) {
  std::vector<std::vector<std::string>> rows, prows;
  for (std::size_t r = 0; r < t.rows(); ++r) {
    const std::string form = t.text(r, "form") + (t.text(r, "form").rfind("iLQG", 0) == 0 ? " (no guarantee)" : "");
    const double steps = double(t.integer(r, "steps"));
    const auto frac = [&](const char* c) { return pct(double(t.integer(r, c)) / steps); };
    rows.push_back({t.text(r, "case"), form, held_text(t, r, "held", "steps", "held"),
                    held_text(t, r, "held_proof", "steps", "held_proof"),
                    number(t.real(r, "median_ratio")) + " [" + number(t.real(r, "median_lo")) + ", " +
                        number(t.real(r, "median_hi")) + "]",
                    number(t.real(r, "p90_ratio")),
                    std::to_string(t.integer(r, "positive_steps")) + " / " + std::to_string(t.integer(r, "steps")),
                    frac("held_delta_error"), frac("held_without_gap"),
                    pct(t.real(r, "held_min_seed")) + " .. " + pct(t.real(r, "held_max_seed")),
                    number(t.real(r, "gamma_median"), 4)});
    prows.push_back({t.text(r, "case"), form,
                     std::to_string(t.integer(r, "applicable_steps")) + " / " + std::to_string(t.integer(r, "steps")),
                     held_text(t, r, "held_applicable", "applicable_steps", "held_applicable"),
                     held_text(t, r, "held_proof_applicable", "applicable_steps", "held_proof_applicable")});
  }
  report.heading("Summary");
  report.table({"case", "form", "held, statement [Wilson 95%]", "held, as proved [Wilson 95%]",
                "median bound / growth (growth > 0) [bootstrap 95%]", "90th percentile", "steps with growth > 0",
                "held with the delta-method E_M^V", "held without G_LR", "held, range over seeds", "median gamma"},
               rows);
  report.heading("Where the derivation's premises held");
  report.table({"case", "form", "applicable steps", "held there, statement", "held there, as proved"}, prows);
  report.paragraph("Intervals: the held fractions' Wilson intervals treat the pooled steps of all seeds as independent "
                   "trials (steps of one run are correlated, so they are optimistic; the range over seeds is beside them); the "
                   "median's interval is a percentile bootstrap that resamples whole seeds (" + std::to_string(kMedianResamples) +
                   " resamples; with one seed, the "
                   "steps). A tighter bound has a smaller ratio bound / growth. The iLQG forms carry no guarantee.");
}

void render_terms(const ResultsTable& t, MarkdownReport& report) {
  std::vector<std::vector<std::string>> rows;
  for (std::size_t r = 0; r < t.rows(); ++r)
    rows.push_back({t.text(r, "case"), number(t.real(r, "ess_median")), number(t.real(r, "mc_error_delta_median")),
                    number(t.real(r, "mc_error_median")), number(t.real(r, "mc_error_p90")), number(t.real(r, "gap_median")),
                    number(t.real(r, "gap_p90")), number(t.real(r, "disturbance_median")), pct(t.real(r, "premise_candidate")),
                    pct(t.real(r, "premise_nominal"))});
  report.heading("Measured terms: E_M^V, G_LR, D_t and the premises");
  report.table({"case", "median ESS", "median E_M^V, delta", "median E_M^V used", "p90 E_M^V used", "median G_LR", "p90 G_LR",
                "median D_t (Euclidean)", "candidate passed alpha", "F_MC(x*_{t+1}) < alpha"},
               rows);
  report.paragraph("The lemma as stated has alpha - F_MC(x*_t). Its proof bounds F_MC(x_{t+1}) itself by alpha + 2 E_M^V + "
                   "the growth term + G_LR and then subtracts the real state's estimate F_MC(x_t); that form is in the column "
                   "'as proved'. The two differ by F_MC(x_t) - F_MC(x*_t), so the statement is not implied by the proof where "
                   "F_MC(x*_t) > F_MC(x_t).");
}

std::vector<std::string> headlines_of(const Spec& s, const ResultsTable& t) {
  const auto med = [&](std::size_t k) { return number(t.real(k, "median_ratio")); };
  const auto frac = [&](std::size_t k, const char* c) { return pct(double(t.integer(k, c)) / double(t.integer(k, "steps"))); };
  const auto held = [&](std::size_t k) { return frac(k, "held"); };
  const auto held_proof = [&](std::size_t k) { return frac(k, "held_proof"); };
  return {"median bound/growth, Manchester-3: CCM Euclidean " + med(0) + ", CCM metric " + med(1) + ", iLQG empirical " + med(2) +
              ", iLQG sampled " + med(3),
          "median bound/growth, double integrator: CCM Euclidean " + med(4) + ", CCM metric " + med(5) + ", iLQG empirical " +
              med(6) + ", iLQG sampled " + med(7),
          "bound held, statement (same order): " + held(0) + " / " + held(1) + " / " + held(2) + " / " + held(3) + "; " + held(4) +
              " / " + held(5) + " / " + held(6) + " / " + held(7) + " of " + std::to_string(t.integer(0, "steps")) +
              " steps per case",
          "bound held, as proved: " + held_proof(0) + " / " + held_proof(1) + " / " + held_proof(2) + " / " + held_proof(3) +
              "; " + held_proof(4) + " / " + held_proof(5) + " / " + held_proof(6) + " / " + held_proof(7),
          std::string("back end: ") + (s.gpu ? "GPU, " + s.device : std::string("CPU")) + " (" + s.backend_reason + "); " +
              std::to_string(s.z.samples) + " samples x " + std::to_string(s.z.horizon) + " steps; " +
              std::to_string(s.seeds) + " seed(s)"};
}

/// Every output of a finished campaign, from its Spec and records alone (no metric file, no device).
ProgramSummary render_outputs(const Spec& s, const std::vector<campaign::Record>& records, const std::filesystem::path& out) {
  const auto cases = decode_all(records);
  std::filesystem::create_directories(out);
  MarkdownReport report("Free-energy growth of RMPPI against the Lemma 3 bound: CCM vs iLQG");
  render_setup(s, report);
  render_forms(report);
  render_lipschitz(s, report);
  ProgramSummary sum;
  sum.name = kProgram;
  for (const auto& runs : cases) {
    for (const auto& c : runs) sum.ok = sum.ok && c.finite;
    write_case(runs.front(), out, report);
  }
  const ResultsTable summary = summary_table(cases), terms = terms_table(cases);
  summary.write(out / "summary.csv");
  terms.write(out / "terms.csv");
  render_summary(summary, report);
  render_terms(terms, report);
  sum.report = out / "report.md";
  campaign::write_output(sum.report, report.text());
  sum.headlines = headlines_of(s, summary);
  return sum;
}

}  // namespace

FreeEnergyBoundSizes free_energy_bound_sizes(const FreeEnergyBoundSettings& s, bool gpu) {
  FreeEnergyBoundSizes z = gpu ? kFreeEnergyBoundGpuDefaults : kFreeEnergyBoundCpuDefaults;
  if (s.samples) z.samples = *s.samples;
  if (s.horizon) z.horizon = *s.horizon;
  if (s.candidate_samples) z.candidate_samples = *s.candidate_samples;
  return z;
}

bool free_energy_bound_gpu_available(std::string* why) {
  const GpuProbe p = probe_gpu_backend();
  if (!p.available && why) *why = p.why;
  return p.available;
}

ProgramSummary run_free_energy_bound(const FreeEnergyBoundSettings& fs, const std::filesystem::path& out) {
  Spec spec = resolve_spec(fs);
  std::cout << "ccmkit_free_energy_bound: back end " << backend_note(spec) << "; chosen by " << spec.backend_reason << "\n";
  const Manchester3System m3 = build_m3_system(spec);
  const DoubleIntegratorSystem di = build_di_system(spec);
  std::cout << "ccmkit_free_energy_bound: " << spec.z.samples << " samples x " << spec.z.horizon << " steps, RMPPI "
            << spec.candidates << " x " << spec.z.candidate_samples << ", " << spec.steps << " closed-loop steps per case\n";
  campaign::CampaignSettings camp;
  camp.seeds = {spec.first_seed, spec.first_seed + spec.seeds};
  camp.threads = 1;  // the controllers use spec.threads
  camp.control = fs.run;
  const auto result = campaign::run_campaign(camp, out / "campaign", kProgram, fingerprint(spec),
                                             [&](long long index) { return run_seed_record(spec, m3, di, index); });
  if (!result.writes_outputs) {
    ProgramSummary part;
    part.name = kProgram;
    part.report = out / "campaign";
    part.headlines.push_back("free_energy_bound: " + std::to_string(result.computed) + " seed(s) run, " +
                             std::to_string(result.reused) + " from records; records in " + (out / "campaign").string());
    return part;
  }
  std::cout << "ccmkit_free_energy_bound: " << result.records.size() << " seed(s) (" << result.computed << " run here, "
            << result.reused << " from records)\n";
  std::filesystem::create_directories(out);
  campaign::write_output(out / "spec.txt", spec::text_of(spec, [](const Spec& s, auto& w) { visit_fields(s, w); }));
  return render_outputs(spec, result.records, out);
}

ProgramSummary render_free_energy_bound_report(const std::filesystem::path& dir) {
  Spec spec;
  spec::SpecReader reader = spec::SpecReader::from_file(dir / "spec.txt");
  visit_fields(spec, reader);
  reader.finish();
  std::vector<campaign::Record> records;
  for (auto& r : campaign::read_records(dir / "campaign", kProgram, fingerprint(spec)))
    if (r.seed >= spec.first_seed && r.seed < spec.first_seed + spec.seeds) records.push_back(std::move(r));
  if (static_cast<long long>(records.size()) != spec.seeds)
    throw std::runtime_error("free_energy_bound: " + (dir / "campaign").string() + " holds " + std::to_string(records.size()) +
                             " records of this specification; expected " + std::to_string(spec.seeds) +
                             " (an unfinished campaign: run it with --resume or --merge)");
  return render_outputs(spec, records, dir);
}

}  // namespace ccmkit::notebooks
