// The racing program's GPU pieces against their CPU counterparts (skipped without a GPU):
//  - GpuLqrTrackingProvider (gains recomputed in one device thread) against LqrTrackingProvider
//    along the same nominal trajectory, on the analytic car model and on a 6-32-32-4 network:
//    in double the two agree to rounding (1e-8: one implementation, lqr_tracking_gains); in float
//    to 1e-3 relative with finite-difference steps of 3e-2, and to the size of the float
//    rounding noise of the differences (2e-2) with the program's steps of 1e-3 (see below);
//    the feedback views (heading error wrapped) agree; a non-finite nominal gives zero gains.
//  - one rmppi::cuda::GpuMppi step against the CPU rmppi::Mppi step (both float, as the program
//    races them) on the racing models and the robust AutorallyCost with the same seed: costs and
//    free energies to 1e-4 relative, from three states of a closed loop with the GPU's control
//    sequence set to the CPU's before each step (each comparison is one step from the same input).
// Header-only racing pieces only (lqr_feedback, gpu_lqr_feedback, costs, cost-map view), so the test
// builds in CCMKIT_GPU_ONLY configurations; the cost map is a circular track built here (the
// CostMap layout: 0 on the centre line, 1 at the boundary, driving-direction channels).
//
// Float and finite differences: the central differences (step(x + h) - step(x - h)) / 2h carry a
// rounding error of about eps |step(x)| / h, i.e. ~1e-7 x 10 m / 1e-3 = 1e-3 on entries of A whose
// true value is of that order. Host and device float evaluations of the same model differ by an ulp
// here and there (FMA contraction, transcendental functions, summation order), which moves the
// gains by that much (measured on the CPU with +-1 ulp perturbations: 1e-3 to 1e-2 relative at
// the program's steps, 1e-4 at 3e-2). The float comparison at 1e-3 therefore uses steps of 3e-2;
// the double comparison checks the implementation at the program's steps.
#include <catch2/catch.hpp>
#include <cuda_runtime.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "ccmkit/racing/costs.hpp"
#include "ccmkit/racing/gpu_lqr_feedback.cuh"
#include "ccmkit/racing/lqr_feedback.hpp"
#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/rmppi/cuda/gpu_controllers.cuh"
#include "ccmkit/racing/autorally_plant.hpp"
#include "ccmkit/racing/neural_car_model.hpp"
#include "parity.hpp"

using namespace ccmkit;
using namespace ccmkit::racing;
namespace rc = ccmkit::rmppi::cuda;
using ccmkit::test::flatten;
using ccmkit::test::rel_err;

namespace {

/// Sample counts can be lowered for compute-sanitizer runs: CCMKIT_GPU_TEST_SAMPLES=N.
int test_samples(int n) {
  if (const char* e = std::getenv("CCMKIT_GPU_TEST_SAMPLES")) {
    const int m = std::atoi(e);
    if (m > 0) return std::min(m, n);
  }
  return n;
}

/// The tracking weights of the racing program (race_loop.hpp, tracking_weights()).
LqrWeights<7, 2> program_weights() {
  LqrWeights<7, 2> w;
  w.Q.diagonal() << 2.0, 2.0, 4.0, 0.0, 1.0, 0.5, 0.2;
  w.R.diagonal() << 20.0, 20.0;
  w.Qf = w.Q;
  return w;
}

/// A 6-32-32-4 tanh network with seeded random weights (as test_racing_gpu.cu).
NeuralCarModel<double> test_network() {
  NeuralCarModel<double> net;
  std::mt19937_64 rng(4);
  std::normal_distribution<double> N(0.0, 0.4);
  auto fill = [&](auto& m) {
    for (int r = 0; r < m.rows(); ++r)
      for (int c = 0; c < m.cols(); ++c) m(r, c) = N(rng);
  };
  fill(net.W1), fill(net.b1), fill(net.W2), fill(net.b2), fill(net.W3), fill(net.b3);
  net.input_scale << 0.1, 5, 1, 2, 0.5, 0.4;
  net.output_scale << 1, 3, 2, 4;
  return net;
}

template <class S>
AutorallyPlant<S> analytic_model() {
  return autorally_mismatched_model<S>();
}

template <class T>
class DeviceArray {
 public:
  explicit DeviceArray(const std::vector<T>& h) : buf_(h.size()) {
    REQUIRE(cudaMemcpy(buf_.data(), h.data(), sizeof(T) * h.size(), cudaMemcpyHostToDevice) == cudaSuccess);
  }
  explicit DeviceArray(std::size_t n) : buf_(n) {}
  T* data() { return buf_.data(); }
  std::vector<T> download() const {
    std::vector<T> h(buf_.size());
    REQUIRE(cudaMemcpy(h.data(), buf_.data(), sizeof(T) * h.size(), cudaMemcpyDeviceToHost) == cudaSuccess);
    return h;
  }

