#pragma once
// The experiment of ccmkit_controller_comparison, shared by the CPU (controller_comparison.cpp)
// and GPU (controller_comparison_gpu.cu) back ends: the two tasks, one closed loop templated on
// the controller type (rmppi::Mppi / TubeMppi / Rmppi in double or their rmppi::cuda::Gpu*
// counterparts in float, which have the same step/report API), run_seed() (one seed of one setting
// and controller, templated on how a back end builds and runs one controller) and aggregate_cell().
// The plant, its noise and kicks and every measurement are simulated in double on the host by
// both back ends. Private to the program (not installed); compiled by the host compiler and nvcc.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <random>
#include <string>
#include <vector>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "backend.hpp"
#include "report.hpp"
#include "rmppi_setups.hpp"

namespace ccmkit::notebooks::comparison {

constexpr int kCandidates = 9;  // RMPPI's R (0 = x*_{t-1}, 4 = propagated x*_t, 8 = x_t)

enum class Kind { kMppi, kTube, kRmppiIlqg, kRmppiCcm };
constexpr std::array<Kind, 4> kKinds{Kind::kMppi, Kind::kTube, Kind::kRmppiIlqg, Kind::kRmppiCcm};
inline const char* name_of(Kind k) {
  switch (k) {
    case Kind::kMppi: return "MPPI";
    case Kind::kTube: return "Tube-MPPI";
    case Kind::kRmppiIlqg: return "RMPPI-iLQG";
    case Kind::kRmppiCcm: return "RMPPI-CCM";
  }
  return "?";
}

struct Disturbance {
  double noise_ratio = 0;  // true control-noise covariance = noise_ratio * Sigma
  double kick_std = 0;     // kick std per kicked coordinate
  int kick_period = 0;     // a kick at steps k with k % period == period / 2 (0: none)
};

struct Setting {
  std::string name;
  bool robust = false;  // circle task: the robust (Lipschitz) cost
  Disturbance disturbance;
};

struct RunResult {
  bool failed = false;
  int crashed_steps = 0;         // circle: steps outside the annulus
  bool left_region = false;      // Manchester-3: left the certified region (the run stops there)
  bool not_regulated = false;    // Manchester-3: mean |x| over the last second above the goal radius
  double performance = 0;        // circle: mean tangential speed; Manchester-3: mean |x| over the last second
  double regulation_time = 0;    // Manchester-3: first time |x| <= goal radius (the duration when never)
  int spikes = 0;                // steps with F_MC(x) > alpha
  std::vector<double> free_energy;  // per step, real state
  std::vector<double> distance;     // Manchester-3: |x_t|, t = 0, 1, ...
  std::array<long, kCandidates> candidates{};
  bool finite = true;
};

// ---------------------------------------------------------------- tasks
// A task supplies the model, cost and feedbacks, the initial state and sequence, the disturbance's
// shape and the per-step evaluation; closed_loop() is shared. Everything is double (the plant); a
// back end that runs its controllers in another scalar builds them from these fields (the CCM
// feedback from metric_file and geodesic, which `ccm` was built from).

struct CircleTask {
  using Sys = DoubleIntegrator<double>;
  using Model = DiscretizedSystem<Sys, ForwardEuler>;
  using Cost = rmppi::CircleCost<double>;
  static constexpr int kMetricTerms = 1;
  using Ccm = ccm::CcmFeedback<Sys, kMetricTerms>;
  using State = Model::State;
  using Control = Model::Control;

  Model model;
  Cost cost;
  Ccm ccm;
  int steps = 0;
  std::string metric_file;        // the metric `ccm` uses
  ccm::GeodesicSettings geodesic;  // and its geodesic settings

  rmppi::IlqgTrackingFeedback<Model> ilqg() const { return double_integrator_ilqg(model); }
  State initial_state(std::mt19937_64& /*rng*/) const { return State(2.0, 0.0, 0.0, 2.0); }
  template <class Controller>
  void start(Controller& ctrl, int horizon, const State& /*x0*/, RunResult& /*r*/) const {
    set_control_sequence_from(ctrl, circle_initial_sequence(horizon, model.dt));
  }
  // Two draws in a fixed order, the second component first. (Control(g(rng), g(rng)) leaves the
  // order to the compiler: GCC evaluated the second argument first, clang the first, so a campaign
  // gave different runs with the two compilers. GCC's order keeps the recorded results.)
  Control standard_normal(std::normal_distribution<double>& g, std::mt19937_64& rng) const {
    const double second = g(rng);
    const double first = g(rng);
    return Control(first, second);
  }
  void kick(State& x, double std, std::normal_distribution<double>& g, std::mt19937_64& rng) const {
    x.tail<2>() += std * standard_normal(g, rng);  // velocity
  }
  bool observe(const State& x, RunResult& r) const {
    if (cost.crashed(x)) {
      ++r.crashed_steps;
      r.failed = true;
    }
    r.performance += cost.tangential_speed(x);
    return true;
  }
  void finish(RunResult& r) const { r.performance /= steps; }
};

struct RegulationTask {
  using Sys = Manchester3<double>;
  using Model = DiscretizedSystem<Sys, RungeKutta4>;
  using Cost = rmppi::QuadraticTrackingCost<double, 3>;
  static constexpr int kMetricTerms = 8;
  using Ccm = ccm::CcmFeedback<Sys, kMetricTerms>;
  using State = Model::State;
  using Control = Model::Control;

