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
#include "statistics.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed metric files are read from the source tree)"
#endif

namespace ccmkit::notebooks {

namespace {

using bound::CaseResult;
using bound::DoubleIntegratorSystem;
using bound::Manchester3System;

template <class Model>
rmppi::Settings<double, Model::kNU> base_settings(const FreeEnergyBoundSettings& fs, const FreeEnergyBoundSizes& z,
                                                  double lambda, double sigma2, double u_max) {
  auto s = sampler_settings<Model::kNU>(z.samples, z.horizon, z.candidate_samples, lambda, sigma2, u_max, fs.threads);
  s.seed = fs.seed;
  return s;
}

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
CaseResult run_on(const Backend& backend, const std::string& executor, const System& sys, bool use_ccm, int steps,
                  std::uint64_t seed) {
#if defined(CCMKIT_NOTEBOOK_CUDA)
  if (backend.gpu) return bound::run_case_gpu(sys, use_ccm, steps, seed);
#endif
  if (backend.gpu) throw std::logic_error("free_energy_bound: GPU back end chosen in a build without it");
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
  s.median_ci = bootstrap_median_interval(ratios_by_seed, 1000, 7);
  s.gamma_median = quantile_of(gammas, 0.5);
  return s;
}

std::string pct(double v) { return format_number(100 * v, 3) + "%"; }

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
  check(fs);
  const Backend backend = choose_backend("free_energy_bound", fs.backend, probe_gpu_backend());
#if defined(CCMKIT_HAVE_XSIMD)
  if (!backend.gpu && fs.executor == "simd" && bound::simd_layout_signature() != bound::layout_signature())
    throw std::logic_error("free_energy_bound: free_energy_bound.cpp and free_energy_bound_simd.cpp were compiled with "
                           "different layouts of the shared types (Eigen's alignment settings)");
#endif
  const FreeEnergyBoundSizes z = free_energy_bound_sizes(fs, backend.gpu);
  const std::string backend_note =
      backend.gpu ? "GPU, " + backend.device +
                        " (rmppi::cuda::GpuRmppi in float; CCM through GpuFixedFeedback, iLQG gains recomputed on the device)"
                  : fs.executor == "simd"
                      ? "CPU, batched SIMD executor (rmppi::BatchedRmppi in float, two SIMD batches of samples per rollout call, " +
                            std::to_string(fs.threads) + " thread(s))"
                      : "CPU, scalar executor (rmppi::Rmppi in double, " + std::to_string(fs.threads) + " thread(s))";
  std::cout << "ccmkit_free_energy_bound: back end " << backend_note << "; chosen by " << backend.reason << "\n"
            << "ccmkit_free_energy_bound: " << z.samples << " samples x " << z.horizon << " steps, RMPPI 9 x "
            << z.candidate_samples << ", " << fs.steps << " closed-loop steps per case\n";
  std::filesystem::create_directories(out);
  MarkdownReport report("Free-energy growth of RMPPI against the Lemma 3 bound: CCM vs iLQG");
  // The systems (everything that does not depend on the seed), then the campaign over the seeds.
  std::optional<Manchester3System> m3_system;
  std::optional<DoubleIntegratorSystem> di_system;
  std::array<std::string, 4> gamma_sources;  // per case: m3 CCM, m3 iLQG, DI CCM, DI iLQG
  std::vector<std::string> lipschitz_notes;