 private:
  rc::DeviceBuffer<T> buf_;
};

/// One device thread: the provider's update along (xs, us), then the feedback of the updated view
/// at probe states (t = 7 i mod T).
template <class View, class X, class U>
__global__ void provider_update_kernel(View view, const X* xs, const U* us, int T, int* ok, const X* probe_x,
                                       const X* probe_nom, int n_probe, U* fb_out) {
  if (threadIdx.x != 0 || blockIdx.x != 0) return;
  *ok = view.update(xs, us, T) ? 1 : 0;
  const auto fb = view.feedback();
  for (int i = 0; i < n_probe; ++i) fb_out[i] = fb((7 * i) % T, probe_x[i], probe_nom[i], us[0]);
}

/// max_t max_ij |a_t - b_t| / max_t max_ij |b_t| (schedule normwise) and the worst per-step value.
template <class GA, class GB>
void gain_errors(const std::vector<GA>& a, const std::vector<GB>& b, double& schedule, double& per_step) {
  REQUIRE(a.size() == b.size());
  double num = 0, den = 1e-12;
  per_step = 0;
  for (std::size_t t = 0; t < a.size(); ++t) {
    const double n = (a[t].template cast<double>() - b[t].template cast<double>()).cwiseAbs().maxCoeff();
    const double d = std::max(1e-12, b[t].template cast<double>().cwiseAbs().maxCoeff());
    REQUIRE(std::isfinite(n));
    num = std::max(num, n);
    den = std::max(den, d);
    per_step = std::max(per_step, n / d);
  }
  schedule = num / den;
}

/// A gentle S-bend at 7 m/s from near the origin (T + 1 states under the model).
template <class M>
void nominal_trajectory(const M& model, int T, std::vector<typename M::State>& xs, std::vector<typename M::Control>& us) {
  using S = typename M::Scalar;
  xs.assign(static_cast<std::size_t>(T) + 1, M::State::Zero());
  us.assign(static_cast<std::size_t>(T), M::Control::Zero());
  xs[0] << S(-3), S(0.5), S(0.1), S(0), S(7), S(0), S(0);
  for (int t = 0; t < T; ++t) {
    us[t] << S(0.05 + 0.05 * std::sin(0.1 * t)), S(0.3);
    xs[t + 1] = model.step(xs[t], us[t]);
  }
}

struct GainComparison {
  double schedule = 0, per_step = 0, feedback = 0;
  int ok = 0;
};

/// GPU and CPU providers along the same trajectory: gains, feedback at probe states, update flag.
template <class M>
GainComparison compare_providers(const M& model, const LqrWeights<7, 2>& w, const std::vector<typename M::State>& xs,
                                 const std::vector<typename M::Control>& us, std::vector<typename M::State> probe_nom = {}) {
  using S = typename M::Scalar;
  using State = typename M::State;
  using Control = typename M::Control;
  const int T = static_cast<int>(us.size());
  LqrTrackingProvider<M> cpu(model, w);
  cpu.update(xs.data(), us.data(), T);
  auto gpu = GpuLqrTrackingProvider<M>::like(cpu);
  gpu.allocate(T);
  // Probes: states off the nominal with a heading error of +-0.2 rad plus whole turns (wrapped).
  if (probe_nom.empty()) probe_nom.assign(xs.begin(), xs.begin() + std::min<std::ptrdiff_t>(8, T));
  std::vector<State> probe_x = probe_nom;
  for (std::size_t i = 0; i < probe_x.size(); ++i) {
    probe_x[i](0) += S(0.3);
    probe_x[i](1) -= S(0.2);
    probe_x[i](2) += S((i % 2 ? -0.2 : 0.2) + 6.283185307179586 * double(int(i % 3) - 1));
    probe_x[i](4) += S(0.5);
  }
  DeviceArray<State> d_xs(xs), d_px(probe_x), d_pn(probe_nom);
  DeviceArray<Control> d_us(us), d_fb(probe_x.size());
  DeviceArray<int> d_ok(std::vector<int>{-1});
  provider_update_kernel<<<1, 1>>>(gpu.view(), d_xs.data(), d_us.data(), T, d_ok.data(), d_px.data(), d_pn.data(),
                                   static_cast<int>(probe_x.size()), d_fb.data());
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  GainComparison r;
  r.ok = d_ok.download()[0];
  gain_errors(gpu.gains(), cpu.gains(), r.schedule, r.per_step);
  const auto fb_gpu = d_fb.download();
  const auto fb = cpu.feedback();
  std::vector<Control> fb_cpu;
  for (std::size_t i = 0; i < probe_x.size(); ++i) fb_cpu.push_back(fb((7 * static_cast<int>(i)) % T, probe_x[i], probe_nom[i], us[0]));
  r.feedback = rel_err(flatten(fb_gpu), flatten(fb_cpu), 1e-3);
  return r;
}

// A circular track of radius R and half width w on a node grid (CostMap's layout and semantics).
struct CircleTrackMap {
  std::vector<float> values, tangent_x, tangent_y;
  int nx = 0, ny = 0;
  double x0 = 0, y0 = 0, resolution = 0.1;

