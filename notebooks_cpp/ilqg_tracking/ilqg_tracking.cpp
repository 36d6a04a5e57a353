#include "ilqg_tracking/ilqg_tracking.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <iostream>
#include <random>
#include <stdexcept>

#include "ccmkit/ilqg/ilqg.hpp"
#include "ccmkit/systems/systems.hpp"
#include "report.hpp"

namespace ccmkit::notebooks {

namespace {
using Model = DiscretizedSystem<Pvtol<double>, RungeKutta4>;
using State = Model::State;
using Control = Model::Control;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void check(const IlqgTrackingSettings& s) {
  const auto bad = [](const std::string& name, double v, const char* expected) {
    throw std::invalid_argument("ilqg_tracking: " + name + " = " + format_number(v) + "; expected " + expected);
  };
  if (!(s.dt > 0 && s.dt <= 0.1)) bad("dt", s.dt, "in (0, 0.1] s");
  if (s.horizon < 2) bad("horizon", s.horizon, ">= 2");
  if (s.trials < 1) bad("trials", s.trials, ">= 1");
  if (!(s.initial_offset >= 0)) bad("initial_offset", s.initial_offset, ">= 0");
  if (!(s.disturbance_std >= 0)) bad("disturbance_std", s.disturbance_std, ">= 0");
}

// The experiment's constants (defined once; the run builds from them and the report prints them).
struct Constants {
  std::array<double, 6> start{2.0, -1.0, 0.3, 0.5, -0.3, 0.0};  // nominal's start (px, pz, phi, vx, vz, omega); goal: hover at 0
  double nominal_q = 1, nominal_r = 0.1, nominal_qf = 100;       // nominal's cost: Q = q I, R = r I, Qf = qf I
  int nominal_iterations = 200;
  double gains_q = 10, gains_r = 1, gains_qf = 10;  // tracking gains: time-varying LQR, Q = q I, R = r I, Qf = qf I
};
constexpr Constants kConstants{};

struct Nominal {
  ilqg::IlqgResult<Model> result;
  double solve_ms = 0;
};

Nominal plan_nominal(const Model& model, const IlqgTrackingSettings& s) {
  const Control hover = model.system.hover_control();
  const State x_start = Eigen::Map<const State>(kConstants.start.data());
  const ilqg::QuadraticTrackingCost<double, 6, 2> cost(Mat<double, 6, 6>::Identity() * kConstants.nominal_q,
                                                       Mat<double, 2, 2>::Identity() * kConstants.nominal_r,
                                                       Mat<double, 6, 6>::Identity() * kConstants.nominal_qf, {State::Zero()},
                                                       {hover});
  ilqg::IlqgSolver solver(model, cost, s.horizon, model.control_lower(), model.control_upper());
  std::vector<Control> us(static_cast<std::size_t>(s.horizon), hover);
  std::vector<State> xs;
  solver.rollout(x_start, us, xs);
  const auto t0 = std::chrono::steady_clock::now();
  Nominal n{solver.solve(xs, us, kConstants.nominal_iterations), 0};
  n.solve_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::cerr << "[ilqg_tracking] iLQG: " << n.result.iterations << " iterations, " << ilqg::to_string(n.result.stop_reason)
            << ", cost " << n.result.cost_history.front() << " -> " << n.result.cost << " (" << n.solve_ms << " ms)\n";
  return n;
}

// The disturbed closed loops and open loops from random offsets (the same noise for both): the
// errors per step and trial, the final errors, the saturated closed-loop steps.
struct Trials {
  std::vector<std::vector<double>> closed_err, open_err;  // [step][trial]
  std::vector<double> final_closed, final_open;
  int saturated_steps = 0;
};

Trials run_trials(const Model& model, const ilqg::IlqgResult<Model>& nominal, const IlqgTrackingSettings& s) {
  const auto gains = ilqg::compute_tracking_gains(model, nominal.xs, nominal.us, Mat<double, 6, 6>::Identity() * kConstants.gains_q,
                                                  Mat<double, 2, 2>::Identity() * kConstants.gains_r,
                                                  Mat<double, 6, 6>::Identity() * kConstants.gains_qf);
  const auto feedback = gains.feedback();
  std::mt19937_64 rng(s.seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::normal_distribution<double> N(0.0, 1.0);
  Trials r;
  r.closed_err.resize(static_cast<std::size_t>(s.horizon) + 1);
  r.open_err.resize(r.closed_err.size());
  for (int trial = 0; trial < s.trials; ++trial) {
    State offset;
    for (int i = 0; i < 6; ++i) offset(i) = s.initial_offset * U(rng);
    State x = nominal.xs[0] + offset, xo = x;
    for (int t = 0; t <= s.horizon; ++t) {
      const auto k = static_cast<std::size_t>(t);
      r.closed_err[k].push_back((x - nominal.xs[k]).norm());
      r.open_err[k].push_back((xo - nominal.xs[k]).norm());
      if (t == s.horizon) break;
      State w = State::Zero();
      for (int i = 3; i < 6; ++i) w(i) = s.disturbance_std * std::sqrt(s.dt) * N(rng);
      const Control u_fb = nominal.us[k] + feedback(t, x, nominal.xs[k], nominal.us[k]);
      const Control u = clamp_control(model.system, u_fb);
      r.saturated_steps += (u - u_fb).norm() > 0 ? 1 : 0;
      x = model.step(x, u) + w;
      xo = model.step(xo, nominal.us[k]) + w;
    }
    r.final_closed.push_back(r.closed_err.back().back());
    r.final_open.push_back(r.open_err.back().back());
  }
  return r;
}

// tracking_error.csv, ilqg_cost.csv, nominal.csv and the two plots; returns whether both plots rendered.
bool write_tables(const ilqg::IlqgResult<Model>& nominal, const Trials& r, const IlqgTrackingSettings& s,
                  const std::filesystem::path& out_dir, MarkdownReport& report) {
  CsvTable error_table({"t", "closed_median", "closed_p90", "open_median", "open_p90"});
  for (int t = 0; t <= s.horizon; ++t) {
    auto c = r.closed_err[static_cast<std::size_t>(t)], o = r.open_err[static_cast<std::size_t>(t)];
    std::sort(c.begin(), c.end());
    std::sort(o.begin(), o.end());
    const auto p90 = [](const std::vector<double>& v) { return v[std::min(v.size() - 1, std::size_t(0.9 * double(v.size())))]; };
    error_table.add_row({t * s.dt, median(c), p90(c), median(o), p90(o)});
  }
  CsvTable cost_table({"iteration", "cost"});
  for (std::size_t i = 0; i < nominal.cost_history.size(); ++i) cost_table.add_row({double(i), nominal.cost_history[i]});
  CsvTable traj({"t", "px", "pz", "phi", "u1", "u2"});
  for (int t = 0; t <= s.horizon; ++t) {
    const auto& x = nominal.xs[static_cast<std::size_t>(t)];
    const auto& u = nominal.us[static_cast<std::size_t>(std::min(t, s.horizon - 1))];
    traj.add_row({t * s.dt, x(0), x(1), x(2), u(0), u(1)});
  }
  error_table.write(out_dir / "tracking_error.csv");
  cost_table.write(out_dir / "ilqg_cost.csv");
  traj.write(out_dir / "nominal.csv");
  const bool plot1 = plot_png(out_dir / "tracking_error.png",
                              {{out_dir / "tracking_error.csv", 1, 2, "closed loop (iLQG gains), median", "lines lw 2"},
                               {out_dir / "tracking_error.csv", 1, 3, "closed loop, 90th percentile", "lines dt 2"},
                               {out_dir / "tracking_error.csv", 1, 4, "open loop, median", "lines lw 2"},
                               {out_dir / "tracking_error.csv", 1, 5, "open loop, 90th percentile", "lines dt 2"}},
                              {"PVTOL: tracking error |x - x*| under disturbances", "t [s]", "|x - x*|", true});
  const bool plot2 = plot_png(out_dir / "nominal.png", {{out_dir / "nominal.csv", 2, 3, "nominal path (px, pz)", "lines lw 2"}},
                              {"PVTOL: iLQG nominal manoeuvre", "px [m]", "pz [m]", false});
  if (plot1) report.image("tracking error", "tracking_error.png");
  if (plot2) report.image("nominal manoeuvre", "nominal.png");
  return plot1 && plot2;
}

}  // namespace

ProgramSummary run_ilqg_tracking(const IlqgTrackingSettings& s, const std::filesystem::path& out_dir) {
  check(s);
  std::filesystem::create_directories(out_dir);
  const Model model{Pvtol<double>{}, s.dt};
  const Nominal n = plan_nominal(model, s);
  const auto& nominal = n.result;
  const Trials r = run_trials(model, nominal, s);
  const double med_closed = median(r.final_closed), med_open = median(r.final_open);
  const Constants& c = kConstants;
  MarkdownReport report("iLQG tracking on PVTOL");
  report.paragraph("iLQG (box-QP rotor limits, RK4, dt = " + format_number(s.dt) + " s, horizon " + std::to_string(s.horizon) +
                   ", cost Q = " + format_number(c.nominal_q) + " I, R = " + format_number(c.nominal_r) + " I, Qf = " +
                   format_number(c.nominal_qf) + " I) plans a manoeuvre from (" + format_number(c.start[0]) + ", " +
                   format_number(c.start[1]) + ") m to hover; the time-varying LQR gains along it (Q = " +
                   format_number(c.gains_q) + " I, R = " + format_number(c.gains_r) + " I, Qf = " + format_number(c.gains_qf) +
                   " I) then track it from " + std::to_string(s.trials) + " random initial offsets (|dx_i| <= " +
                   format_number(s.initial_offset) + ") under additive velocity disturbances (std " +
                   format_number(s.disturbance_std) + " per sqrt(s)).");
  report.table({"quantity", "value"},
               {{"iLQG iterations", std::to_string(nominal.iterations)},
                {"stop reason", ilqg::to_string(nominal.stop_reason)},
                {"cost: initial -> final", format_number(nominal.cost_history.front()) + " -> " + format_number(nominal.cost)},
                {"solve time [ms]", format_number(n.solve_ms)},
                {"final error, closed loop (median)", format_number(med_closed)},
                {"final error, open loop (median)", format_number(med_open)},
                {"saturated closed-loop steps", std::to_string(r.saturated_steps) + " of " + std::to_string(s.trials * s.horizon)}});
  if (!write_tables(nominal, r, s, out_dir, report))
    report.paragraph("(gnuplot was not available: plots not rendered; the .gp scripts are kept.)");
  report.write(out_dir / "report.md");
  ProgramSummary summary;
  summary.name = "ilqg_tracking";
  summary.report = out_dir / "report.md";
  summary.ok = nominal.converged() && std::isfinite(med_closed);
  summary.headlines = {"iLQG on PVTOL: " + std::to_string(nominal.iterations) + " iterations (" +
                           ilqg::to_string(nominal.stop_reason) + "), " + format_number(n.solve_ms) + " ms",
                       "median final tracking error: closed loop " + format_number(med_closed) + " vs open loop " +
                           format_number(med_open)};
  return summary;
}

}  // namespace ccmkit::notebooks