  // ---------------- Manchester-3: regulation to the origin, dt = 0.05 s (RK4).
  {
    using Sys = Manchester3System::Sys;
    using Model = Manchester3System::Model;
    Model model;
    model.dt = 0.05;
    Manchester3System::Cost cost;
    cost.Q = Mat<double, 3, 3>::Identity();
    cost.Qf = Mat<double, 3, 3>::Identity();
    const std::string path = metric_path(CCMKIT_SOURCE_DIR, fs.manchester_metric, "manchester3.json");
    const auto metric = load_metric<Sys, 8>(path);
    const ccm::GeodesicSettings geodesic;
    // L_q = L_phi: |grad q| = |Q e| <= sqrt(3) * 10 on the metric's box |x_i| <= 10 (Q = I).
    const double box = std::min(-metric.region_lower.minCoeff(), metric.region_upper.minCoeff());
    auto s = base_settings<Model>(fs, z, 10.0, 1.0, 20.0);
    s.alpha = 200.0;
    s.lemma3.lipschitz_running = std::sqrt(3.0) * box;
    s.lemma3.lipschitz_terminal = s.lemma3.lipschitz_running;
    // Metric form: L_q^W = sup sqrt(e^T Q W(x) Q e) on the same box, W(x) state-dependent: a sampled
    // maximum (vertices, centre, 20000 uniform states) plus 10%, capped by the
    // sqrt(w_upper) L_q (W <= w_upper I).
    const Model::State lo = Model::State::Constant(-box), hi = Model::State::Constant(box);
    const auto lw = rmppi::sampled_metric_lipschitz(
        [&](const Model::State& x) { return Model::State(cost.Q * x); }, metric, lo, hi, s.lemma3.lipschitz_running, 20000, 11, 0.1);
    const double Lw = std::min(lw.value, lw.certified);
    lipschitz_notes.push_back("Manchester-3: L_q = L_phi = sqrt(3) * " + format_number(box, 3) + " = " +
                              format_number(s.lemma3.lipschitz_running, 4) +
                              " (analytic, |Q e| on the metric's box); L_q^W = L_phi^W = " + format_number(Lw, 4) +
                              " = sampled maximum " + format_number(lw.sampled_max, 4) + " over " + std::to_string(lw.samples) +
                              " states of the box (vertices, centre, uniform) plus a 10% margin (checked on samples, not proved); the "
                              "upper bound sqrt(w_upper) L_q (proved, given the metric's bounds) is " + format_number(lw.certified, 4) + ".");
    auto sc = s;
    const auto ci = set_ccm_lemma3(sc, metric, model.dt);
    auto si = s;
    si.lemma3.gamma = 0;  // estimated every step from the AIS rollouts (no guarantee)
    m3_system.emplace(Manchester3System{"manchester3",
                               model,
                               cost,
                               unsaturated_ccm_feedback<Sys, 8>(metric, geodesic),  // the controllers clamp the total control
                               path,
                               geodesic,
                               manchester3_ilqg(model),
                               sc,
                               si,
                               Model::State(2.0, -1.5, 1.5),
                               {},
                               fs.noise_ratio_manchester,
                               Lw,
                               Lw});
    gamma_sources[0] = "gamma = exp(-lambda dt) = " + format_number(ci.gamma, 5) + " (the committed metric's checked rate, lambda " +
                       format_number(double(metric.lambda), 3) + "); Euclidean c = sqrt(w_upper/w_lower) = " +
                       format_number(ci.tracking_constant, 3) + ", metric c = 1";
    gamma_sources[1] = "empirical: from the AIS rollouts each step; sampled: max ||A + B K_t||_2 at sampled states (no guarantee)";
  }
  // ---------------- Double integrator: the circle task with the robust (Lipschitz) cost, dt = 0.02 s.
  {
    using Sys = DoubleIntegratorSystem::Sys;
    using Model = DoubleIntegratorSystem::Model;
    Model model;
    model.dt = 0.02;
    DoubleIntegratorSystem::Cost cost;
    cost.robust = true;
    const std::string path = metric_path(CCMKIT_SOURCE_DIR, fs.double_integrator_metric, "double_integrator.json");
    const auto metric = load_metric<Sys, 1>(path);
    const ccm::GeodesicSettings geodesic;
    auto s = base_settings<Model>(fs, z, 5.0, 0.5, 5.0);
    s.alpha = 2000.0;
    const double speed_max = 6.0, r_min = 1.0;
    s.lemma3.lipschitz_running = cost.robust_lipschitz_bound(speed_max, r_min);
    s.lemma3.lipschitz_terminal = cost.terminal_weight * s.lemma3.lipschitz_running;
    // Metric form, analytic: the robust circle cost's gradient bound splits into the position block
    // G_p = w_track + w_wall + 2 w_speed dv v_max / r_min and the velocity block G_v = 2 w_speed dv
    // (dv = v_max + |v_target|; G_p + G_v = robust_lipschitz_bound), and for the constant W
    // L^W <= sqrt(lambda_max(W_pp)) G_p + sqrt(lambda_max(W_vv)) G_v (metric_lipschitz_from_blocks).
    const double dv = speed_max + std::abs(cost.target_speed);
    const double w_wall = cost.crash_weight / (cost.half_width - cost.soft_fraction * cost.half_width);
    const double Gv = 2 * cost.speed_weight * dv, Gp = cost.track_weight + w_wall + 2 * cost.speed_weight * dv * speed_max / r_min;
    if (!metric.is_constant()) throw std::invalid_argument("free_energy_bound: the double-integrator metric " + path + " is not constant");
    const double Lw = rmppi::metric_lipschitz_from_blocks<double, 4>(metric.W(Model::State::Zero().eval()), {{0, 2, Gp}, {2, 2, Gv}});
    lipschitz_notes.push_back("Double integrator: L_q = " + format_number(s.lemma3.lipschitz_running, 5) +
                              " (analytic bound of the robust circle cost on |v| <= 6, r >= 1; L_phi = terminal_weight L_q); "
                              "L_q^W = " + format_number(Lw, 5) + " (analytic: position block " + format_number(Gp, 5) +
                              ", velocity block " + format_number(Gv, 4) + ", weighted by sqrt(lambda_max) of the blocks of the "
                              "committed constant W).");
    auto sc = s;
    const auto ci = set_ccm_lemma3(sc, metric, model.dt);
    auto si = s;
    si.lemma3.gamma = 0;
    di_system.emplace(DoubleIntegratorSystem{"double_integrator",
                                    model,
                                    cost,
                                    unsaturated_ccm_feedback<Sys, 1>(metric, geodesic),
                                    path,
                                    geodesic,
                                    double_integrator_ilqg(model),
                                    sc,
                                    si,
                                    Model::State(2.0, 0.0, 0.0, 2.0),
                                    circle_initial_sequence(z.horizon, model.dt),
                                    fs.noise_ratio_double_integrator,
                                    Lw,
                                    cost.terminal_weight * Lw});
    gamma_sources[2] = "gamma = exp(-lambda dt) = " + format_number(ci.gamma, 5) + " (committed constant metric, lambda " +
                       format_number(double(metric.lambda), 3) + "); Euclidean c = sqrt(w_upper/w_lower) = " +
                       format_number(ci.tracking_constant, 3) + ", metric c = 1";
    gamma_sources[3] = gamma_sources[1];
  }

