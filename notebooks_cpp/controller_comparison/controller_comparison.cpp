#include "controller_comparison/controller_comparison.hpp"

#include <array>
#include <chrono>
#include <cmath>
#include <exception>
#include <iostream>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "ccmkit/rmppi/rmppi.hpp"
#include "ccmkit/systems/systems.hpp"
#include "backend.hpp"
#include "controller_comparison/comparison_loop.hpp"
#include "report.hpp"
#include "rmppi_setups.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed metric files are read from the source tree)"
#endif

namespace ccmkit::notebooks {

namespace {

using comparison::Cell;
using comparison::CircleTask;
using comparison::Disturbance;
using comparison::Kind;
using comparison::kCandidates;
using comparison::kKinds;
using comparison::name_of;
using comparison::RegulationTask;
using comparison::RunResult;
using comparison::Setting;
using comparison::StudyOptions;

// ---------------------------------------------------------------- back ends

// The CPU back end: rmppi::Mppi / TubeMppi / Rmppi in double, one thread each.
template <class Task>
RunResult run_cpu_controller(Kind kind, const Task& task, const rmppi::Settings<double, Task::Model::kNU>& s,
                             const Disturbance& d, std::uint64_t seed) {
  using Model = typename Task::Model;
  using Cost = typename Task::Cost;
  using Ilqg = rmppi::IlqgTrackingFeedback<Model>;
  if (kind == Kind::kMppi) {
    rmppi::Mppi<Model, Cost> c(task.model, task.cost, s);
    return comparison::closed_loop(task, c, s, d, seed);
  }
  if (kind == Kind::kTube) {
    rmppi::TubeMppi<Model, Cost, Ilqg> c(task.model, task.cost, s, task.ilqg());
    return comparison::closed_loop(task, c, s, d, seed);
  }
  if (kind == Kind::kRmppiIlqg) {
    rmppi::Rmppi<Model, Cost, Ilqg> c(task.model, task.cost, s, task.ilqg());
    return comparison::closed_loop(task, c, s, d, seed);
  }
  auto sc = s;
  set_ccm_lemma3(sc, task.ccm.metric(), task.model.dt);  // certified gamma for the Lemma 3 terms
  rmppi::Rmppi<Model, Cost, rmppi::FixedFeedback<typename Task::Ccm>> c(task.model, task.cost, sc,
                                                                        rmppi::FixedFeedback<typename Task::Ccm>{task.ccm});
  return comparison::closed_loop(task, c, sc, d, seed);
}

GpuProbe probe_gpu_backend() {
#if defined(CCMKIT_NOTEBOOK_CUDA)
  constexpr std::size_t host_layout = comparison::layout_signature();
  if (comparison::gpu_layout_signature() != host_layout) {
    // A build problem (the host compiler and nvcc disagree on the layout of the shared types).
    GpuProbe p;
    p.built = true;
    p.why = "controller_comparison.cpp and controller_comparison_gpu.cu were compiled with different layouts of the shared types";
    return p;
  }
  return comparison::gpu_probe();
#else
  return no_gpu_build();
#endif
}

// Every setting x controller x seed of one task on the chosen back end.
template <class Task>
std::vector<Cell> run_cells(const Backend& backend, const std::vector<Setting>& settings, const std::vector<Task>& tasks,
                            const rmppi::Settings<double, Task::Model::kNU>& s0, const StudyOptions& o) {
#if defined(CCMKIT_NOTEBOOK_CUDA)
  if (backend.gpu) return comparison::run_study_gpu(settings, tasks, s0, o);
#endif
  if (backend.gpu) throw std::logic_error("controller_comparison: GPU back end chosen in a build without it");
  return comparison::run_study(settings, tasks, s0, o, [](Kind kind, const Task& task, const auto& s, const Disturbance& d,
                                                          std::uint64_t seed) { return run_cpu_controller(kind, task, s, d, seed); });
}

// ---------------------------------------------------------------- outputs

// Per setting: the seed-0 trace of every controller (padded with its last value after a stop).
void write_traces(const std::vector<Cell>& cells, const std::vector<Setting>& settings, bool distance, double dt,
                  const std::string& prefix, const std::string& title, const std::string& ylabel, bool log_y,
                  const std::filesystem::path& out, MarkdownReport& report) {
  for (const Setting& st : settings) {
    std::vector<std::string> cols{"t"};
    std::vector<const std::vector<double>*> series;
    for (const auto& c : cells)
      if (c.setting == st.name) {
        cols.push_back(c.controller);
        series.push_back(distance ? &c.distance : &c.free_energy);
      }
    std::size_t len = 0;
    for (const auto* s : series) len = std::max(len, s->size());
    CsvTable t(cols);
    for (std::size_t k = 0; k < len; ++k) {
      std::vector<double> row{double(k) * dt};
      for (const auto* s : series) row.push_back(s->empty() ? 0.0 : (*s)[std::min(k, s->size() - 1)]);
      t.add_row(row);
    }
    const std::string base = prefix + st.name;
    const auto csv = out / (base + ".csv");
    t.write(csv);
    std::vector<PlotSeries> ps;
    for (std::size_t i = 1; i < cols.size(); ++i) ps.push_back({csv, 1, int(i) + 1, cols[i], "lines"});
    if (plot_png(out / (base + ".png"), ps, {title + ", " + st.name + " (seed 0)", "t [s]", ylabel, log_y}))
      report.image(title + " " + st.name, base + ".png");
  }
}

// The RMPPI candidate histograms (one column per setting and RMPPI variant).
bool write_histogram(const std::vector<Cell>& cells, const std::filesystem::path& csv, const std::filesystem::path& png,
                     const std::string& title) {
  std::vector<std::string> cols{"candidate"};
  std::vector<const Cell*> rm;
  for (const auto& c : cells)
    if (c.controller == std::string(name_of(Kind::kRmppiIlqg)) || c.controller == std::string(name_of(Kind::kRmppiCcm))) {
      cols.push_back(c.setting + (c.controller == std::string(name_of(Kind::kRmppiCcm)) ? "_ccm" : "_ilqg"));
      rm.push_back(&c);
    }
  CsvTable h(cols);
  for (int i = 0; i < kCandidates; ++i) {
    std::vector<double> row{double(i)};
    for (const auto* c : rm) row.push_back(double(c->candidates[static_cast<std::size_t>(i)]));
    h.add_row(row);
  }
  h.write(csv);
  std::vector<PlotSeries> ps;
  for (std::size_t i = 1; i < cols.size(); ++i) ps.push_back({csv, 1, int(i) + 1, cols[i], "linespoints"});
  return plot_png(png, ps,
                  {title + ": chosen nominal candidate (0 = x*_{t-1}, 4 = propagated x*_t, 8 = x_t)", "candidate",
                   "count over all steps and seeds", false});
}

std::string disturbance_label(const Setting& st, const char* kick_unit) {
  return st.name + " (noise x" + format_number(st.disturbance.noise_ratio, 3) + ", kicks " +
         format_number(st.disturbance.kick_std, 2) + kick_unit + ")";
}

// The metric file as the report names it: the committed one relative to the source tree.
std::string shown_metric(const std::string& override_path, const std::string& file_name) {
  return override_path.empty() ? "offline/metrics/" + file_name + " (committed)" : override_path;
}

int failures_of(const std::vector<Cell>& cells, const std::string& setting, Kind kind) {
  for (const auto& c : cells)
    if (c.setting == setting && c.controller == std::string(name_of(kind))) return c.failures;
  return -1;
}

void check(const ControllerComparisonSettings& s) {
  const auto bad = [](const std::string& name, double v, const char* expected) {
    throw std::invalid_argument("controller_comparison: " + name + " = " + format_number(v) + "; expected " + expected);
  };
  if (s.seeds < 1) bad("seeds", s.seeds, ">= 1");
  if (s.threads < 1) bad("threads", s.threads, ">= 1");
  if (!s.double_integrator && !s.manchester) bad("double_integrator + manchester (parts run)", 0, "at least one part");
  if (s.steps < 1) bad("steps", s.steps, ">= 1");
  if (!(s.noise_ratio >= 0)) bad("noise_ratio", s.noise_ratio, ">= 0");
  if (!(s.harder_noise_ratio >= 0)) bad("harder_noise_ratio", s.harder_noise_ratio, ">= 0");
  if (!(s.kick_std >= 0)) bad("kick_std", s.kick_std, ">= 0");
  if (!(s.harder_kick_std >= 0)) bad("harder_kick_std", s.harder_kick_std, ">= 0");
  if (s.kick_period < 0) bad("kick_period", s.kick_period, ">= 0");
  if (s.m3_steps < 1) bad("m3_steps", s.m3_steps, ">= 1");
  if (!(s.m3_initial_box > 0)) bad("m3_initial_box", s.m3_initial_box, "> 0");  // and inside the region: checked on load
  if (!(s.m3_sigma > 0)) bad("m3_sigma", s.m3_sigma, "> 0");
  if (!(s.m3_goal_radius > 0)) bad("m3_goal_radius", s.m3_goal_radius, "> 0");
  if (!(s.m3_noise_ratio >= 0)) bad("m3_noise_ratio", s.m3_noise_ratio, ">= 0");
  if (!(s.m3_harder_noise_ratio >= 0)) bad("m3_harder_noise_ratio", s.m3_harder_noise_ratio, ">= 0");
  if (!(s.m3_kick_std >= 0)) bad("m3_kick_std", s.m3_kick_std, ">= 0");
  if (!(s.m3_harder_kick_std >= 0)) bad("m3_harder_kick_std", s.m3_harder_kick_std, ">= 0");
  if (s.m3_kick_period < 0) bad("m3_kick_period", s.m3_kick_period, ">= 0");
  // samples, horizon and candidate_samples (both parts) are validated by rmppi::validate().
}

const std::vector<std::string> kFailureHeader{"task", "setting", "MPPI", "Tube-MPPI", "RMPPI-iLQG", "RMPPI-CCM"};

void add_failure_rows(const std::string& task, const std::vector<Cell>& cells, const std::vector<Setting>& settings,
                      std::vector<std::vector<std::string>>& rows) {
  for (const Setting& st : settings) {
    std::vector<std::string> row{task, st.name};
    for (Kind k : kKinds) row.push_back(std::to_string(failures_of(cells, st.name, k)) + " / " + std::to_string(cells.front().seeds));
    rows.push_back(row);
  }
}

}  // namespace

ComparisonSizes comparison_sizes(const ControllerComparisonSettings& s, bool gpu) {
  ComparisonSizes z = gpu ? kComparisonGpuDefaults : kComparisonCpuDefaults;
  if (s.samples) z.samples = *s.samples;
  if (s.horizon) z.horizon = *s.horizon;
  if (s.candidate_samples) z.candidate_samples = *s.candidate_samples;
  if (s.m3_samples) z.m3_samples = *s.m3_samples;
  if (s.m3_horizon) z.m3_horizon = *s.m3_horizon;
  if (s.m3_candidate_samples) z.m3_candidate_samples = *s.m3_candidate_samples;
  return z;
}

bool controller_comparison_gpu_available(std::string* why) {
  const GpuProbe p = probe_gpu_backend();
  if (!p.available && why) *why = p.why;
  return p.available;
}

ProgramSummary run_controller_comparison(const ControllerComparisonSettings& cs, const std::filesystem::path& out) {
  check(cs);
  const Backend backend = choose_backend("controller_comparison", cs.backend, probe_gpu_backend());
  const ComparisonSizes z = comparison_sizes(cs, backend.gpu);
  const std::string backend_note =
      backend.gpu ? "GPU, " + backend.device +
                        " (rmppi::cuda::GpuMppi / GpuTubeMppi / GpuRmppi in float; iLQG gains recomputed on the device; " +
                        std::to_string(cs.threads) + " host thread(s) run seeds in parallel)"
                  : "CPU (rmppi::Mppi / TubeMppi / Rmppi in double, one thread per controller; " + std::to_string(cs.threads) +
                        " thread(s) run seeds in parallel)";
  std::cout << "ccmkit_controller_comparison: back end " << backend_note << "; chosen by " << backend.reason << "\n"
            << "ccmkit_controller_comparison: circle " << z.samples << " samples x " << z.horizon << " steps, RMPPI 9 x "
            << z.candidate_samples << "; Manchester-3 " << z.m3_samples << " samples x " << z.m3_horizon << " steps, RMPPI 9 x "
            << z.m3_candidate_samples << "\n";
  std::filesystem::create_directories(out);
  MarkdownReport report("MPPI vs Tube-MPPI vs RMPPI (iLQG and CCM feedback): circle task and Manchester-3 regulation");
  report.paragraph("Back end: " + backend_note + "; chosen by " + backend.reason +
                   ". The plant, its noise and kicks and every measurement are simulated in double on the host.");
  report.paragraph("Every controller runs " + std::to_string(cs.seeds) +
                   " seeds per setting. Tube-MPPI and RMPPI-iLQG use iLQG tracking gains recomputed along the nominal "
                   "every step; RMPPI-CCM uses the min-norm CCM law of the committed certified metric (through "
                   "rmppi::FixedFeedback; the geodesic is solved in every rollout step). A free-energy spike is a step "
                   "where the free energy F_MC of the real state exceeds the threshold alpha (the same alpha that drives "
                   "the Tube-MPPI reset and the RMPPI candidate choice).");
  std::vector<std::vector<std::string>> failure_rows;
  ProgramSummary sum;
  sum.name = "controller_comparison";
  sum.report = out / "report.md";
  bool finite = true;
  const StudyOptions base{"", cs.seeds, cs.threads, cs.seed, false};

  // ================================================================ double-integrator circle task
  std::vector<Cell> di_cells;
  std::vector<Setting> di_settings;
  if (cs.double_integrator) {
    di_settings = {{"standard", false, {cs.noise_ratio, cs.kick_std, cs.kick_period}},
                   {"robust", true, {cs.noise_ratio, cs.kick_std, cs.kick_period}},
                   {"robust_harder", true, {cs.harder_noise_ratio, cs.harder_kick_std, cs.kick_period}}};
    const std::string path = metric_path(CCMKIT_SOURCE_DIR, cs.double_integrator_metric, "double_integrator.json");
    const auto metric = load_metric<CircleTask::Sys, 1>(path);
    // Constant metric: the geodesic is the straight line and the two-node Clenshaw-Curtis rule
    // integrates its constant speed exactly, so degree 1 with 2 nodes is exact (and the cheapest).
    if (!metric.is_constant()) throw std::invalid_argument("controller_comparison: the double-integrator metric " + path +
                                                            " is not constant; this program expects a constant metric");
    ccm::GeodesicSettings straight;
    straight.degree = 1;
    straight.nodes = 2;
    const auto ccm_fb = unsaturated_ccm_feedback<CircleTask::Sys, 1>(metric, straight);
    CircleTask::Model model;
    model.dt = 0.02;
    rmppi::CircleCost<double> cost0;
    cost0.robust = true;
    auto s0 = sampler_settings<2>(z.samples, z.horizon, z.candidate_samples, 5.0, 0.5, 5.0, 1);
    s0.alpha = 2000.0;  // above the steady-state free energy of this task (about 300-1500 with these weights)
    s0.lemma3.lipschitz_running = cost0.robust_lipschitz_bound(6.0, 1.0);
    s0.lemma3.lipschitz_terminal = cost0.terminal_weight * s0.lemma3.lipschitz_running;
    auto o = base;
    o.log_name = "circle";
    std::vector<CircleTask> di_tasks;
    for (const Setting& st : di_settings) {
      CircleTask t{model, rmppi::CircleCost<double>{}, ccm_fb, cs.steps, path, straight};
      t.cost.robust = st.robust;
      di_tasks.push_back(t);
    }
    di_cells = run_cells(backend, di_settings, di_tasks, s0, o);

    report.heading("Double-integrator circle task");
    report.paragraph("Double integrator (Euler, dt = 0.02 s) tracking a circle of radius 2 m counter-clockwise at 2 m/s; a "
                     "run fails when it leaves the annulus [1.675, 2.325] m at any step. Each controller: " +
                     std::to_string(z.samples) + " rollouts x " + std::to_string(z.horizon) +
                     " steps, lambda = 5, Sigma = 0.5 I, beta = 0.1, alpha = 2000 (above the steady-state free energy), "
                     "initial sequence the circle's centripetal acceleration, |u_i| <= 5; RMPPI with 9 candidates x " +
                     std::to_string(z.candidate_samples) + " samples. iLQG gains: Q = diag(20, 20, 2, 2), R = 0.2 I. "
                     "CCM: " + shown_metric(cs.double_integrator_metric, "double_integrator.json") + " (constant metric, lambda = " + format_number(double(metric.lambda), 3) +
                     ", w_upper / w_lower = " + format_number(double(metric.w_upper / metric.w_lower), 3) +
                     "). The plant adds control noise whose variance is the stated multiple of Sigma and velocity kicks "
                     "every " + std::to_string(cs.kick_period) + " steps. " + std::to_string(cs.seeds) + " seeds x " +
                     std::to_string(cs.steps) + " steps per cell.");
    std::vector<std::vector<std::string>> rows;
    CsvTable summary({"setting", "controller", "failures", "seeds", "crashed_steps_mean", "mean_speed", "spikes_mean"});
    for (std::size_t i = 0; i < di_cells.size(); ++i) {
      const Cell& c = di_cells[i];
      const std::size_t si = i / kKinds.size(), ki = i % kKinds.size();
      finite = finite && c.finite;
      summary.add_row({double(si), double(ki), double(c.failures), double(c.seeds), c.crashed_steps, c.performance, c.spikes});
      rows.push_back({disturbance_label(di_settings[si], " m/s"), c.controller,
                      std::to_string(c.failures) + " / " + std::to_string(c.seeds), format_number(c.crashed_steps, 3),
                      format_number(c.performance, 3), format_number(c.spikes, 3), c.finite ? "yes" : "NO"});
    }
    summary.write(out / "summary.csv");
    report.table({"setting", "controller", "runs that left the annulus", "crashed steps per run", "mean speed [m/s]",
                  "steps with F_MC > alpha per run", "all finite"},
                 rows);
    report.paragraph("summary.csv: setting 0-2 = standard, robust, robust_harder; controller 0-3 = MPPI, Tube-MPPI, "
                     "RMPPI-iLQG, RMPPI-CCM.");
    if (write_histogram(di_cells, out / "candidates.csv", out / "candidates.png", "circle task"))
      report.image("candidate histogram, circle task", "candidates.png");
    write_traces(di_cells, di_settings, false, model.dt, "free_energy_", "Free energy F_MC of the real state", "F_MC", true, out,
                 report);
    add_failure_rows("circle", di_cells, di_settings, failure_rows);
    sum.headlines.push_back("circle task, robust cost: " + std::to_string(failures_of(di_cells, "robust", Kind::kMppi)) +
                            " MPPI vs " + std::to_string(failures_of(di_cells, "robust", Kind::kRmppiIlqg)) + " RMPPI-iLQG vs " +
                            std::to_string(failures_of(di_cells, "robust", Kind::kRmppiCcm)) + " RMPPI-CCM failures out of " +
                            std::to_string(cs.seeds) + " runs");
  }

  // ================================================================ Manchester-3 regulation
  std::vector<Cell> m3_cells;
  std::vector<Setting> m3_settings;
  if (cs.manchester) {
    m3_settings = {{"standard", false, {cs.m3_noise_ratio, cs.m3_kick_std, cs.m3_kick_period}},
                   {"harder", false, {cs.m3_harder_noise_ratio, cs.m3_harder_kick_std, cs.m3_kick_period}}};
    const std::string path = metric_path(CCMKIT_SOURCE_DIR, cs.manchester_metric, "manchester3.json");
    const auto metric = load_metric<RegulationTask::Sys, 8>(path);
    RegulationTask::Model model;
    model.dt = 0.05;
    RegulationTask::Cost cost;
    // q = phi = 5 |x|^2 with lambda = 1 and Sigma = m3_sigma: the sampling's control penalty
    // lambda / (2 Sigma) u^2 (5 u^2 at Sigma = 0.1) balances the state cost; with lambda = 10 and Q = I
    // the control penalty dominated and every controller stayed near u = 0.
    const double state_weight = 10.0;
    cost.Q = state_weight * Mat<double, 3, 3>::Identity();
    cost.Qf = cost.Q;
    auto s0 = sampler_settings<1>(z.m3_samples, z.m3_horizon, z.m3_candidate_samples, 1.0, cs.m3_sigma, 20.0, 1);
    s0.alpha = 500.0;
    // L_q = L_phi: |grad q| = |Q e| <= 10 sqrt(3) * 10 on the certified box |x_i| <= 10.
    const double box = std::min(-metric.region_lower.maxCoeff(), metric.region_upper.minCoeff());
    if (!(cs.m3_initial_box < box))
      throw std::invalid_argument("controller_comparison: m3_initial_box = " + format_number(cs.m3_initial_box) +
                                  "; expected < " + format_number(box) + ", the certified region of " + path);
    s0.lemma3.lipschitz_running = state_weight * std::sqrt(3.0) * box;
    s0.lemma3.lipschitz_terminal = s0.lemma3.lipschitz_running;
    // Geodesic to a relative energy error of about 1e-6 (one Newton step fewer than the default
    // 1e-12; the correction k changes by about 0.2%): the geodesics dominate the run time.
    ccm::GeodesicSettings geodesic;
    geodesic.tolerance = 1e-6;
    const RegulationTask task0{model,         cost, unsaturated_ccm_feedback<RegulationTask::Sys, 8>(metric, geodesic),
                               cs.m3_steps,   cs.m3_initial_box, cs.m3_goal_radius,
                               std::max(1, static_cast<int>(std::lround(1.0 / model.dt))), path, geodesic};
    auto o = base;
    o.log_name = "manchester3";
    o.performance_inside_region_only = true;
    m3_cells = run_cells(backend, m3_settings, std::vector<RegulationTask>(m3_settings.size(), task0), s0, o);

    report.heading("Manchester-3 regulation");
    report.paragraph(
        "Manchester-3 (RK4, dt = 0.05 s) regulated to the origin from initial states uniform in [-" +
        format_number(cs.m3_initial_box, 3) + ", " + format_number(cs.m3_initial_box, 3) + "]^3 (seed-dependent, the same "
        "for every controller), " + std::to_string(cs.m3_steps) + " steps (" + format_number(cs.m3_steps * model.dt, 3) +
        " s). Cost q = phi = 5 |x|^2; each controller: " + std::to_string(z.m3_samples) + " rollouts x " +
        std::to_string(z.m3_horizon) + " steps, lambda = 1, Sigma = " + format_number(cs.m3_sigma, 3) +
        ", beta = 0.1, alpha = 500, |u| <= 20, initial sequence 0; RMPPI with 9 candidates x " + std::to_string(z.m3_candidate_samples) + " samples. iLQG gains: Q = 10 I, "
        "R = 1. CCM: " + shown_metric(cs.manchester_metric, "manchester3.json") + " (lambda = " + format_number(double(metric.lambda), 3) + ", w_upper / w_lower = " +
        format_number(double(metric.w_upper / metric.w_lower), 4) + ", certified on |x_i| <= " + format_number(box, 3) +
        "). The plant adds control noise whose variance is the stated multiple of Sigma and kicks every " +
        std::to_string(cs.m3_kick_period) + " steps that add N(0, kick^2) to every coordinate (actuated or not).");
    report.paragraph("**Failure**: the run leaves the metric's certified region |x_i| <= " + format_number(box, 3) +
                     " at any step (the run stops there), or it is not regulated: its mean |x| over the last second is "
                     "above the goal radius " + format_number(cs.m3_goal_radius, 3) +
                     ". **Final distance**: mean |x| over the last second, averaged over the runs that stayed in the region. "
                     "**Regulation time**: first time |x| <= the goal radius, averaged over all runs; a run that never gets "
                     "there counts the full duration.");
    std::vector<std::vector<std::string>> rows;
    CsvTable summary({"setting", "controller", "failures", "left_region", "not_regulated", "seeds", "final_distance_mean",
                      "regulation_time_mean", "spikes_mean"});
    for (std::size_t i = 0; i < m3_cells.size(); ++i) {
      const Cell& c = m3_cells[i];
      const std::size_t si = i / kKinds.size(), ki = i % kKinds.size();
      finite = finite && c.finite;
      // A cell where every run left the region has no final distance: written as -1 (finite CSV).
      summary.add_row({double(si), double(ki), double(c.failures), double(c.left_region), double(c.not_regulated), double(c.seeds),
                       c.performance_runs > 0 ? c.performance : -1.0, c.regulation_time, c.spikes});
      rows.push_back({disturbance_label(m3_settings[si], ""), c.controller,
                      std::to_string(c.failures) + " / " + std::to_string(c.seeds),
                      std::to_string(c.left_region) + " / " + std::to_string(c.not_regulated), format_number(c.performance, 3),
                      format_number(c.regulation_time, 3), format_number(c.spikes, 3), c.finite ? "yes" : "NO"});
    }
    summary.write(out / "manchester3_summary.csv");
    report.table({"setting", "controller", "failed runs", "left region / not regulated", "final distance",
                  "regulation time [s]", "steps with F_MC > alpha per run", "all finite"},
                 rows);
    report.paragraph("manchester3_summary.csv: setting 0-1 = standard, harder; controller 0-3 = MPPI, Tube-MPPI, "
                     "RMPPI-iLQG, RMPPI-CCM; final_distance_mean = -1 where every run left the region.");
    if (write_histogram(m3_cells, out / "manchester3_candidates.csv", out / "manchester3_candidates.png", "Manchester-3"))
      report.image("candidate histogram, Manchester-3", "manchester3_candidates.png");
    write_traces(m3_cells, m3_settings, true, model.dt, "manchester3_distance_", "Manchester-3 |x|", "|x|", false, out, report);
    write_traces(m3_cells, m3_settings, false, model.dt, "manchester3_free_energy_", "Manchester-3 free energy F_MC of the real state",
                 "F_MC", true, out, report);
    add_failure_rows("Manchester-3", m3_cells, m3_settings, failure_rows);
    const std::string st = m3_settings[0].name;
    sum.headlines.push_back("Manchester-3 regulation (" + st + "): failures MPPI " +
                            std::to_string(failures_of(m3_cells, st, Kind::kMppi)) + ", Tube-MPPI " +
                            std::to_string(failures_of(m3_cells, st, Kind::kTube)) + ", RMPPI-iLQG " +
                            std::to_string(failures_of(m3_cells, st, Kind::kRmppiIlqg)) + ", RMPPI-CCM " +
                            std::to_string(failures_of(m3_cells, st, Kind::kRmppiCcm)) + " of " + std::to_string(cs.seeds));
  }

  report.heading("Failures per controller");
  report.table(kFailureHeader, failure_rows);
  report.write(out / "report.md");
  sum.headlines.push_back(std::string("back end: ") + backend.name() + (backend.gpu ? ", " + backend.device : std::string()) +
                          " (" + backend.reason + "); circle " + std::to_string(z.samples) + " samples, Manchester-3 " +
                          std::to_string(z.m3_samples) + " samples");
  sum.ok = finite;
  return sum;
}

}  // namespace ccmkit::notebooks