  CircleTrackMap(double R, double w, double res) : resolution(res) {
    const double lo = -(R + w + 3.0), hi = R + w + 3.0;
    x0 = y0 = lo;
    nx = ny = static_cast<int>(std::ceil((hi - lo) / res)) + 1;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const double x = lo + i * res, y = lo + j * res, r = std::hypot(x, y), d = std::abs(r - R);
        values.push_back(static_cast<float>(std::min(d / w, 1.0)));
        const bool near = d <= w + res && r > 0;  // counter-clockwise driving direction
        tangent_x.push_back(near ? static_cast<float>(-y / r) : 0.0f);
        tangent_y.push_back(near ? static_cast<float>(x / r) : 0.0f);
      }
  }
  template <class S>
  CostMapView<S> view(const float* v, const float* tx, const float* ty) const {
    CostMapView<S> m;
    m.data = v;
    m.tangent_x = tx;
    m.tangent_y = ty;
    m.nx = nx;
    m.ny = ny;
    m.x0 = S(x0);
    m.y0 = S(y0);
    m.inv_resolution = S(1.0 / resolution);
    return m;
  }
};

// The circle map uploaded to device memory, and the racing cost reading it (host or device copy).
struct DeviceCircleTrackMap {
  CircleTrackMap map;
  rc::DeviceBuffer<float> values, tangent_x, tangent_y;

  DeviceCircleTrackMap(double R, double w, double res)
      : map(R, w, res), values(map.values.size()), tangent_x(map.tangent_x.size()), tangent_y(map.tangent_y.size()) {
    upload(values, map.values);
    upload(tangent_x, map.tangent_x);
    upload(tangent_y, map.tangent_y);
  }
  /// The robust or standard AutorallyCost at `target_speed` on the device copy (or the host copy).
  AutorallyCost<float> cost(float target_speed, bool robust, bool on_device = true) const {
    AutorallyCost<float> c;
    c.map = on_device ? map.view<float>(values.data(), tangent_x.data(), tangent_y.data())
                      : map.view<float>(map.values.data(), map.tangent_x.data(), map.tangent_y.data());
    c.p.target_speed = target_speed;
    c.robust = robust;
    return c;
  }

 private:
  static void upload(rc::DeviceBuffer<float>& d, const std::vector<float>& h) {
    REQUIRE(cudaMemcpy(d.data(), h.data(), sizeof(float) * h.size(), cudaMemcpyHostToDevice) == cudaSuccess);
  }
};

rmppi::Settings<float, 2> race_settings() {
  rmppi::Settings<float, 2> s;  // the GPU defaults of the racing program (kGpuSamplerDefaults)
  s.samples = test_samples(2048);
  s.horizon = 100;
  s.lambda = 8.0f;
  s.alpha = 30000.0f;
  s.sigma = Mat<float, 2, 2>::Zero();
  s.sigma(0, 0) = 0.275f * 0.275f;
  s.sigma(1, 1) = 0.3f * 0.3f;
  s.seed = 7;
  s.threads = 2;
  return s;
}

