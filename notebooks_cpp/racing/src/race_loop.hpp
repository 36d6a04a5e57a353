#pragma once
// The race loop of ccmkit_racing, shared by the CPU back ends (race.cpp: scalar executor,
// race_simd.cpp: batched SIMD executor) and the GPU back end (race_gpu.cu): one loop, templated on
// the controller type (rmppi::Mppi / TubeMppi / Rmppi with either executor, or their
// rmppi::cuda::Gpu* counterparts, which have the same step/report API), and race_case(), which
// sets up the cost and sampler settings of one (controller, speed, seed) and hands them to the back
// end's controller factory. Each back end exposes a Racer: one run of one controller at one speed.
// Private to the racing program (not installed); compiled by the host compiler and by nvcc.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "backend.hpp"
#include "ccmkit/racing/cost_map.hpp"
#include "ccmkit/racing/costs.hpp"
#include "ccmkit/racing/disturbances.hpp"
#include "ccmkit/racing/laps.hpp"
#include "ccmkit/racing/lqr_feedback.hpp"
#include "ccmkit/racing/race.hpp"
#include "ccmkit/racing/track.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/racing/autorally_plant.hpp"
#include "ccmkit/racing/neural_car_model.hpp"

namespace ccmkit::racing::detail {

using Plant = AutorallyPlant<double>;
using PState = Plant::State;
using PControl = Plant::Control;

struct Sample {
  double t;
  PState x;
  PControl u;
  double f_real, f_nominal;
  int candidate;
  bool nominal_reset, crashed;
  int lap;
  double solve_ms;
};

struct RunResult {
  std::string controller;
  double target_speed = 0;
  std::vector<Sample> samples;
  std::vector<LapRecord> laps;  // all laps (warm-up included)
  int crashes = 0;
  int crashes_timed = 0;
  int nominal_resets = 0;
  std::map<int, int> candidate_histogram;
  double solve_ms_mean = 0, solve_ms_max = 0;
  double sim_time = 0;
  bool finished = false;
};

/// When a run counts a crash and puts the car back (the marshal; the report prints these). The
/// cost map's 1.0 is the track boundary.
struct MarshalRules {
  double boundary = 1.0;          // crash: the cost map reads >= this (off the track)
  double roll_limit = 1.57;       // crash: |roll| above this [rad] (rolled over)
  double slow_speed = 1.0;        // stranded: slower than this [m/s] ...
  double slow_time = 2.0;         // ... for longer than this [s]
  double wrong_way_angle = 2.0944;  // stranded: heading more than this off the driving direction [rad] ...
  double wrong_way_time = 1.0;    // ... for longer than this [s]
  double reset_speed = 2.0;       // the car is put back on the centre line at this speed [m/s]
};
inline constexpr MarshalRules kMarshal{};

/// What every race of one program run shares: plant, track, map (host), disturbances, settings
/// and the sampler sizes of the chosen back end.
struct RaceEnv {
  const Plant& plant;
  const Track& track;
  const CostMap& map;
  const Disturbances& dist;  // this seed's
  const RacingSettings& o;
  SamplerSizes sizes;
  std::uint64_t noise_seed = 1;  // this seed's sampling noise (rmppi::Settings::seed)
  bool keep_samples = false;     // keep the time series (the first seed's runs)
};

/// One run of controller c ("mppi", "tube", "rmppi") at target speed v [m/s] in env (one seed).
using Racer = std::function<RunResult(const std::string& c, double v, const RaceEnv& env)>;

inline std::string label(const std::string& c) {
  if (c == "mppi") return "MPPI";
  if (c == "tube") return "Tube-MPPI";
  return "RMPPI";
}

inline std::string fmt(double v, int prec = 2) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(prec) << v;
  return os.str();
}

inline PState start_state(const Track& track, double s, double speed) {
  PState x = PState::Zero();
  const Eigen::Vector2d p = track.position(s);
  x(0) = p.x();
  x(1) = p.y();
  x(2) = track.heading(s);
  x(4) = speed;
  return x;
}

// Puts the car back on the centre line at the projection of x, keeping its heading continuous
// (yaw stays unwrapped for the nominal-state interpolation of RMPPI).
inline PState reset_after_crash(const Track& track, const PState& x, double speed) {
  const Track::Projection pr = track.project(x.head<2>());
  PState r = start_state(track, pr.s, speed);
  r(2) = x(2) + std::remainder(r(2) - x(2), 2.0 * 3.141592653589793);
  return r;
}

