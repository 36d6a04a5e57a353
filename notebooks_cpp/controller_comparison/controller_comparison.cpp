#include "controller_comparison/controller_comparison.hpp"

#include <array>
#include <chrono>
#include <cmath>
#include <iostream>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Cholesky>

#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/rmppi/rmppi.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "report.hpp"

namespace ccmkit::notebooks {

namespace {

using Model = rmppi::ControlAffineModel<DoubleIntegrator<double>, ForwardEuler>;
using State = Model::State;
using Control = Model::Control;
using Cost = rmppi::CircleCost<double>;
using Ilqg = rmppi::IlqgTrackingFeedback<Model>;

enum class Kind { kMppi, kTube, kRmppi };
constexpr std::array<Kind, 3> kKinds{Kind::kMppi, Kind::kTube, Kind::kRmppi};
const char* name_of(Kind k) { return k == Kind::kMppi ? "MPPI" : (k == Kind::kTube ? "Tube-MPPI" : "RMPPI"); }

struct RunResult {
  bool failed = false;         // left the annulus at least once
  int crashed_steps = 0;
  double mean_speed = 0;       // tangential [m/s]
  int spikes = 0;              // steps with F_MC(x) > alpha (the real system's free energy above the threshold)
  std::vector<double> free_energy;  // per step, real state
  std::array<int, 16> candidates{};  // RMPPI histogram
  bool finite = true;
};

rmppi::Settings<double, 2> controller_settings(const ControllerComparisonSettings& cs, const Cost& cost) {
  rmppi::Settings<double, 2> s;
  s.samples = cs.samples;
  s.horizon = cs.horizon;
  s.candidates = 9;
  s.candidate_samples = cs.candidate_samples;
  s.lambda = 5.0;
  s.sigma = 0.5 * Mat<double, 2, 2>::Identity();
  s.beta = 0.1;
  s.alpha = 2000.0;  // above the steady-state free energy of this task (about 300-1500 with these weights)
  s.control_lower = Control::Constant(-5);
  s.control_upper = Control::Constant(5);
  s.threads = cs.threads;
  s.lemma3.lipschitz_running = cost.robust_lipschitz_bound(6.0, 1.0);
  s.lemma3.lipschitz_terminal = cost.terminal_weight * s.lemma3.lipschitz_running;
  return s;
}

Ilqg ilqg_feedback(const Model& model) {
  Ilqg fb;
  fb.model = model;
  fb.Q = Vec<double, 4>(20.0, 20.0, 2.0, 2.0).asDiagonal();
  fb.R = 0.2 * Mat<double, 2, 2>::Identity();
  fb.Qf = fb.Q;
  return fb;
}

template <class Controller>
RunResult run_one(Controller& ctrl, const Model& model, const Cost& cost, const rmppi::Settings<double, 2>& s,
                  int steps, double noise_ratio, double kick_std, int kick_period, std::uint64_t seed) {
  RunResult r;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const Eigen::Matrix2d L_true = (noise_ratio * s.sigma).llt().matrixL();
  State x(2.0, 0.0, 0.0, 2.0);
  // Initial sequence: the centripetal acceleration of the reference circle (omega = v / r = 1 rad/s),
  // so that the runs start on the task rather than recovering from U = 0.
  std::vector<Control> U0(static_cast<std::size_t>(s.horizon));
  for (int t = 0; t < s.horizon; ++t) {
    const double th = t * model.dt;
    U0[static_cast<std::size_t>(t)] = -2.0 * Control(std::cos(th), std::sin(th));
  }
  ctrl.set_control_sequence(U0);
  double speed = 0;
  for (int k = 0; k < steps; ++k) {
    const auto rep = ctrl.step(x);
    if (!rep.u_applied.allFinite() || !std::isfinite(rep.free_energy_real)) r.finite = false;
    r.free_energy.push_back(rep.free_energy_real);
    if (rep.free_energy_real > s.alpha) ++r.spikes;
    if (rep.candidate >= 0 && rep.candidate < 16) ++r.candidates[static_cast<std::size_t>(rep.candidate)];
    const Control eps_true = L_true * Control(g(rng), g(rng));
    x = model.step(x, clamp_control(model.system, Control(rep.u_applied + eps_true)));
    if (kick_period > 0 && k % kick_period == kick_period / 2) x.tail<2>() += kick_std * Control(g(rng), g(rng));
    if (!x.allFinite()) {
      r.finite = false;
      break;
    }
    if (cost.crashed(x)) {
      ++r.crashed_steps;
      r.failed = true;
    }
    speed += cost.tangential_speed(x);
  }
  r.mean_speed = speed / steps;
  return r;
}

RunResult run_controller(Kind kind, const Model& model, const Cost& cost, const rmppi::Settings<double, 2>& s,
                         const ControllerComparisonSettings& cs, double noise_ratio, double kick_std, std::uint64_t seed) {
  if (kind == Kind::kMppi) {
    rmppi::Mppi<Model, Cost> c(model, cost, s);
    return run_one(c, model, cost, s, cs.steps, noise_ratio, kick_std, cs.kick_period, seed);
  }
  if (kind == Kind::kTube) {
    rmppi::TubeMppi<Model, Cost, Ilqg> c(model, cost, s, ilqg_feedback(model));
    return run_one(c, model, cost, s, cs.steps, noise_ratio, kick_std, cs.kick_period, seed);
  }
  rmppi::Rmppi<Model, Cost, Ilqg> c(model, cost, s, ilqg_feedback(model));
  return run_one(c, model, cost, s, cs.steps, noise_ratio, kick_std, cs.kick_period, seed);
}

void check(const ControllerComparisonSettings& s) {
  const auto bad = [](const std::string& name, double v, const char* expected) {
    throw std::invalid_argument("controller_comparison: " + name + " = " + format_number(v) + "; expected " + expected);
  };
  if (s.seeds < 1) bad("seeds", s.seeds, ">= 1");
  if (s.steps < 1) bad("steps", s.steps, ">= 1");
  if (!(s.noise_ratio >= 0)) bad("noise_ratio", s.noise_ratio, ">= 0");
  if (!(s.harder_noise_ratio >= 0)) bad("harder_noise_ratio", s.harder_noise_ratio, ">= 0");
  if (!(s.kick_std >= 0)) bad("kick_std", s.kick_std, ">= 0");
  if (s.kick_period < 0) bad("kick_period", s.kick_period, ">= 0");
  // samples, horizon, candidate_samples and threads are validated by rmppi::validate().
}

}  // namespace

ProgramSummary run_controller_comparison(const ControllerComparisonSettings& cs, const std::filesystem::path& out) {
  check(cs);
  std::filesystem::create_directories(out);
  Model model;
  model.dt = 0.02;
  struct Setting {
    std::string name;
    bool robust;
    double noise_ratio, kick_std;
  };
  const std::vector<Setting> settings{{"standard", false, cs.noise_ratio, cs.kick_std},
                                      {"robust", true, cs.noise_ratio, cs.kick_std},
                                      {"robust_harder", true, cs.harder_noise_ratio, cs.harder_kick_std}};
  MarkdownReport report("MPPI vs Tube-MPPI vs RMPPI on the double-integrator circle task");
  std::vector<std::vector<std::string>> rows;
  CsvTable summary({"setting", "controller", "failures", "seeds", "crashed_steps_mean", "mean_speed", "spikes_mean"});
  CsvTable histogram({"candidate", "standard", "robust", "robust_harder"});
  std::array<std::array<long, 16>, 3> hist{};
  std::vector<CsvTable> traces;
  int rmppi_failures_robust = -1, mppi_failures_robust = -1;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::size_t si = 0; si < settings.size(); ++si) {
    const Setting& st = settings[si];
    Cost cost;
    cost.robust = st.robust;
    const auto s0 = controller_settings(cs, cost);
    CsvTable trace({"t", "MPPI", "Tube-MPPI", "RMPPI"});
    std::array<std::vector<double>, 3> first_trace;
    for (std::size_t ki = 0; ki < kKinds.size(); ++ki) {
      const Kind kind = kKinds[ki];
      int failures = 0;
      double crashed = 0, speed = 0, spikes = 0;
      bool finite = true;
      for (int seed = 0; seed < cs.seeds; ++seed) {
        auto s = s0;
        s.seed = cs.seed * 7919ull + std::uint64_t(seed);
        const auto r = run_controller(kind, model, cost, s, cs, st.noise_ratio, st.kick_std, cs.seed * 104729ull + std::uint64_t(seed));
        failures += r.failed ? 1 : 0;
        crashed += r.crashed_steps;
        speed += r.mean_speed;
        spikes += r.spikes;
        finite = finite && r.finite;
        if (seed == 0) first_trace[ki] = r.free_energy;
        for (std::size_t c = 0; c < 16; ++c) hist[si][c] += r.candidates[c];
      }
      const double n = cs.seeds;
      summary.add_row({double(si), double(ki), double(failures), n, crashed / n, speed / n, spikes / n});
      rows.push_back({st.name + " (noise x" + format_number(st.noise_ratio, 3) + ", kicks " + format_number(st.kick_std, 2) +
                          " m/s)",
                      name_of(kind), std::to_string(failures) + " / " + std::to_string(cs.seeds), format_number(crashed / n, 3),
                      format_number(speed / n, 3), format_number(spikes / n, 3), finite ? "yes" : "NO"});
      if (st.name == "robust" && kind == Kind::kRmppi) rmppi_failures_robust = failures;
      if (st.name == "robust" && kind == Kind::kMppi) mppi_failures_robust = failures;
      std::cerr << "[controller_comparison] " << st.name << " / " << name_of(kind) << ": " << failures << " of " << cs.seeds
                << " runs left the annulus ("
                << format_number(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 3) << " s)\n";
    }
    for (int k = 0; k < cs.steps; ++k) {
      std::vector<double> row{k * model.dt};
      for (const auto& tr : first_trace) row.push_back(static_cast<std::size_t>(k) < tr.size() ? tr[static_cast<std::size_t>(k)] : 0.0);
      trace.add_row(row);
    }
    const auto csv = out / ("free_energy_" + st.name + ".csv");
    trace.write(csv);
    if (plot_png(out / ("free_energy_" + st.name + ".png"),
                 {{csv, 1, 2, "MPPI", "lines"}, {csv, 1, 3, "Tube-MPPI", "lines"}, {csv, 1, 4, "RMPPI", "lines"}},
                 {"Free energy F_MC of the real state, " + st.name + " (seed 0)", "t [s]", "F_MC", true}))
      report.image("free energy " + st.name, "free_energy_" + st.name + ".png");
  }
  for (int c = 0; c < 9; ++c)
    histogram.add_row({double(c), double(hist[0][std::size_t(c)]), double(hist[1][std::size_t(c)]), double(hist[2][std::size_t(c)])});
  summary.write(out / "summary.csv");
  histogram.write(out / "candidates.csv");
  const bool hist_ok = plot_png(out / "candidates.png",
                                {{out / "candidates.csv", 1, 2, "standard", "linespoints"},
                                 {out / "candidates.csv", 1, 3, "robust", "linespoints"},
                                 {out / "candidates.csv", 1, 4, "robust, harder", "linespoints"}},
                                {"RMPPI: chosen nominal candidate (0 = x*_{t-1}, 4 = propagated x*_t, 8 = x_t)", "candidate",
                                 "count over all steps and seeds", false});
  report.paragraph("Double integrator (Euler, dt = 0.02 s) tracking a circle of radius 2 m counter-clockwise at 2 m/s; a "
                   "run fails when it leaves the annulus [1.675, 2.325] m at any step. Each controller: " +
                   std::to_string(cs.samples) + " rollouts x " + std::to_string(cs.horizon) +
                   " steps, lambda = 5, Sigma = 0.5 I, beta = 0.1, alpha = 2000 (above the steady-state free energy), initial sequence the circle's centripetal acceleration, |u_i| <= 5; RMPPI with 9 candidates x " +
                   std::to_string(cs.candidate_samples) + " samples. Tube-MPPI and RMPPI use iLQG gains (Q = diag(20, 20, "
                   "2, 2), R = 0.2 I) recomputed along the nominal every step. The plant adds control noise whose variance is "
                   "the stated multiple of Sigma and velocity kicks every " + std::to_string(cs.kick_period) + " steps. " +
                   std::to_string(cs.seeds) + " seeds x " + std::to_string(cs.steps) + " steps per cell.");
  report.heading("Summary");
  report.table({"setting", "controller", "runs that left the annulus", "crashed steps per run", "mean speed [m/s]",
                "steps with F_MC > alpha per run", "all finite"},
               rows);
  if (hist_ok) report.image("candidate histogram", "candidates.png");
  report.paragraph("Not yet in this program: the Manchester-3 regulation comparison and the CCM feedback variant "
                   "(issue 6 item 3 asks for both).");
  report.write(out / "report.md");
  ProgramSummary sum;
  sum.name = "controller_comparison";
  sum.report = out / "report.md";
  sum.ok = true;
  sum.headlines = {"circle task, robust cost: " + std::to_string(mppi_failures_robust) + " MPPI vs " +
                   std::to_string(rmppi_failures_robust) + " RMPPI failures out of " + std::to_string(cs.seeds) + " runs"};
  return sum;
}

}  // namespace ccmkit::notebooks
