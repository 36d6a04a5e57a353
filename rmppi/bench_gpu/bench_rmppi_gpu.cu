// Timings of the CUDA back end (a plain program: the GPU machine has no Google Benchmark).
//
// Each case runs a controller in closed loop (the measured state follows the model under the
// applied control plus a seeded random push every step, so the geodesics and gains keep working),
// discards warm-up steps, and reports the median and 90th percentile of the host wall time of
// step(): one full iteration including the input copy, every kernel and the result copy.
// Usage: bench_rmppi_gpu [--iterations N] [--markdown FILE] [--only diff_drive|diff_drive_nograph [--samples N]]
// --only runs one differential-drive case (default GPU settings, or without the CUDA graph) at one
// sample count (--samples, default all four): short enough to run under Nsight Compute
// (scripts/gpu_run.sh --profile), which times every kernel of the step.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/rmppi/cuda/gpu_controllers.cuh"
#include "ccmkit/examples/diff_drive_benchmark.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {

template <class S>
using DIModel = DiscretizedSystem<DoubleIntegrator<S>, ForwardEuler>;
template <class S>
using M3Model = DiscretizedSystem<Manchester3<S>, ForwardEuler>;

struct Timing {
  std::string name;
  int samples = 0;
  double median_us = 0, p90_us = 0;
};

std::vector<Timing> g_results;
int g_iterations = 300;

template <class Ctrl, class Model, class State>
void time_controller(const std::string& name, int samples, Ctrl& ctrl, const Model& model, State x0, double push,
                     int reset_every) {
  using S = typename Ctrl::S;
  std::mt19937 rng(7);
  std::normal_distribution<double> n01(0, 1);
  const int warmup = 20;
  std::vector<double> t;
  State x = x0;
  for (int i = 0; i < warmup + g_iterations; ++i) {
    const auto a = std::chrono::steady_clock::now();
    const auto r = ctrl.step(x);
    const auto b = std::chrono::steady_clock::now();
    if (i >= warmup) t.push_back(std::chrono::duration<double, std::micro>(b - a).count());
    x = model.step(x, r.u_applied);
    for (int j = 0; j < x.size(); ++j) x(j) += S(push * n01(rng));
    if (reset_every > 0 && (i + 1) % reset_every == 0) x = x0;
  }
  std::sort(t.begin(), t.end());
  Timing r{name, samples, t[t.size() / 2], t[t.size() * 9 / 10]};
  std::printf("%-58s %6d  median %9.1f us  p90 %9.1f us\n", name.c_str(), samples, r.median_us, r.p90_us);
  std::fflush(stdout);
  g_results.push_back(r);
}

template <int NU>
Settings<float, NU> rmppi_settings(int samples) {
  Settings<float, NU> s;
  s.samples = samples;
  s.horizon = 100;
  s.candidates = 9;
  s.candidate_samples = 64;
  s.lambda = 5.0f;
  s.sigma = 0.5f * Mat<float, NU, NU>::Identity();
  s.alpha = 50.0f;
  return s;
}

template <class S>
QuadraticTrackingCost<S, 3> m3_cost() {
  QuadraticTrackingCost<S, 3> c;
  c.Q = Mat<S, 3, 3>::Identity();
  c.Qf = S(5) * Mat<S, 3, 3>::Identity();
  return c;
}