/// One GpuMppi step against one CPU Mppi step (float both) from three states of a closed loop on
/// the circular track; before each step the GPU gets the CPU's control sequence.
template <class M>
void compare_mppi(const M& model, const std::string& what) {
  const DeviceCircleTrackMap track(10.0, 2.0, 0.1);
  const AutorallyCost<float> host_cost = track.cost(8.0f, true, false), dev_cost = track.cost(8.0f, true);
  const auto st = race_settings();
  rmppi::Mppi<M, AutorallyCost<float>> cpu(model, host_cost, st);
  rc::GpuMppi<M, AutorallyCost<float>> gpu(model, dev_cost, st);
  typename M::State x;
  x << 10.0f, 0.0f, 1.5707963f, 0.0f, 7.0f, 0.0f, 0.7f;  // on the centre line, counter-clockwise
  double costs = 0, fe = 0, seq = 0, u = 0;
  for (int k = 0; k < 3; ++k) {
    gpu.set_control_sequence(cpu.control_sequence());
    const auto rc_ = cpu.step(x);
    const auto rg = gpu.step(x);
    costs = std::max(costs, rel_err(gpu.last_costs(), cpu.last_costs()));
    fe = std::max(fe, std::abs(double(rg.free_energy_real) - double(rc_.free_energy_real)) /
                          std::max(1.0, std::abs(double(rc_.free_energy_real))));
    seq = std::max(seq, rel_err(flatten(gpu.control_sequence()), flatten(cpu.control_sequence()), 1e-3));
    u = std::max(u, rel_err(flatten(std::vector<typename M::Control>{rg.u_applied}),
                            flatten(std::vector<typename M::Control>{rc_.u_applied}), 1e-3));
    x = model.step(x, rc_.u_applied);
  }
  WARN(what << ": worst relative errors: costs " << costs << ", free energy " << fe << ", U " << seq << ", u " << u);
  CHECK(costs <= 1e-4);
  CHECK(fe <= 1e-4);
  // The weights exp(-(S - min S) / lambda) turn the cost rounding (absolute ~1e-3 on costs of
  // ~1e4 in float) into ~1e-4 relative changes of the weights: U and u agree to 1e-2.
  CHECK(seq <= 1e-2);
  CHECK(u <= 1e-2);
  CHECK(gpu.iteration() == 3);
}

}  // namespace

TEST_CASE("GPU LQR provider: gains equal the CPU provider's in double (one implementation)", "[racing][gpu]") {
  auto run = [](const auto& m, const std::string& what) {
    using M = std::decay_t<decltype(m)>;
    std::vector<typename M::State> xs;
    std::vector<typename M::Control> us;
    nominal_trajectory(m, 100, xs, us);
    const auto r = compare_providers(m, program_weights(), xs, us);
    WARN("LQR gains, " << what << ", double: schedule " << r.schedule << ", per step " << r.per_step << ", feedback "
                       << r.feedback);
    CHECK(r.ok == 1);
    CHECK(r.schedule <= 1e-8);
    CHECK(r.feedback <= 1e-8);
  };
  run(analytic_model<double>(), "analytic");
  run(test_network(), "network");
}

TEST_CASE("GPU LQR provider: gains equal the CPU provider's in float", "[racing][gpu]") {
  auto run = [](const auto& m, const std::string& what) {
    using M = std::decay_t<decltype(m)>;
    std::vector<typename M::State> xs;
    std::vector<typename M::Control> us;
    nominal_trajectory(m, 50, xs, us);
    auto w = program_weights();
    w.state_step = w.control_step = 3e-2;  // rounding noise of the differences ~1e-4 (header comment)
    const auto r = compare_providers(m, w, xs, us);
    WARN("LQR gains, " << what << ", float, steps 3e-2: schedule " << r.schedule << ", per step " << r.per_step
                       << ", feedback " << r.feedback);
    CHECK(r.ok == 1);
    CHECK(r.schedule <= 1e-3);
    CHECK(r.feedback <= 1e-3);
    const auto r0 = compare_providers(m, program_weights(), xs, us);
    WARN("LQR gains, " << what << ", float, the program's steps 1e-3: schedule " << r0.schedule << ", per step "
                       << r0.per_step << ", feedback " << r0.feedback);
    CHECK(r0.ok == 1);
    CHECK(r0.schedule <= 2e-2);  // the float rounding noise of the central differences (header comment)
  };
  run(analytic_model<float>(), "analytic");
  run(test_network().cast<float>(), "network");
}