template <class Ctrl>
void reset_controller(Ctrl& ctrl, const typename Ctrl::State& x) {
  using Control = typename Ctrl::Control;
  ctrl.set_control_sequence(std::vector<Control>(static_cast<std::size_t>(ctrl.settings().horizon), Control::Zero()));
  if constexpr (requires { ctrl.set_nominal_state(x); }) ctrl.set_nominal_state(x);
}

/// The race: one controller (CPU or GPU) drives warm-up + timed laps on the plant.
template <class Ctrl>
RunResult race(Ctrl& ctrl, const std::string& name, double target_speed, const RaceEnv& env) {
  using MS = typename Ctrl::State;
  using MScalar = typename Ctrl::S;
  const Plant& plant = env.plant;
  const Track& track = env.track;
  const CostMap& map = env.map;
  const RacingSettings& o = env.o;
  RunResult res;
  res.controller = name;
  res.target_speed = target_speed;
  LapTimer timer(track);
  // Rolling start on the line at the target speed (the paper's laps are flying laps).
  PState x = start_state(track, 0.0, target_speed);
  timer.reset(0.0, x);
  reset_controller(ctrl, MS(x.cast<MScalar>()));
  const int total_laps = o.laps + o.warmup_laps;
  const double t_max = o.max_time_factor * total_laps * track.length() / target_speed;
  double t = 0, solve_sum = 0;
  int steps = 0;
  double slow_time = 0, backwards_time = 0, s_hint = 0;
  while (static_cast<int>(timer.laps().size()) < total_laps && t < t_max) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto rep = ctrl.step(MS(x.cast<MScalar>()));
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    PControl u = rep.u_applied.template cast<double>();
    if (!u.allFinite()) u.setZero();  // never apply NaN controls
    const CarDisturbance<double> d = env.dist.at(t, x.head<2>());
    PState xn = plant.step(x, u, d);
    t += plant.dt;
    bool crashed = !xn.allFinite() || map(xn(0), xn(1)) >= kMarshal.boundary || std::abs(xn(3)) > kMarshal.roll_limit;
    if (!crashed) {
      const Track::Projection pr = track.project_near(xn.head<2>(), s_hint, 10.0);
      s_hint = pr.s;
      slow_time = std::hypot(xn(4), xn(5)) < kMarshal.slow_speed ? slow_time + plant.dt : 0.0;
      const double heading_error = std::abs(std::remainder(xn(2) - track.heading(pr.s), 2.0 * 3.141592653589793));
      backwards_time = heading_error > kMarshal.wrong_way_angle ? backwards_time + plant.dt : 0.0;
      crashed = slow_time > kMarshal.slow_time || backwards_time > kMarshal.wrong_way_time;
    }
    if (crashed) {
      slow_time = backwards_time = 0.0;
      xn = reset_after_crash(track, xn.allFinite() ? xn : x, kMarshal.reset_speed);
      s_hint = track.project(xn.head<2>()).s;
      reset_controller(ctrl, MS(xn.cast<MScalar>()));
      ++res.crashes;
      if (static_cast<int>(timer.laps().size()) >= o.warmup_laps) ++res.crashes_timed;
    }
    timer.update(t, xn, crashed, crashed);
    if (rep.nominal_reset) ++res.nominal_resets;
    if (rep.candidate >= 0) ++res.candidate_histogram[rep.candidate];
    if (env.keep_samples)
      res.samples.push_back({t, xn, u, double(rep.free_energy_real), double(rep.free_energy_nominal), rep.candidate,
                             rep.nominal_reset, crashed, static_cast<int>(timer.laps().size()) + 1, ms});
    solve_sum += ms;
    res.solve_ms_max = std::max(res.solve_ms_max, ms);
    ++steps;
    x = xn;
  }
  res.laps = timer.laps();
  res.solve_ms_mean = steps ? solve_sum / steps : 0.0;
  res.sim_time = t;
  res.finished = static_cast<int>(res.laps.size()) >= total_laps;
  return res;
}

