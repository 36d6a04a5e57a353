#pragma once
// The race loop of ccmkit_racing, shared by the CPU (race.cpp) and GPU (race_gpu.cu) back ends:
// one loop, templated on the controller type (rmppi::Mppi / TubeMppi / Rmppi or their
// rmppi::cuda::Gpu* counterparts, which have the same step/report API), and one driver run_all()
// over speeds and controllers, templated on how a back end builds and races a controller.
// Private to the racing program (not installed); compiled by the host compiler and by nvcc.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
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

/// What every race of one program run shares: plant, track, map (host), disturbances, settings
/// and the sampler sizes of the chosen back end.
struct RaceEnv {
  const Plant& plant;
  const Track& track;
  const CostMap& map;
  const Disturbances& dist;
  const RacingSettings& o;
  SamplerSizes sizes;
};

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
    bool crashed = !xn.allFinite() || map(xn(0), xn(1)) >= 1.0 || std::abs(xn(3)) > 1.57;
    if (!crashed) {
      const Track::Projection pr = track.project_near(xn.head<2>(), s_hint, 10.0);
      s_hint = pr.s;
      slow_time = std::hypot(xn(4), xn(5)) < 1.0 ? slow_time + plant.dt : 0.0;
      const double heading_error = std::abs(std::remainder(xn(2) - track.heading(pr.s), 2.0 * 3.141592653589793));
      backwards_time = heading_error > 2.0944 ? backwards_time + plant.dt : 0.0;
      crashed = slow_time > 2.0 || backwards_time > 1.0;
    }
    if (crashed) {
      slow_time = backwards_time = 0.0;
      xn = reset_after_crash(track, xn.allFinite() ? xn : x, 2.0);
      s_hint = track.project(xn.head<2>()).s;
      reset_controller(ctrl, MS(xn.cast<MScalar>()));
      ++res.crashes;
      if (static_cast<int>(timer.laps().size()) >= o.warmup_laps) ++res.crashes_timed;
    }
    timer.update(t, xn, crashed, crashed);
    if (rep.nominal_reset) ++res.nominal_resets;
    if (rep.candidate >= 0) ++res.candidate_histogram[rep.candidate];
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

/// Every controller at every target speed. `map` is the cost-map view the controllers' cost reads
/// (host memory on the CPU, device memory on the GPU); race_one(c, v, cost, settings, weights)
/// builds controller c of the back end and returns race(ctrl, c, v, env).
template <class Model, class RaceOne>
std::vector<RunResult> run_all(const Model& /*model*/, const CostMapView<typename Model::Scalar>& map, const RaceEnv& env,
                               RaceOne&& race_one) {
  using S = typename Model::Scalar;
  const RacingSettings& o = env.o;
  std::vector<RunResult> results;
  for (double v : o.speeds) {
    AutorallyCost<S> cost;
    cost.map = map;
    cost.p.target_speed = S(v);
    cost.p.slip_limit = S(o.slip_limit);
    cost.robust = o.cost == "robust";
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
    st.seed = o.seed;
    const LqrWeights<7, 2> w = tracking_weights();
    for (const auto& c : o.controllers) {
      std::cout << "  racing " << label(c) << " at " << v << " m/s ..." << std::flush;
      const auto t0 = std::chrono::steady_clock::now();
      RunResult r = race_one(c, v, cost, st, w);
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::cout << " " << r.laps.size() << " laps, " << r.crashes << " crashes, " << fmt(r.sim_time, 1) << " s simulated in "
                << fmt(wall, 1) << " s (" << fmt(r.solve_ms_mean, 2) << " ms/step)\n";
      results.push_back(std::move(r));
    }
  }
  return results;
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
/// run_all with rmppi::cuda::GpuMppi / GpuTubeMppi / GpuRmppi and GpuLqrTrackingProvider, the cost
/// map uploaded to device memory.
std::vector<RunResult> run_all_gpu(const NeuralCarModel<float>& model, const RaceEnv& env);
std::vector<RunResult> run_all_gpu(const AutorallyPlant<float>& model, const RaceEnv& env);
#endif

}  // namespace ccmkit::racing::detail
