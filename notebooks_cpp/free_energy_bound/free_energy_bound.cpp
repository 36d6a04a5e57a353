#include "free_energy_bound/free_energy_bound.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>
#include <stdexcept>
#include <vector>

#include "ccmkit/rmppi/rmppi.hpp"
#include "ccmkit/systems/systems.hpp"
#include "backend.hpp"
#include "free_energy_bound/bound_loop.hpp"
#include "report.hpp"
#include "rmppi_setups.hpp"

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
CaseResult run_on(const Backend& backend, const System& sys, bool use_ccm, int steps, std::uint64_t seed) {
#if defined(CCMKIT_NOTEBOOK_CUDA)
  if (backend.gpu) return bound::run_case_gpu(sys, use_ccm, steps, seed);
#endif
  if (backend.gpu) throw std::logic_error("free_energy_bound: GPU back end chosen in a build without it");
  return run_case_cpu(sys, use_ccm, steps, seed);
}

void check(const FreeEnergyBoundSettings& s) {
  const auto bad = [](const std::string& name, double v, const char* expected) {
    throw std::invalid_argument("free_energy_bound: " + name + " = " + format_number(v) + "; expected " + expected);
  };
  if (s.steps < 2) bad("steps", s.steps, ">= 2");
  if (!(s.noise_ratio_manchester >= 0)) bad("noise_ratio_manchester", s.noise_ratio_manchester, ">= 0");
  if (!(s.noise_ratio_double_integrator >= 0)) bad("noise_ratio_double_integrator", s.noise_ratio_double_integrator, ">= 0");
}