/// The tracking weights of Tube-MPPI's and RMPPI's LQR feedback (both back ends).
inline LqrWeights<7, 2> tracking_weights() {
  LqrWeights<7, 2> w;
  w.Q.diagonal() << 2.0, 2.0, 4.0, 0.0, 1.0, 0.5, 0.2;
  w.R.diagonal() << 20.0, 20.0;
  w.Qf = w.Q;
  return w;
}

/// The cost of target speed v (reading the cost-map view `map`: host memory on the CPU, device
/// memory on the GPU) and the sampler settings of env, for model scalar S.
template <class S>
AutorallyCost<S> race_cost(const CostMapView<S>& map, const RacingSettings& o, double v) {
  AutorallyCost<S> cost;
  cost.map = map;
  cost.p.target_speed = S(v);
  cost.p.slip_limit = S(o.slip_limit);
  cost.robust = o.cost == "robust";
  return cost;
}
template <class S>
rmppi::Settings<S, 2> race_sampler_settings(const RaceEnv& env) {
  const RacingSettings& o = env.o;
  rmppi::Settings<S, 2> st;
  st.samples = env.sizes.samples;
  st.horizon = env.sizes.horizon;
  st.lambda = S(o.lambda);
  st.alpha = S(env.sizes.alpha);
  st.sigma = Mat<S, 2, 2>::Zero();
  st.sigma(0, 0) = S(o.steer_std * o.steer_std);
  st.sigma(1, 1) = S(o.throttle_std * o.throttle_std);
  st.candidates = o.candidates;
  st.candidate_samples = env.sizes.candidate_samples;
  st.threads = o.threads;
  st.seed = env.noise_seed;
  return st;
}

/// One run: controller c at speed v, built by make_and_race(c, v, cost, settings, weights) of a
/// back end (which constructs the controller and returns race(ctrl, c, v, env)).
template <class S, class MakeAndRace>
RunResult race_case(const CostMapView<S>& map, const RaceEnv& env, const std::string& c, double v,
                    MakeAndRace&& make_and_race) {
  return make_and_race(c, v, race_cost(map, env.o, v), race_sampler_settings<S>(env), tracking_weights());
}

/// Sizes and alignments of the types that cross from race.cpp (host compiler) to race_gpu.cu (nvcc
/// and its host compiler): evaluated at compile time in each translation unit, so a difference in
/// how the two compilations lay them out (Eigen's alignment settings) is caught before any call.
constexpr std::size_t layout_signature() {
  std::size_t h = 1469598103934665603ull;
  for (std::size_t v : {sizeof(Sample), alignof(Sample), sizeof(RunResult), alignof(RunResult), sizeof(RaceEnv),
                        sizeof(RacingSettings), sizeof(SamplerSizes), sizeof(LapRecord), sizeof(PState), alignof(PState),
                        sizeof(PControl), alignof(PControl), sizeof(NeuralCarModel<float>), alignof(NeuralCarModel<float>),
                        sizeof(AutorallyPlant<float>), alignof(AutorallyPlant<float>), sizeof(CostMap), sizeof(Track)})
    h = (h ^ v) * 1099511628211ull;
  return h;
}

#if defined(CCMKIT_RACING_CUDA)
// The GPU back end (race_gpu.cu, built with CCMKIT_ENABLE_CUDA).
/// layout_signature() as race_gpu.cu's compilation sees it.
std::size_t gpu_layout_signature();
/// notebooks::probe_gpu() (gpu_probe.cuh): can a CUDA device be used, and which one.
notebooks::GpuProbe gpu_backend_probe();
/// The GPU Racer: rmppi::cuda::GpuMppi / GpuTubeMppi / GpuRmppi with GpuLqrTrackingProvider, the
/// cost map uploaded to device memory once (held by the Racer).
Racer gpu_racer(const NeuralCarModel<float>& model, const CostMap& map);
Racer gpu_racer(const AutorallyPlant<float>& model, const CostMap& map);
#endif
#if defined(CCMKIT_RACING_SIMD)
// The batched SIMD executor (race_simd.cpp, built when xsimd is found).
std::size_t simd_layout_signature();
/// The CPU Racer with rmppi::BatchedMppi / BatchedTubeMppi / BatchedRmppi (float lanes).
Racer simd_racer(const NeuralCarModel<float>& model, const CostMap& map);
Racer simd_racer(const AutorallyPlant<float>& model, const CostMap& map);
#endif

}  // namespace ccmkit::racing::detail