  Model model;
  Cost cost;
  Ccm ccm;
  int steps = 0;
  double initial_box = 0, goal_radius = 0;
  int window = 1;  // steps in the last second
  std::string metric_file;        // the metric `ccm` uses
  ccm::GeodesicSettings geodesic;  // and its geodesic settings

  rmppi::IlqgTrackingFeedback<Model> ilqg() const { return manchester3_ilqg(model); }
  State initial_state(std::mt19937_64& rng) const {
    std::uniform_real_distribution<double> U(-initial_box, initial_box);
    State x;
    for (int i = 0; i < 3; ++i) x(i) = U(rng);
    return x;
  }
  template <class Controller>
  void start(Controller& /*ctrl*/, int /*horizon*/, const State& x0, RunResult& r) const {
    r.distance.push_back(x0.norm());
  }
  Control standard_normal(std::normal_distribution<double>& g, std::mt19937_64& rng) const { return Control::Constant(g(rng)); }
  void kick(State& x, double std, std::normal_distribution<double>& g, std::mt19937_64& rng) const {
    for (int i = 0; i < 3; ++i) x(i) += std * g(rng);  // every coordinate, actuated or not
  }
  bool observe(const State& x, RunResult& r) const {
    r.distance.push_back(x.norm());
    if (!ccm.metric().in_region(x)) {
      r.left_region = true;
      r.failed = true;
      return false;  // outside the certificate (and soon unbounded): stop
    }
    return true;
  }
  void finish(RunResult& r) const {
    const std::size_t n = r.distance.size();
    const std::size_t w = std::min<std::size_t>(n, static_cast<std::size_t>(window));
    double sum = 0;
    for (std::size_t i = n - w; i < n; ++i) sum += r.distance[i];
    r.performance = sum / double(w);
    r.regulation_time = steps * model.dt;
    for (std::size_t i = 0; i < n; ++i)
      if (r.distance[i] <= goal_radius) {
        r.regulation_time = double(i) * model.dt;
        break;
      }
    r.not_regulated = !r.left_region && r.performance > goal_radius;
    r.failed = r.failed || r.not_regulated;
  }
};

/// The float types of a task's float controllers (the GPU back end, and the batched SIMD executor of
/// the CPU back end): model, cost and CCM system in float; the plant stays in double.
template <class Task>
struct FloatTypes;
template <>
struct FloatTypes<CircleTask> {
  using Sys = DoubleIntegrator<float>;
  using Model = DiscretizedSystem<Sys, ForwardEuler>;
  using Cost = rmppi::CircleCost<float>;
};
template <>
struct FloatTypes<RegulationTask> {
  using Sys = Manchester3<float>;
  using Model = DiscretizedSystem<Sys, RungeKutta4>;
  using Cost = rmppi::QuadraticTrackingCost<float, 3>;
};

// ---------------------------------------------------------------- closed loop

/// One closed-loop run of `ctrl` (either back end) on the task's plant. `s` are the run's sampler
/// settings in double (the plant noise is noise_ratio times s.sigma; a spike is F_MC > s.alpha).
template <class Task, class Controller>
RunResult closed_loop(const Task& task, Controller& ctrl, const rmppi::Settings<double, Task::Model::kNU>& s,
                      const Disturbance& d, std::uint64_t seed) {
  using State = typename Task::State;
  using Control = typename Task::Control;
  RunResult r;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const Mat<double, Task::Model::kNU, Task::Model::kNU> L_true = plant_noise_factor(d.noise_ratio, s.sigma);
  State x = task.initial_state(rng);
  task.start(ctrl, s.horizon, x, r);
  for (int k = 0; k < task.steps; ++k) {
    const auto rep = ctrl.step(controller_state<Controller>(x));
    const Control u = rep.u_applied.template cast<double>();
    const double free_energy = double(rep.free_energy_real);
    if (!u.allFinite() || !std::isfinite(free_energy)) r.finite = false;
    r.free_energy.push_back(free_energy);
    if (free_energy > s.alpha) ++r.spikes;
    if (rep.candidate >= 0 && rep.candidate < kCandidates) ++r.candidates[static_cast<std::size_t>(rep.candidate)];
    const Control eps_true = L_true * task.standard_normal(g, rng);
    x = task.model.step(x, clamp_control(task.model.system, Control(u + eps_true)));
    if (d.kick_period > 0 && k % d.kick_period == d.kick_period / 2) task.kick(x, d.kick_std, g, rng);
    if (!x.allFinite()) {
      r.finite = false;
      break;
    }
    if (!task.observe(x, r)) break;
  }
  task.finish(r);
  return r;
}

// ---------------------------------------------------------------- one task: all settings x controllers x seeds

struct Cell {
  std::string setting, controller;
  int failures = 0, left_region = 0, not_regulated = 0, seeds = 0;
  double crashed_steps = 0, performance = 0, regulation_time = 0, spikes = 0;  // means over seeds
  int performance_runs = 0;  // runs that entered the mean performance (Manchester-3: those inside the region)
  bool finite = true;
  std::array<long, kCandidates> candidates{};
  std::vector<double> free_energy, distance;  // seed 0
};

/// One seed of one (setting, controller) cell: the controller's sampler seed and the plant's seed
/// follow from the base seed and the seed index alone (the same in every process and thread).
template <class Task, class RunOne>
RunResult run_seed(Kind kind, const Task& task, const rmppi::Settings<double, Task::Model::kNU>& s0, const Disturbance& d,
                   unsigned base_seed, long long index, const RunOne& run_one) {
  auto s = s0;
  s.threads = 1;
  s.seed = base_seed * 7919ull + std::uint64_t(index);
  return run_one(kind, task, s, d, base_seed * 104729ull + std::uint64_t(index));
}

/// The cell of (setting, controller) from its runs in seed order; `first` (seed 0's run, or null
/// when seed 0 is not among them) gives the traces.
inline Cell aggregate_cell(const std::string& setting, Kind kind, const std::vector<RunResult>& runs,
                           bool performance_inside_region_only, const RunResult* first) {
  Cell c;
  c.setting = setting;
  c.controller = name_of(kind);
  c.seeds = static_cast<int>(runs.size());
  for (const auto& r : runs) {
    c.failures += r.failed ? 1 : 0;
    c.left_region += r.left_region ? 1 : 0;
    c.not_regulated += r.not_regulated ? 1 : 0;
    c.crashed_steps += r.crashed_steps;
    c.regulation_time += r.regulation_time;
    c.spikes += r.spikes;
    c.finite = c.finite && r.finite;
    if (!(performance_inside_region_only && r.left_region)) {
      c.performance += r.performance;
      ++c.performance_runs;
    }
    for (std::size_t i = 0; i < c.candidates.size(); ++i) c.candidates[i] += r.candidates[i];
  }
  const double n = double(runs.size());
  c.crashed_steps /= n;
  c.regulation_time /= n;
  c.spikes /= n;
  c.performance = c.performance_runs > 0 ? c.performance / c.performance_runs : std::nan("");
  if (first) {
    c.free_energy = first->free_energy;
    c.distance = first->distance;
  }
  return c;
}

/// Sizes and alignments of the types that cross from controller_comparison.cpp (host compiler) to
/// controller_comparison_gpu.cu (nvcc and its host compiler), evaluated in each translation unit:
/// a difference in how the two compilations lay them out (Eigen's alignment settings) is caught
/// before any call.
constexpr std::size_t layout_signature() {
  std::size_t h = 1469598103934665603ull;
  for (std::size_t v : {sizeof(Setting), sizeof(RunResult), sizeof(Cell), sizeof(CircleTask),
                        alignof(CircleTask), sizeof(RegulationTask), alignof(RegulationTask), sizeof(rmppi::Settings<double, 2>),
                        alignof(rmppi::Settings<double, 2>), sizeof(rmppi::Settings<double, 1>),
                        alignof(rmppi::Settings<double, 1>)})
    h = (h ^ v) * 1099511628211ull;
  return h;
}

#if defined(CCMKIT_HAVE_XSIMD)
// The CPU back end with the batched SIMD executor (controller_comparison_simd.cpp, compiled for AVX2
// under CCMKIT_SIMD_AVX2; built where xsimd is found).
/// layout_signature() as controller_comparison_simd.cpp's compilation sees it.
std::size_t simd_layout_signature();
/// One closed-loop run with rmppi::BatchedMppi / BatchedTubeMppi / BatchedRmppi in float (the
/// controller of `kind`; the GPU back end's float types and CCM law).
RunResult run_one_simd(Kind kind, const CircleTask& task, const rmppi::Settings<double, 2>& s, const Disturbance& d,
                       std::uint64_t seed);
RunResult run_one_simd(Kind kind, const RegulationTask& task, const rmppi::Settings<double, 1>& s, const Disturbance& d,
                       std::uint64_t seed);
#endif

#if defined(CCMKIT_NOTEBOOK_CUDA)
// The GPU back end (controller_comparison_gpu.cu, built with CCMKIT_ENABLE_CUDA).
/// layout_signature() as the .cu file's compilation sees it.
std::size_t gpu_layout_signature();
/// The device probe (gpu_probe.cuh).
GpuProbe gpu_probe();
/// One closed-loop run on the GPU (the run_one of run_seed): the controller of `kind` in float.
RunResult run_one_gpu(Kind kind, const CircleTask& task, const rmppi::Settings<double, 2>& s, const Disturbance& d,
                      std::uint64_t seed);
RunResult run_one_gpu(Kind kind, const RegulationTask& task, const rmppi::Settings<double, 1>& s, const Disturbance& d,
                      std::uint64_t seed);
#endif

}  // namespace ccmkit::notebooks::comparison