void write_case(const CaseResult& c, const std::filesystem::path& out, MarkdownReport& report) {
  CsvTable t({"step", "growth", "bound", "bound_proof"});
  for (std::size_t i = 0; i < c.growth.size(); ++i) t.add_row({double(i), c.growth[i], c.bound[i], c.bound_proof[i]});
  const auto csv = out / (c.name + ".csv");
  t.write(csv);
  if (plot_png(out / (c.name + ".png"),
               {{csv, 1, 2, "measured growth F(x_{t+1}) - F(x_t)", "lines lc rgb 'blue'"},
                {csv, 1, 3, "Lemma 3 bound as stated (alpha - F(x*_t))", "lines lc rgb 'red'"},
                {csv, 1, 4, "as proved (alpha - F(x_t))", "lines dt 2 lc rgb 'dark-green'"}},
               {c.name + ": free-energy growth and the Lemma 3 bound", "step", "free energy", false}))
    report.image(c.name, c.name + ".png");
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
  check(fs);
  const Backend backend = choose_backend("free_energy_bound", fs.backend, probe_gpu_backend());
  const FreeEnergyBoundSizes z = free_energy_bound_sizes(fs, backend.gpu);
  const std::string backend_note =
      backend.gpu ? "GPU, " + backend.device +
                        " (rmppi::cuda::GpuRmppi in float; CCM through GpuFixedFeedback, iLQG gains recomputed on the device)"
                  : "CPU (rmppi::Rmppi in double, " + std::to_string(fs.threads) + " thread(s))";
  std::cout << "ccmkit_free_energy_bound: back end " << backend_note << "; chosen by " << backend.reason << "\n"
            << "ccmkit_free_energy_bound: " << z.samples << " samples x " << z.horizon << " steps, RMPPI 9 x "
            << z.candidate_samples << ", " << fs.steps << " closed-loop steps per case\n";
  std::filesystem::create_directories(out);
  MarkdownReport report("Free-energy growth of RMPPI against the Lemma 3 bound: CCM vs iLQG");
  std::vector<CaseResult> cases;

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
    // L_q = L_phi: |grad q| = |Q e| <= sqrt(3) * 10 on the certified box |x_i| <= 10 (Q = I).
    const double box = std::min(-metric.region_lower.minCoeff(), metric.region_upper.minCoeff());
    auto s = base_settings<Model>(fs, z, 10.0, 1.0, 20.0);
    s.alpha = 200.0;
    s.lemma3.lipschitz_running = std::sqrt(3.0) * box;
    s.lemma3.lipschitz_terminal = s.lemma3.lipschitz_running;
    auto sc = s;
    const auto ci = set_ccm_lemma3(sc, metric, model.dt);
    auto si = s;
    si.lemma3.gamma = 0;  // estimated every step from the AIS rollouts (no guarantee)
    const Manchester3System m3{"manchester3",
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
                               fs.noise_ratio_manchester};
    cases.push_back(run_on(backend, m3, true, fs.steps, fs.seed));
    cases.back().gamma_source = "exp(-lambda dt) = " + format_number(ci.gamma, 5) + " with c = sqrt(cond) = " +
                                format_number(ci.tracking_constant, 3) + " (certified metric)";
    cases.push_back(run_on(backend, m3, false, fs.steps, fs.seed));
    cases.back().gamma_source = "empirical, from the AIS rollouts each step (no guarantee)";
    std::cerr << "[free_energy_bound] Manchester-3 done\n";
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
    s.lemma3.lipschitz_running = cost.robust_lipschitz_bound(6.0, 1.0);
    s.lemma3.lipschitz_terminal = cost.terminal_weight * s.lemma3.lipschitz_running;
    auto sc = s;
    const auto ci = set_ccm_lemma3(sc, metric, model.dt);
    auto si = s;
    si.lemma3.gamma = 0;
    const DoubleIntegratorSystem di{"double_integrator",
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
                                    fs.noise_ratio_double_integrator};
    cases.push_back(run_on(backend, di, true, fs.steps, fs.seed));
    cases.back().gamma_source = "exp(-lambda dt) = " + format_number(ci.gamma, 5) + " with c = sqrt(cond) = " +
                                format_number(ci.tracking_constant, 3) + " (committed constant metric, lambda " +
                                format_number(double(metric.lambda), 3) + ")";
    cases.push_back(run_on(backend, di, false, fs.steps, fs.seed));
    cases.back().gamma_source = "empirical, from the AIS rollouts each step (no guarantee)";
    std::cerr << "[free_energy_bound] double integrator done\n";
  }

  report.paragraph("Back end: " + backend_note + "; chosen by " + backend.reason +
                   ". The plant and its noise are simulated in double on the host.");
  report.paragraph("RMPPI (" + std::to_string(z.samples) + " rollouts x " + std::to_string(z.horizon) + " steps, 9 candidates x " +
                   std::to_string(z.candidate_samples) + " samples, " + std::to_string(fs.steps) +
                   " closed-loop steps) with CCM and with iLQG tracking feedback. The plant's control noise has " +
                   format_number(fs.noise_ratio_manchester, 3) + " (Manchester-3) and " +
                   format_number(fs.noise_ratio_double_integrator, 3) +
                   " (double integrator) times the variance RMPPI assumes. Blue: measured growth F_MC(x_{t+1}) - F_MC(x_t) "
                   "of the real system's free energy; red: the right-hand side of Lemma 3 at step t, (alpha - F_MC(x*_t)) + "
                   "2 E_M^V + c (L_phi gamma^T + L_q (1 - gamma^T)/(1 - gamma)) D_F, with E_M^V = 3 standard errors of the "
                   "estimates, L_q = L_phi analytic (Manchester-3: |Q e| on the certified box; double integrator: the robust "
                   "circle cost's bound) and c the tracking constant (sqrt(w_upper/w_lower) for CCM in the Euclidean norm, 1 "
                   "for iLQG). Manchester-3 regulates from (2, -1.5, 1.5) to the origin (dt 0.05 s, RK4, alpha 200); the double "
                   "integrator runs the circle task with the robust cost (dt 0.02 s, alpha 2000).");
  std::vector<std::vector<std::string>> rows;
  CsvTable summary({"case", "fraction_held", "median_ratio", "mean_ratio", "positive_steps", "gamma_mean",
                    "fraction_held_proof", "median_ratio_proof"});
  bool finite = true;
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto& c = cases[i];
    finite = finite && c.finite;
    write_case(c, out, report);
    summary.add_row({double(i), c.fraction_held, c.median_ratio, c.mean_ratio, double(c.positive_steps), c.gamma_mean,
                     c.fraction_held_proof, c.median_ratio_proof});
    rows.push_back({c.name, format_number(100 * c.fraction_held, 3) + "%", format_number(c.median_ratio, 3),
                    format_number(c.mean_ratio, 3), std::to_string(c.positive_steps), format_number(c.gamma_mean, 5),
                    c.gamma_source, format_number(100 * c.fraction_held_proof, 3) + "%",
                    format_number(c.median_ratio_proof, 3)});
  }
  summary.write(out / "summary.csv");
  report.heading("Summary");
  report.table({"case", "steps where growth <= bound", "median bound / growth (growth > 0)", "mean bound / growth",
                "steps with growth > 0", "mean gamma used", "how gamma was obtained",
                "held, as proved (alpha - F(x_t))", "median ratio, as proved"},
               rows);
  report.paragraph("A tighter bound has a smaller ratio bound / growth. The paper reports that the CCM bounds are much "
                   "tighter than the iLQG bounds; compare the median ratios of the CCM and iLQG rows of each system. With "
                   "this program's conventions the bound's growth term scales with c (L_phi gamma^T + L_q sum gamma^t), so a "
                   "large sqrt(cond) can make the CCM bound looser even though its gamma is certified.");
  report.paragraph("The lemma as stated has alpha - F_MC(x*_t). Its proof bounds F_MC(x_{t+1}) itself by alpha + 2 E_M^V + "
                   "the growth term and then subtracts the real state's estimate F_MC(x_t); that form is in the last two "
                   "columns (green dashed line in the plots). The two differ by F_MC(x_t) - F_MC(x*_t): where a disturbance "
                   "has put the real state's free energy far above the nominal's, the proved form demands that it fall at "
                   "once and fails where it does not; the stated form does not follow from the proof where F_MC(x*_t) > "
                   "F_MC(x_t).");
  report.write(out / "report.md");
  ProgramSummary sum;
  sum.name = "free_energy_bound";
  sum.report = out / "report.md";
  sum.ok = finite;
  sum.headlines = {"median bound/growth: Manchester-3 CCM " + format_number(cases[0].median_ratio, 3) + " vs iLQG " +
                       format_number(cases[1].median_ratio, 3) + "; double integrator CCM " + format_number(cases[2].median_ratio, 3) +
                       " vs iLQG " + format_number(cases[3].median_ratio, 3),
                   "bound held on " + format_number(100 * cases[0].fraction_held, 3) + "% / " +
                       format_number(100 * cases[1].fraction_held, 3) + "% / " + format_number(100 * cases[2].fraction_held, 3) +
                       "% / " + format_number(100 * cases[3].fraction_held, 3) + "% of steps",
                   std::string("back end: ") + backend.name() + (backend.gpu ? ", " + backend.device : std::string()) + " (" +
                       backend.reason + "); " + std::to_string(z.samples) + " samples x " + std::to_string(z.horizon) +
                       " steps"};
  return sum;
}

}  // namespace ccmkit::notebooks