TEST_CASE("GPU LQR provider: a non-finite nominal trajectory gives zero gains, as on the CPU", "[racing][gpu]") {
  using M = AutorallyPlant<float>;
  const M m = analytic_model<float>();
  std::vector<M::State> xs;
  std::vector<M::Control> us;
  const int T = 30;
  nominal_trajectory(m, T, xs, us);
  xs[11](4) = std::numeric_limits<float>::quiet_NaN();
  LqrTrackingProvider<M> cpu(m, program_weights());
  cpu.update(xs.data(), us.data(), T);
  for (const auto& g : cpu.gains()) REQUIRE(g.isZero(0.0f));
  auto gpu = GpuLqrTrackingProvider<M>::like(cpu);
  gpu.allocate(T);
  // First a finite pass (non-zero gains on the device), then the NaN pass must zero them again.
  std::vector<M::State> good;
  std::vector<M::Control> good_us;
  nominal_trajectory(m, T, good, good_us);
  DeviceArray<M::State> d_good(good), d_bad(xs), d_probe(std::vector<M::State>{good[0]});
  DeviceArray<M::Control> d_us(good_us), d_fb(1);
  DeviceArray<int> d_ok(std::vector<int>{-1});
  provider_update_kernel<<<1, 1>>>(gpu.view(), d_good.data(), d_us.data(), T, d_ok.data(), d_probe.data(), d_probe.data(), 1,
                                   d_fb.data());
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  double norm = 0;
  for (const auto& g : gpu.gains()) norm = std::max(norm, double(g.cwiseAbs().maxCoeff()));
  CHECK(norm > 0.01);
  provider_update_kernel<<<1, 1>>>(gpu.view(), d_bad.data(), d_us.data(), T, d_ok.data(), d_probe.data(), d_probe.data(), 1,
                                   d_fb.data());
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  CHECK(d_ok.download()[0] == 1);  // as the CPU provider: the controller goes on without feedback
  for (const auto& g : gpu.gains()) CHECK(g.isZero(0.0f));
  // A horizon other than the allocated one is a caller's bug: reported, not written out of bounds.
  provider_update_kernel<<<1, 1>>>(gpu.view(), d_good.data(), d_us.data(), T - 1, d_ok.data(), d_probe.data(), d_probe.data(),
                                   1, d_fb.data());
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  CHECK(d_ok.download()[0] == 0);
  auto bad = program_weights();
  bad.R(1, 1) = -1.0;
  CHECK_THROWS_WITH(GpuLqrTrackingProvider<M>(m, bad), Catch::Contains("R must be positive definite"));
}

TEST_CASE("GpuMppi step equals the CPU Mppi step on the racing models and cost", "[racing][gpu]") {
  compare_mppi(analytic_model<float>(), "MPPI racing, analytic model");
  compare_mppi(test_network().cast<float>(), "MPPI racing, network");
}

TEST_CASE("GPU Tube-MPPI and RMPPI race steps with the GPU LQR provider stay finite", "[racing][gpu]") {
  // Smoke test of the program's GPU controller types (race_gpu.cu) on the circular track: a few
  // closed-loop steps, finite controls and a non-zero gain schedule on the device.
  using M = AutorallyPlant<float>;
  const M m = analytic_model<float>();
  const DeviceCircleTrackMap track(10.0, 2.0, 0.1);
  const AutorallyCost<float> cost = track.cost(8.0f, true);
  auto st = race_settings();
  st.candidate_samples = test_samples(64);
  using Prov = GpuLqrTrackingProvider<M>;
  rc::GpuTubeMppi<M, AutorallyCost<float>, Prov> tube(m, cost, st, Prov(m, program_weights()));
  rc::GpuRmppi<M, AutorallyCost<float>, Prov> rmppi_ctrl(m, cost, st, Prov(m, program_weights()));
  M::State x0;
  x0 << 10.0f, 0.0f, 1.5707963f, 0.0f, 7.0f, 0.0f, 0.7f;
  M::State xt = x0, xr = x0;
  for (int k = 0; k < 5; ++k) {
    const auto a = tube.step(xt);
    const auto b = rmppi_ctrl.step(xr);
    REQUIRE(a.u_applied.allFinite());
    REQUIRE(b.u_applied.allFinite());
    xt = m.step(xt, a.u_applied);
    xr = m.step(xr, b.u_applied);
  }
  double norm = 0;
  for (const auto& g : rmppi_ctrl.provider().gains()) norm = std::max(norm, double(g.cwiseAbs().maxCoeff()));
  CHECK(norm > 0.01);
  CHECK(rmppi_ctrl.iteration() == 5);
}