  // The campaign: seed index i runs the four cases with the seed value fs.seed + i (the controller's
  // noise and the plant's); its record depends on the index alone.
  std::ostringstream fp;
  fp << "free_energy_bound v2 seed " << fs.seed << " steps " << fs.steps << " backend " << backend.name() << " "
     << (backend.gpu ? backend.device : "host " + fs.executor) << " sizes " << z.samples << " " << z.horizon << " "
     << z.candidate_samples << " noise " << campaign::exact(fs.noise_ratio_manchester) << " "
     << campaign::exact(fs.noise_ratio_double_integrator) << " metrics " << file_hash(m3_system->metric_file) << " "
     << file_hash(di_system->metric_file);
  campaign::CampaignSettings camp;
  camp.seeds = {fs.first_seed, fs.first_seed + fs.seeds};
  camp.threads = 1;  // the controllers use fs.threads
  camp.control = fs.run;
  const auto seed_value = [&](long long index) { return fs.seed + static_cast<unsigned>(index); };
  const auto result = campaign::run_campaign(camp, out / "campaign", "free_energy_bound", fp.str(), [&](long long index) {
    const unsigned seed = seed_value(index);
    std::string text;
    const auto run_both = [&](auto sys) {
      sys.ccm_settings.seed = sys.ilqg_settings.seed = seed;
      for (bool use_ccm : {true, false}) encode_case(run_on(backend, fs.executor, sys, use_ccm, fs.steps, seed), text);
    };
    run_both(*m3_system);
    run_both(*di_system);
    return text;
  });
  if (!result.writes_outputs) {
    ProgramSummary part;
    part.name = "free_energy_bound";
    part.report = out / "campaign";
    part.headlines.push_back("free_energy_bound: " + std::to_string(result.computed) + " seed(s) run, " +
                             std::to_string(result.reused) + " from records; records in " + (out / "campaign").string());
    return part;
  }
  std::cout << "ccmkit_free_energy_bound: " << result.records.size() << " seed(s) (" << result.computed << " run here, "
            << result.reused << " from records)\n";
  std::vector<std::vector<CaseResult>> cases(4);
  for (const auto& rec : result.records) {
    auto four = decode_cases(rec.text, {m3_system->name, di_system->name}, rec.seed);
    for (std::size_t i = 0; i < 4; ++i) cases[i].push_back(std::move(four[i]));
  }
  for (std::size_t i = 0; i < 4; ++i) cases[i].front().gamma_source = gamma_sources[i];