void bench_rmppi(const cuda::GpuSettings& gpu, const std::string& tag, bool with_ccm, int samples) {
  // Manchester-3 regulation: iLQG gains (one thread's Riccati pass along the nominal) and CCM
  // (a warm-started geodesic per sample and step, certified polynomial metric).
  {
    M3Model<float> m;
    m.dt = 0.02f;
    const auto s = rmppi_settings<1>(samples);
    const Vec<float, 3> x0(2.0f, -1.0f, 1.5f);
    cuda::GpuIlqgFeedback<M3Model<float>> p;
    p.model = m;
    p.Q *= 5.0f;
    p.Qf *= 5.0f;
    cuda::GpuRmppi<M3Model<float>, QuadraticTrackingCost<float, 3>, cuda::GpuIlqgFeedback<M3Model<float>>> c(
        m, m3_cost<float>(), s, std::move(p), gpu);
    time_controller("RMPPI Manchester-3, iLQG gains" + tag, samples, c, m, x0, 0.02, 100);
    if (with_ccm) {
      const auto data = ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/manchester3.json");
      ccm::GeodesicSettings g;
      g.tolerance = 1e-6;
      using Ccm = ccm::CcmFeedback<Manchester3<float>, 8>;
      const Ccm fb(Manchester3<float>{}, ccm::to_polynomial_metric<float, 3, 8>(data), g);
      cuda::GpuRmppi<M3Model<float>, QuadraticTrackingCost<float, 3>, cuda::GpuFixedFeedback<Ccm>> cc(
          m, m3_cost<float>(), s, cuda::GpuFixedFeedback<Ccm>{fb}, gpu);
      time_controller("RMPPI Manchester-3, CCM feedback in every rollout" + tag, samples, cc, m, x0, 0.02, 100);
    }
  }
  // Planar double integrator, circle task (robust cost).
  {
    DIModel<float> m;
    m.dt = 0.02f;
    auto s = rmppi_settings<2>(samples);
    s.control_lower = Vec<float, 2>::Constant(-6);
    s.control_upper = Vec<float, 2>::Constant(6);
    CircleCost<float> cost;
    cost.robust = true;
    const Vec<float, 4> x0(2.0f, 0.0f, 0.0f, 1.5f);
    cuda::GpuIlqgFeedback<DIModel<float>> p;
    p.model = m;
    p.Q *= 10.0f;
    p.Qf *= 10.0f;
    cuda::GpuRmppi<DIModel<float>, CircleCost<float>, cuda::GpuIlqgFeedback<DIModel<float>>> c(m, cost, s, std::move(p), gpu);
    time_controller("RMPPI double integrator, iLQG gains" + tag, samples, c, m, x0, 0.01, 0);
    if (with_ccm) {
      const auto data = ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/double_integrator.json");
      using Ccm = ccm::CcmFeedback<DoubleIntegrator<float>, 1>;
      const Ccm fb(DoubleIntegrator<float>{}, ccm::to_polynomial_metric<float, 4, 1>(data));
      cuda::GpuRmppi<DIModel<float>, CircleCost<float>, cuda::GpuFixedFeedback<Ccm>> cc(m, cost, s,
                                                                                      cuda::GpuFixedFeedback<Ccm>{fb}, gpu);
      time_controller("RMPPI double integrator, CCM feedback in every rollout" + tag, samples, cc, m, x0, 0.01, 0);
    }
  }
}

/// The differential-drive MPPI benchmark of docs/models.md sec. 4 (diff_drive_benchmark.hpp): MPPI
/// step time at 128 .. 16384 samples; the cost map lives in device memory.
void bench_diff_drive(const cuda::GpuSettings& gpu, const std::string& tag, int only_samples = 0) {
  const DiffDriveBenchmark<float> b;
  cuda::DeviceBuffer<float> cells(b.cells().size());
  cuda::check(cudaMemcpy(cells.data(), b.cells().data(), sizeof(float) * b.cells().size(), cudaMemcpyHostToDevice),
              "upload cost map");
  auto cost = b.cost();
  cost.map.cells = cells.data();
  for (int n : {128, 2048, 8192, 16384}) {
    if (only_samples > 0 && n != only_samples) continue;
    cuda::GpuMppi<DiffDriveModel<float>, DiffDriveCost<float>> c(b.model(), cost, b.settings(n), gpu);
    time_controller("MPPI differential drive" + tag, n, c, b.model(), b.start(), 0.0, 150);
  }
}

/// The CPU controller on this machine's cores, same problem, for the ratio.
void bench_cpu_rmppi(int samples) {
  M3Model<double> m;
  m.dt = 0.02;
  Settings<double, 1> s;
  s.samples = samples;
  s.horizon = 100;
  s.candidates = 9;
  s.candidate_samples = 64;
  s.lambda = 5;
  s.sigma(0, 0) = 0.5;
  s.alpha = 50;
  s.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  IlqgTrackingFeedback<M3Model<double>> p;
  p.model = m;
  p.Q *= 5;
  p.Qf *= 5;
  Rmppi<M3Model<double>, QuadraticTrackingCost<double, 3>, IlqgTrackingFeedback<M3Model<double>>> c(m, m3_cost<double>(), s, p);
  const int saved = g_iterations;
  g_iterations = std::min(g_iterations, 60);
  time_controller("CPU RMPPI Manchester-3, iLQG gains, " + std::to_string(s.threads) + " threads (double)", samples, c, m,
                  Vec<double, 3>(2.0, -1.0, 1.5), 0.02, 100);
  g_iterations = saved;
}

}  // namespace