namespace {
template <class View, class X, class U>
__global__ void single_thread_update_kernel(View view, const X* xs, const U* us, int T, int* ok) {
  if (threadIdx.x == 0 && blockIdx.x == 0) *ok = view.update(xs, us, T) ? 1 : 0;
}
template <class View, class X, class U>
__global__ void block_update_kernel(View view, const X* xs, const U* us, int T, int* ok) {
  const bool r = view.update_block(xs, us, T);  // every thread of the block
  if (threadIdx.x == 0) *ok = r ? 1 : 0;
}
}  // namespace

TEST_CASE("GPU LQR provider: the update parallel over the horizon gives the single-thread gains; its time", "[racing][gpu]") {
  // Phase 1 (T x 9 Jacobian columns) in parallel threads, the recursion in one (update_async:
  // two kernels; update_block: one block), against the one-thread update the controllers call.
  using M = NeuralCarModel<float>;
  const M m = test_network().cast<float>();
  const int T = 100;
  std::vector<M::State> xs;
  std::vector<M::Control> us;
  nominal_trajectory(m, T, xs, us);
  LqrTrackingProvider<M> cpu(m, program_weights());
  cpu.update(xs.data(), us.data(), T);
  auto gpu = GpuLqrTrackingProvider<M>::like(cpu);
  gpu.allocate(T);
  DeviceArray<M::State> d_xs(xs);
  DeviceArray<M::Control> d_us(us);
  DeviceArray<int> d_ok(std::vector<int>{-1});
  double schedule = 0, per_step = 0;
  single_thread_update_kernel<<<1, 1>>>(gpu.view(), d_xs.data(), d_us.data(), T, d_ok.data());
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  REQUIRE(d_ok.download()[0] == 1);
  const auto single = gpu.gains();
  gpu.update_async(d_xs.data(), d_us.data(), T);
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  gain_errors(gpu.gains(), single, schedule, per_step);
  CHECK(schedule <= 1e-6);
  block_update_kernel<<<1, 128>>>(gpu.view(), d_xs.data(), d_us.data(), T, d_ok.data());
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  CHECK(d_ok.download()[0] == 1);
  gain_errors(gpu.gains(), single, schedule, per_step);
  CHECK(schedule <= 1e-6);
  gain_errors(single, cpu.gains(), schedule, per_step);
  CHECK(schedule <= 2e-2);  // float rounding noise of the differences (the float test above)
  // Times per update (medians of 15 after a warm-up), reported, not checked (a test is no benchmark).
  cudaEvent_t e0, e1;
  REQUIRE(cudaEventCreate(&e0) == cudaSuccess);
  REQUIRE(cudaEventCreate(&e1) == cudaSuccess);
  auto median_ms = [&](auto&& launch) {
    std::vector<float> ms;
    for (int rep = 0; rep < 16; ++rep) {
      cudaEventRecord(e0);
      launch();
      cudaEventRecord(e1);
      cudaEventSynchronize(e1);
      float t = 0;
      cudaEventElapsedTime(&t, e0, e1);
      if (rep > 0) ms.push_back(t);
    }
    std::sort(ms.begin(), ms.end());
    return ms[ms.size() / 2];
  };
  const float t_single = median_ms([&] { single_thread_update_kernel<<<1, 1>>>(gpu.view(), d_xs.data(), d_us.data(), T, d_ok.data()); });
  const float t_block = median_ms([&] { block_update_kernel<<<1, 256>>>(gpu.view(), d_xs.data(), d_us.data(), T, d_ok.data()); });
  const float t_async = median_ms([&] { gpu.update_async(d_xs.data(), d_us.data(), T); });
  WARN("LQR update, network model, T = " << T << ": one thread " << t_single << " ms, one block of 256 " << t_block
                                         << " ms, update_async (900 threads + recursion) " << t_async << " ms");
  cudaEventDestroy(e0);
  cudaEventDestroy(e1);
}
