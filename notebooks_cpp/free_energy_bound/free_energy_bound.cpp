#include "free_energy_bound/free_energy_bound.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Cholesky>

#include "ccmkit/rmppi/rmppi.hpp"
#include "ccmkit/systems/systems.hpp"
#include "report.hpp"
#include "rmppi_setups.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed metric files are read from the source tree)"
#endif

namespace ccmkit::notebooks {

namespace {

struct CaseResult {
  std::string name, gamma_source;
  std::vector<double> growth, bound;  // per step
  double fraction_held = 0, median_ratio = 0, mean_ratio = 0, gamma_mean = 0;
  int positive_steps = 0;
  bool finite = true;
};

double median_of(std::vector<double> v) {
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
  const Mat<double, Model::kNU, Model::kNU> L = (noise_ratio * sigma).llt().matrixL();
  double prev_F = 0, prev_bound = 0, gamma_sum = 0;
  for (int k = 0; k <= steps; ++k) {
    const auto rep = ctrl.step(x);
    if (!std::isfinite(rep.free_energy_real) || !std::isfinite(rep.lemma3.rhs) || !rep.u_applied.allFinite()) r.finite = false;
    if (k > 0) {
      r.growth.push_back(rep.free_energy_real - prev_F);
      r.bound.push_back(prev_bound);
    }
    prev_F = rep.free_energy_real;
    prev_bound = rep.lemma3.rhs;
    gamma_sum += rep.lemma3.gamma;
    if (k == steps) break;
    Control n;
    for (int i = 0; i < Model::kNU; ++i) n(i) = g(rng);
    x = model.step(x, clamp_control(model.system, Control(rep.u_applied + L * n)));
    if (!x.allFinite()) {
      r.finite = false;
      break;
    }
  }
  std::vector<double> ratios;
  int held = 0;
  for (std::size_t i = 0; i < r.growth.size(); ++i) {
    held += r.growth[i] <= r.bound[i] ? 1 : 0;
    if (r.growth[i] > 0) ratios.push_back(r.bound[i] / r.growth[i]);
  }
  r.positive_steps = static_cast<int>(ratios.size());
  r.fraction_held = r.growth.empty() ? 0 : double(held) / double(r.growth.size());
  r.median_ratio = median_of(ratios);
  double sum = 0;
  for (double v : ratios) sum += v;
  r.mean_ratio = ratios.empty() ? std::nan("") : sum / double(ratios.size());
  r.gamma_mean = gamma_sum / double(steps + 1);
  return r;
}

template <class Model>
rmppi::Settings<double, Model::kNU> base_settings(const FreeEnergyBoundSettings& fs, double lambda, double sigma2,
                                                  double u_max) {
  auto s = sampler_settings<Model::kNU>(fs.samples, fs.horizon, fs.candidate_samples, lambda, sigma2, u_max, fs.threads);
  s.seed = fs.seed;
  return s;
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
  CsvTable t({"step", "growth", "bound"});
  for (std::size_t i = 0; i < c.growth.size(); ++i) t.add_row({double(i), c.growth[i], c.bound[i]});
  const auto csv = out / (c.name + ".csv");
  t.write(csv);
  if (plot_png(out / (c.name + ".png"),
               {{csv, 1, 2, "measured growth F(x_{t+1}) - F(x_t)", "lines lc rgb 'blue'"},
                {csv, 1, 3, "Lemma 3 bound", "lines lc rgb 'red'"}},
               {c.name + ": free-energy growth and the Lemma 3 bound", "step", "free energy", false}))
    report.image(c.name, c.name + ".png");
}

}  // namespace

ProgramSummary run_free_energy_bound(const FreeEnergyBoundSettings& fs, const std::filesystem::path& out) {
  check(fs);
  std::filesystem::create_directories(out);
  MarkdownReport report("Free-energy growth of RMPPI against the Lemma 3 bound: CCM vs iLQG");
  std::vector<CaseResult> cases;

  // ---------------- Manchester-3: regulation to the origin, dt = 0.05 s (RK4).
  {
    using Sys = Manchester3<double>;
    using Model = rmppi::ControlAffineModel<Sys, RungeKutta4>;
    using Cost = rmppi::QuadraticTrackingCost<double, 3>;
    using Ccm = ccm::CcmFeedback<Sys, 8>;
    Model model;
    model.dt = 0.05;
    Cost cost;
    cost.Q = Mat<double, 3, 3>::Identity();
    cost.Qf = Mat<double, 3, 3>::Identity();
    const auto metric = load_metric<Sys, 8>(metric_path(CCMKIT_SOURCE_DIR, fs.manchester_metric, "manchester3.json"));
    const Ccm ccm_fb = unsaturated_ccm_feedback<Sys, 8>(metric);  // the controllers clamp the total control
    // L_q = L_phi: |grad q| = |Q e| <= sqrt(3) * 10 on the certified box |x_i| <= 10 (Q = I).
    const double box = std::min(-metric.region_lower.minCoeff(), metric.region_upper.minCoeff());
    auto s = base_settings<Model>(fs, 10.0, 1.0, 20.0);
    s.alpha = 200.0;
    s.lemma3.lipschitz_running = std::sqrt(3.0) * box;
    s.lemma3.lipschitz_terminal = s.lemma3.lipschitz_running;
    const Model::State x0(2.0, -1.5, 1.5);
    {
      auto sc = s;
      const auto ci = set_ccm_lemma3(sc, metric, model.dt);
      rmppi::Rmppi<Model, Cost, rmppi::FixedFeedback<Ccm>> ctrl(model, cost, sc, rmppi::FixedFeedback<Ccm>{ccm_fb});
      cases.push_back(run_case("manchester3_ccm", ctrl, model, x0, s.sigma, fs.noise_ratio_manchester, fs.steps, fs.seed));
      cases.back().gamma_source = "exp(-lambda dt) = " + format_number(ci.gamma, 5) + " with c = sqrt(cond) = " +
                                  format_number(ci.tracking_constant, 3) + " (certified metric)";
    }
    {
      auto si = s;
      si.lemma3.gamma = 0;  // estimated every step from the AIS rollouts (no guarantee)
      rmppi::Rmppi<Model, Cost, rmppi::IlqgTrackingFeedback<Model>> ctrl(model, cost, si, manchester3_ilqg(model));
      cases.push_back(run_case("manchester3_ilqg", ctrl, model, x0, s.sigma, fs.noise_ratio_manchester, fs.steps, fs.seed));
      cases.back().gamma_source = "empirical, from the AIS rollouts each step (no guarantee)";
    }
    std::cerr << "[free_energy_bound] Manchester-3 done\n";
  }
  // ---------------- Double integrator: the circle task with the robust (Lipschitz) cost, dt = 0.02 s.
  {
    using Sys = DoubleIntegrator<double>;
    using Model = rmppi::ControlAffineModel<Sys, ForwardEuler>;
    using Cost = rmppi::CircleCost<double>;
    using Ccm = ccm::CcmFeedback<Sys, 1>;
    Model model;
    model.dt = 0.02;
    Cost cost;
    cost.robust = true;
    const auto metric =
        load_metric<Sys, 1>(metric_path(CCMKIT_SOURCE_DIR, fs.double_integrator_metric, "double_integrator.json"));
    const Ccm ccm_fb = unsaturated_ccm_feedback<Sys, 1>(metric);
    auto s = base_settings<Model>(fs, 5.0, 0.5, 5.0);
    s.alpha = 2000.0;
    s.lemma3.lipschitz_running = cost.robust_lipschitz_bound(6.0, 1.0);
    s.lemma3.lipschitz_terminal = cost.terminal_weight * s.lemma3.lipschitz_running;
    const Model::State x0(2.0, 0.0, 0.0, 2.0);
    const std::vector<Model::Control> U0 = circle_initial_sequence(fs.horizon, model.dt);
    {
      auto sc = s;
      const auto ci = set_ccm_lemma3(sc, metric, model.dt);
      rmppi::Rmppi<Model, Cost, rmppi::FixedFeedback<Ccm>> ctrl(model, cost, sc, rmppi::FixedFeedback<Ccm>{ccm_fb});
      ctrl.set_control_sequence(U0);
      cases.push_back(run_case("double_integrator_ccm", ctrl, model, x0, s.sigma, fs.noise_ratio_double_integrator, fs.steps,
                               fs.seed));
      cases.back().gamma_source = "exp(-lambda dt) = " + format_number(ci.gamma, 5) + " with c = sqrt(cond) = " +
                                  format_number(ci.tracking_constant, 3) + " (committed constant metric, lambda " +
                                  format_number(double(metric.lambda), 3) + ")";
    }
    {
      auto si = s;
      si.lemma3.gamma = 0;
      rmppi::Rmppi<Model, Cost, rmppi::IlqgTrackingFeedback<Model>> ctrl(model, cost, si, double_integrator_ilqg(model));
      ctrl.set_control_sequence(U0);
      cases.push_back(run_case("double_integrator_ilqg", ctrl, model, x0, s.sigma, fs.noise_ratio_double_integrator, fs.steps,
                               fs.seed));
      cases.back().gamma_source = "empirical, from the AIS rollouts each step (no guarantee)";
    }
    std::cerr << "[free_energy_bound] double integrator done\n";
  }

  report.paragraph("RMPPI (" + std::to_string(fs.samples) + " rollouts x " + std::to_string(fs.horizon) + " steps, 9 candidates x " +
                   std::to_string(fs.candidate_samples) + " samples, " + std::to_string(fs.steps) +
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
  CsvTable summary({"case", "fraction_held", "median_ratio", "mean_ratio", "positive_steps", "gamma_mean"});
  bool finite = true;
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto& c = cases[i];
    finite = finite && c.finite;
    write_case(c, out, report);
    summary.add_row({double(i), c.fraction_held, c.median_ratio, c.mean_ratio, double(c.positive_steps), c.gamma_mean});
    rows.push_back({c.name, format_number(100 * c.fraction_held, 3) + "%", format_number(c.median_ratio, 3),
                    format_number(c.mean_ratio, 3), std::to_string(c.positive_steps), format_number(c.gamma_mean, 5),
                    c.gamma_source});
  }
  summary.write(out / "summary.csv");
  report.heading("Summary");
  report.table({"case", "steps where growth <= bound", "median bound / growth (growth > 0)", "mean bound / growth",
                "steps with growth > 0", "mean gamma used", "how gamma was obtained"},
               rows);
  report.paragraph("A tighter bound has a smaller ratio bound / growth. The paper reports that the CCM bounds are much "
                   "tighter than the iLQG bounds; compare the median ratios of the CCM and iLQG rows of each system. With "
                   "this program's conventions the bound's growth term scales with c (L_phi gamma^T + L_q sum gamma^t), so a "
                   "large sqrt(cond) can make the CCM bound looser even though its gamma is certified.");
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
                       "% / " + format_number(100 * cases[3].fraction_held, 3) + "% of steps"};
  return sum;
}

}  // namespace ccmkit::notebooks