int main(int argc, char** argv) {
  std::string markdown, only;
  int only_samples = 0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--iterations") && i + 1 < argc) g_iterations = std::max(10, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--markdown") && i + 1 < argc) markdown = argv[++i];
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc) only = argv[++i];
    else if (!std::strcmp(argv[i], "--samples") && i + 1 < argc) only_samples = std::atoi(argv[++i]);
    else {
      std::fprintf(stderr, "bench_rmppi_gpu: unknown or incomplete argument '%s'\n", argv[i]);
      return 2;
    }
  }
  if (!only.empty() && only != "diff_drive" && only != "diff_drive_nograph") {
    std::fprintf(stderr, "bench_rmppi_gpu: --only '%s', expected diff_drive or diff_drive_nograph\n", only.c_str());
    return 2;
  }
  if (only_samples != 0 && only_samples != 128 && only_samples != 2048 && only_samples != 8192 && only_samples != 16384) {
    std::fprintf(stderr, "bench_rmppi_gpu: --samples %d, expected 128, 2048, 8192 or 16384\n", only_samples);
    return 2;
  }
  std::string why;
  if (!cuda::device_available(&why)) {
    std::printf("SKIPPED: no CUDA device (%s)\n", why.c_str());
    return 0;
  }
  cudaDeviceProp prop{};
  cuda::check(cudaGetDeviceProperties(&prop, 0), "cudaGetDeviceProperties");
  std::printf("device: %s, %d SMs\n", prop.name, prop.multiProcessorCount);
  try {
    cuda::GpuSettings def;
    if (!only.empty()) {
      cuda::GpuSettings g = def;
      g.use_graph = only == "diff_drive";
      bench_diff_drive(g, g.use_graph ? "" : ", no graph", only_samples);
      for (const auto& r : g_results) std::printf("%s | %d | %.1f | %.1f\n", r.name.c_str(), r.samples, r.median_us, r.p90_us);
      return 0;
    }
    bench_diff_drive(def, "");
    for (int b : {32, 128, 256}) {
      cuda::GpuSettings g = def;
      g.rollout_block = b;
      bench_diff_drive(g, ", block " + std::to_string(b));
    }
    {
      cuda::GpuSettings g = def;
      g.use_graph = false;
      bench_diff_drive(g, ", no graph");
    }
    bench_rmppi(def, "", true, 2048);
    for (int g : {4, 8, 16}) {
      cuda::GpuSettings gs = def;
      gs.ccm_group_size = g;
      bench_rmppi(gs, ", " + std::to_string(g) + " lanes per sample", true, 2048);
    }
    for (int b : {32, 128}) {
      cuda::GpuSettings g = def;
      g.rollout_block = b;
      bench_rmppi(g, ", block " + std::to_string(b), true, 2048);
    }
    cuda::GpuSettings nograph = def;
    nograph.use_graph = false;
    bench_rmppi(nograph, ", no graph", false, 2048);
    bench_cpu_rmppi(2048);
  } catch (const std::exception& e) {
    std::printf("FAILED: %s\n", e.what());
    return 1;
  }
  std::ostringstream md;
  md << "| case | samples | median [us] | p90 [us] |\n|---|---:|---:|---:|\n";
  for (const auto& r : g_results) {
    char line[256];
    std::snprintf(line, sizeof line, "| %s | %d | %.1f | %.1f |\n", r.name.c_str(), r.samples, r.median_us, r.p90_us);
    md << line;
  }
  std::printf("\n%s", md.str().c_str());
  if (!markdown.empty()) std::ofstream(markdown) << "device: " << prop.name << "\n\n" << md.str();
  return 0;
}