  report.paragraph("Back end: " + backend_note + "; chosen by " + backend.reason +
                   ". The plant and its noise are simulated in double on the host; every form of the bound is evaluated "
                   "on the host by the same library functions (rmppi/lemma3.hpp, lemma3_metric.hpp) for either back end.");
  report.paragraph("RMPPI (" + std::to_string(z.samples) + " rollouts x " + std::to_string(z.horizon) + " steps, 9 candidates x " +
                   std::to_string(z.candidate_samples) + " samples, " + std::to_string(fs.steps) + " closed-loop steps, " +
                   std::to_string(fs.seeds) + " seed(s) " + std::to_string(seed_value(fs.first_seed)) + ".." +
                   std::to_string(seed_value(fs.first_seed + fs.seeds - 1)) +
                   " per case) with CCM and with iLQG tracking feedback. The plant's control noise has " +
                   format_number(fs.noise_ratio_manchester, 3) + " (Manchester-3) and " +
                   format_number(fs.noise_ratio_double_integrator, 3) +
                   " (double integrator) times the variance RMPPI assumes. Manchester-3 regulates from (2, -1.5, 1.5) to the "
                   "origin (dt 0.05 s, RK4, alpha 200); the double integrator runs the circle task with the robust cost (dt 0.02 "
                   "s, alpha 2000). docs/lemma3.md derives the forms.");
  report.heading("The forms of the bound");
  report.paragraph(
      "Every form bounds F_MC(x_{t+1}) - F_MC(x_t) by (alpha - F_MC(x*_t)) + 2 E_M^V + c (L_phi gamma^T + L_q sum_{t=1}^{T} "
      "gamma^t) (D_F + D_t) + G_LR (the statement; 'as proved' has alpha - F_MC(x_t) in place of alpha - F_MC(x*_t)). "
      "D_t = dist(x_{t+1}, F(x_t, u_t)) is the plant's disturbance, measured (the statement drops it, the proof needs it). "
      "G_LR is the likelihood-ratio gap of step t + 1, measured: the real rollouts carry the control cost of the mean u + k, "
      "the nominal ones that of u, and no Lipschitz term bounds the difference. E_M^V is the larger of the " +
      format_number(100 * bound::kMcErrorLevel, 3) + "% bootstrap quantile (" + std::to_string(bound::kMcErrorResamples) +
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
  for (const auto& n : lipschitz_notes) report.paragraph(n);

  std::vector<std::vector<std::string>> rows, prows;
  CsvTable summary({"case", "form", "steps", "fraction_held", "held_lo", "held_hi", "fraction_held_proof", "held_proof_lo",
                    "held_proof_hi", "applicable_steps", "fraction_held_applicable", "fraction_held_proof_applicable",
                    "held_proof_applicable_lo", "held_proof_applicable_hi", "fraction_held_without_gap", "median_ratio",
                    "median_lo", "median_hi", "p90_ratio", "positive_steps", "fraction_held_delta_error", "held_min_seed",
                    "held_max_seed", "gamma_median"});
  bool finite = true;
  std::vector<FormSummary> sums;
  const auto wilson_text = [](long long k, long long n) {
    if (n == 0) return std::string("- (no step)");
    const Interval ci = wilson_interval(k, n);
    return pct(double(k) / double(n)) + " [" + pct(ci.lo) + ", " + pct(ci.hi) + "]";
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    for (const auto& c : cases[i]) finite = finite && c.finite;
    write_case(cases[i].front(), out, report);
    for (std::size_t f = 0; f < 2; ++f) {
      const FormSummary fsum = summarize(cases[i], f);
      sums.push_back(fsum);
      const auto frac = [&](long long k) { return double(k) / double(fsum.steps); };
      const auto afrac = [&](long long k) { return fsum.applicable > 0 ? double(k) / double(fsum.applicable) : std::nan(""); };
      summary.add_row({double(i), double(f), double(fsum.steps), frac(fsum.held), fsum.held_ci.lo, fsum.held_ci.hi,
                       frac(fsum.held_proof), fsum.held_proof_ci.lo, fsum.held_proof_ci.hi, double(fsum.applicable),
                       afrac(fsum.held_applicable), afrac(fsum.held_proof_applicable), fsum.held_proof_applicable_ci.lo,
                       fsum.held_proof_applicable_ci.hi, frac(fsum.held_without_gap), fsum.median_ratio, fsum.median_ci.lo,
                       fsum.median_ci.hi, fsum.p90_ratio, double(fsum.positive), frac(fsum.held_delta), fsum.held_min,
                       fsum.held_max, fsum.gamma_median});
      const std::string form = fsum.form + (fsum.form.rfind("iLQG", 0) == 0 ? " (no guarantee)" : "");
      rows.push_back({fsum.case_name, form, wilson_text(fsum.held, fsum.steps), wilson_text(fsum.held_proof, fsum.steps),
                      format_number(fsum.median_ratio, 3) + " [" + format_number(fsum.median_ci.lo, 3) + ", " +
                          format_number(fsum.median_ci.hi, 3) + "]",
                      format_number(fsum.p90_ratio, 3), std::to_string(fsum.positive) + " / " + std::to_string(fsum.steps),
                      pct(frac(fsum.held_delta)), pct(frac(fsum.held_without_gap)),
                      pct(fsum.held_min) + " .. " + pct(fsum.held_max), format_number(fsum.gamma_median, 4)});
      prows.push_back({fsum.case_name, form, std::to_string(fsum.applicable) + " / " + std::to_string(fsum.steps),
                       wilson_text(fsum.held_applicable, fsum.applicable), wilson_text(fsum.held_proof_applicable, fsum.applicable)});
    }
  }
  summary.write(out / "summary.csv");
  report.heading("Summary");
  report.table({"case", "form", "held, statement [Wilson 95%]", "held, as proved [Wilson 95%]",
                "median bound / growth (growth > 0) [bootstrap 95%]", "90th percentile", "steps with growth > 0",
                "held with the delta-method E_M^V", "held without G_LR", "held, range over seeds", "median gamma"},
               rows);
  report.heading("Where the derivation's premises held");
  report.table({"case", "form", "applicable steps", "held there, statement", "held there, as proved"}, prows);
  report.paragraph("Intervals: the held fractions' Wilson intervals treat the pooled steps of all seeds as independent "
                   "trials (steps of one run are correlated, so they are optimistic; the range over seeds is beside them); the "
                   "median's interval is a percentile bootstrap that resamples whole seeds (1000 resamples; with one seed, the "
                   "steps). A tighter bound has a smaller ratio bound / growth. The iLQG forms carry no guarantee.");
  {
    std::vector<std::vector<std::string>> erows;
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
      const auto mean = [](const std::vector<double>& v) {
        double m = 0;
        for (double x : v) m += x / double(v.size());
        return m;
      };
      erows.push_back({runs.front().name, format_number(quantile_of(ess, 0.5), 3), format_number(quantile_of(ed, 0.5), 3),
                       format_number(quantile_of(eb, 0.5), 3), format_number(quantile_of(eb, 0.9), 3),
                       format_number(quantile_of(gap, 0.5), 3), format_number(quantile_of(gap, 0.9), 3),
                       format_number(quantile_of(dist, 0.5), 3), pct(mean(pc)), pct(mean(pn))});
    }
    report.heading("Measured terms: E_M^V, G_LR, D_t and the premises");
    report.table({"case", "median ESS", "median E_M^V, delta", "median E_M^V used", "p90 E_M^V used",
                  "median G_LR", "p90 G_LR", "median D_t (Euclidean)", "candidate passed alpha", "F_MC(x*_{t+1}) < alpha"},
                 erows);
  }
  report.paragraph("The lemma as stated has alpha - F_MC(x*_t). Its proof bounds F_MC(x_{t+1}) itself by alpha + 2 E_M^V + "
                   "the growth term + G_LR and then subtracts the real state's estimate F_MC(x_t); that form is in the column "
                   "'as proved'. The two differ by F_MC(x_t) - F_MC(x*_t), so the statement is not implied by the proof where "
                   "F_MC(x*_t) > F_MC(x_t).");
  campaign::write_output(out / "report.md", report.text());
  ProgramSummary sum;
  sum.name = "free_energy_bound";
  sum.report = out / "report.md";
  sum.ok = finite;
  const auto med = [&](std::size_t k) { return format_number(sums[k].median_ratio, 3); };
  const auto held = [&](std::size_t k) { return pct(double(sums[k].held) / double(sums[k].steps)); };
  const auto held_proof = [&](std::size_t k) { return pct(double(sums[k].held_proof) / double(sums[k].steps)); };
  sum.headlines = {"median bound/growth, Manchester-3: CCM Euclidean " + med(0) + ", CCM metric " + med(1) + ", iLQG empirical " +
                       med(2) + ", iLQG sampled " + med(3),
                   "median bound/growth, double integrator: CCM Euclidean " + med(4) + ", CCM metric " + med(5) +
                       ", iLQG empirical " + med(6) + ", iLQG sampled " + med(7),
                   "bound held, statement (same order): " + held(0) + " / " + held(1) + " / " + held(2) + " / " + held(3) + "; " +
                       held(4) + " / " + held(5) + " / " + held(6) + " / " + held(7) + " of " + std::to_string(sums[0].steps) +
                       " steps per case",
                   "bound held, as proved: " + held_proof(0) + " / " + held_proof(1) + " / " + held_proof(2) + " / " +
                       held_proof(3) + "; " + held_proof(4) + " / " + held_proof(5) + " / " + held_proof(6) + " / " + held_proof(7),
                   std::string("back end: ") + backend.name() + (backend.gpu ? ", " + backend.device : std::string()) + " (" +
                       backend.reason + "); " + std::to_string(z.samples) + " samples x " + std::to_string(z.horizon) +
                       " steps; " + std::to_string(fs.seeds) + " seed(s)"};
  return sum;
}

}  // namespace ccmkit::notebooks
