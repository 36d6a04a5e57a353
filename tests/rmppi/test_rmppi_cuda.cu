// The CUDA back end against the CPU controllers: with the same settings and seed, GPU (float) and
// CPU (double) costs, weights, free energies, applied controls and updated control sequences agree
// to 1e-4 relative over several steps, for MPPI, Tube-MPPI and RMPPI, with iLQG gains (NU = 2 on the
// double integrator, NU = 1 on Manchester-3) and CCM feedback (constant metric on the double
// integrator, the certified polynomial metric on Manchester-3). GPU in double equals the CPU to
// rounding (1e-9), which checks that both run the same algorithm, not only similar ones.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/rmppi/cuda/gpu_controllers.cuh"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "parity.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;
using ccmkit::test::flatten;
using ccmkit::test::flatten1;
using ccmkit::test::rel_err;
using ccmkit::test::scalar_rel;

namespace {

template <class S>
using DIModel = DiscretizedSystem<DoubleIntegrator<S>, ForwardEuler>;
template <class S>
using M3Model = DiscretizedSystem<Manchester3<S>, ForwardEuler>;

/// Worst errors over a run, reported with the test.
struct Worst {
  double costs = 0, weights = 0, free_energy = 0, sequence = 0, control = 0;
  void print(const std::string& what) const {
    WARN(what << ": worst relative errors: costs " << costs << ", weights " << weights << ", free energy " << free_energy
              << ", U " << sequence << ", u " << control);
  }
  void require(double tol) const {
    CHECK(costs <= tol);
    CHECK(weights <= tol);
    CHECK(free_energy <= tol);
    CHECK(sequence <= tol);
    CHECK(control <= tol);
  }
};

/// Sample counts can be lowered for the compute-sanitizer runs (scripts/gpu_run.sh), which slow
/// every kernel down by one or two orders of magnitude: CCMKIT_GPU_TEST_SAMPLES=N.
int test_samples(int n) {
  if (const char* e = std::getenv("CCMKIT_GPU_TEST_SAMPLES")) {
    const int m = std::atoi(e);
    if (m > 0) return std::min(m, n);
  }
  return n;
}

Settings<double, 2> di_settings() {
  Settings<double, 2> s;
  s.samples = test_samples(1024);
  s.horizon = 50;
  s.lambda = 20;
  s.sigma << 0.5, 0.1, 0.1, 0.4;
  s.beta = 0.1;
  s.alpha = 60;
  s.candidates = 9;
  s.candidate_samples = test_samples(64);
  s.control_lower = Vec<double, 2>::Constant(-6);
  s.control_upper = Vec<double, 2>::Constant(6);
  s.seed = 11;
  return s;
}

Settings<double, 1> m3_settings() {
  Settings<double, 1> s;
  s.samples = test_samples(1024);
  s.horizon = 50;
  s.lambda = 5;
  s.sigma(0, 0) = 0.8;
  s.alpha = 30;
  s.candidates = 9;
  s.candidate_samples = test_samples(64);
  s.seed = 5;
  return s;
}

template <class S>
CircleCost<S> circle_cost() {
  CircleCost<S> c;
  c.robust = true;
  return c;
}

template <class S>
QuadraticTrackingCost<S, 3> m3_cost() {
  QuadraticTrackingCost<S, 3> c;
  c.Q = Mat<S, 3, 3>::Identity();
  c.Qf = S(5) * Mat<S, 3, 3>::Identity();
  return c;
}

/// One step's comparisons common to every controller: the applied control, F_MC of the real system
/// and the updated control sequence.
template <class Rc, class Rg, class Cpu, class Gpu>
void compare_step(const Rc& rc, const Rg& rg, const Cpu& cpu, const Gpu& gpu, Worst& w) {
  w.control = std::max(w.control, rel_err(flatten1(rg.u_applied), flatten1(rc.u_applied), 1e-3));
  w.free_energy = std::max(w.free_energy, scalar_rel(rg.free_energy_real, rc.free_energy_real));
  w.sequence = std::max(w.sequence, rel_err(flatten(gpu.control_sequence()), flatten(cpu.control_sequence()), 1e-3));
}

/// Runs `steps` steps of a CPU and a GPU controller from the same states, comparing after each
/// step (compare_step, then `extra(rc, rg, w)` for controller-specific checks); the states follow
/// the CPU's closed loop plus kick(k), a deterministic disturbance.
template <class Cpu, class Gpu, class Extra, class Kick>
Worst run_pair(Cpu& cpu, Gpu& gpu, typename Cpu::State x, int steps, Extra extra, Kick kick) {
  using SG = typename Gpu::S;
  Worst w;
  const auto& model = cpu.model();
  for (int k = 0; k < steps; ++k) {
    const auto rc = cpu.step(x);
    const auto rg = gpu.step(x.template cast<SG>());
    compare_step(rc, rg, cpu, gpu, w);
    extra(rc, rg, w);
    x = model.step(x, rc.u_applied) + kick(k);
  }
  return w;
}

template <class Rc, class Rg>
void compare_nominal_free_energy(const Rc& rc, const Rg& rg, Worst& w) {
  w.free_energy = std::max(w.free_energy, scalar_rel(rg.free_energy_nominal, rc.free_energy_nominal));
}

/// Disturbances: a small smooth one on every step, constant pushes, pushes on odd steps.
template <int NX>
auto smooth_kick() {
  return [](int k) {
    Vec<double, NX> d;
    for (int i = 0; i < NX; ++i) d(i) = 0.02 * std::sin(1.7 * k + i);
    return d;
  };
}
template <int NX>
auto constant_kick(const Vec<double, NX>& d) {
  return [d](int) { return d; };
}
template <int NX>
auto odd_step_kick(const Vec<double, NX>& d) {
  return [d](int k) { return k % 2 ? d : Vec<double, NX>(Vec<double, NX>::Zero()); };
}

// ---- feedback fixtures ----------------------------------------------------------------------

template <class S>
ccm::CcmFeedback<DoubleIntegrator<S>, 1> di_ccm() {
  // The published constant dual metric for lambda = 0.8 (docs/models.md sec. 1), read from the file
  // the offline module certified.
  const auto data = ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/double_integrator.json");
  return ccm::CcmFeedback<DoubleIntegrator<S>, 1>(DoubleIntegrator<S>{}, ccm::to_polynomial_metric<S, 4, 1>(data));
}

template <class S>
ccm::CcmFeedback<Manchester3<S>, 8> m3_ccm() {
  const auto data = ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/manchester3.json");
  ccm::GeodesicSettings g;
  if (sizeof(S) == 4) g.tolerance = 1e-7;
  return ccm::CcmFeedback<Manchester3<S>, 8>(Manchester3<S>{}, ccm::to_polynomial_metric<S, 3, 8>(data), g);
}

template <class Model>
IlqgTrackingFeedback<Model> ilqg_provider(const Model& model, double q, double r) {
  IlqgTrackingFeedback<Model> p;
  p.model = model;
  p.Q = q * decltype(p.Q)::Identity();
  p.R = r * decltype(p.R)::Identity();
  p.Qf = p.Q;
  return p;
}

// ---- comparisons ----------------------------------------------------------------------------

auto compare_rmppi = [](auto& cpu, auto& gpu, Worst& w) {
  std::vector<double> real, nom, open, gap;
  for (const auto& a : cpu.last_augmented_costs()) {
    real.push_back(a.real);
    nom.push_back(a.nominal);
    open.push_back(a.nominal_open_loop);
    gap.push_back(a.likelihood_ratio_gap);
  }
  // The likelihood-ratio gaps are differences of cost sums: compared in absolute terms, relative to
  // the costs they are part of (Lemma 3's G_LR; the same weighted_likelihood_ratio_gap on both).
  double gap_err = 0, cost_scale = 1;
  const auto gg = gpu.last_likelihood_ratio_gaps();
  for (std::size_t n = 0; n < gap.size(); ++n) {
    cost_scale = std::max(cost_scale, std::abs(real[n]));
    gap_err = std::max(gap_err, std::abs(double(gg[n]) - gap[n]));
  }
  const double gpu_weighted_gap = double(gpu.last_likelihood_ratio_gap());
  const double cpu_weighted_gap = weighted_likelihood_ratio_gap(open.data(), gap.data(), int(gap.size()), double(cpu.settings().lambda));
  w.costs = std::max({w.costs, rel_err(gpu.last_real_costs(), real), rel_err(gpu.last_nominal_costs(), nom),
                         rel_err(gpu.last_open_loop_costs(), open), gap_err / cost_scale,
                         std::abs(gpu_weighted_gap - cpu_weighted_gap) / cost_scale});
  w.weights = std::max(w.weights, rel_err(gpu.last_weights(), cpu.last_weights()));  // nominal (mixed) weights
  const auto& p = cpu.last_propagation();
  if (!p.free_energies.empty()) {
    const auto fg = gpu.last_candidate_free_energies();
    for (std::size_t i = 0; i < fg.size(); ++i) w.free_energy = std::max(w.free_energy, scalar_rel(fg[i], p.free_energies[i]));
  }
};

/// RMPPI: the same candidate, then compare_rmppi.
template <class Cpu, class Gpu>
auto rmppi_checks(Cpu& cpu, Gpu& gpu) {
  return [&cpu, &gpu](const auto& rc, const auto& rg, Worst& w) {
    REQUIRE(rc.candidate == rg.candidate);
    compare_rmppi(cpu, gpu, w);
  };
}

/// Tube-MPPI: the same reset decision, both cost arrays, the weights of the system that updated U.
auto compare_tube = [](auto& cpu, auto& gpu, const auto& rc, const auto& rg, Worst& w) {
  REQUIRE(rc.nominal_reset == rg.nominal_reset);
  w.costs = std::max({w.costs, rel_err(gpu.last_costs(), cpu.last_costs()), rel_err(gpu.last_real_costs(), cpu.last_real_costs())});
  w.weights = std::max(w.weights, rel_err(rc.nominal_reset ? gpu.last_real_weights() : gpu.last_nominal_weights(), cpu.last_weights()));
};

}  // namespace

// ---- MPPI -----------------------------------------------------------------------------------

TEMPLATE_TEST_CASE("GPU MPPI reproduces the CPU MPPI (double integrator)", "[rmppi][gpu]", float, double) {
  using S = TestType;
  const auto sd = di_settings();
  DIModel<double> md;
  md.dt = 0.02;
  DIModel<S> mg;
  mg.dt = S(0.02);
  Mppi<DIModel<double>, CircleCost<double>> cpu(md, circle_cost<double>(), sd);
  cuda::GpuMppi<DIModel<S>, CircleCost<S>> gpu(mg, circle_cost<S>(), scalar_cast<S>(sd));
  Vec<double, 4> x0(2.0, 0.0, 0.0, 1.5);
  const Worst w = run_pair(
      cpu, gpu, x0, 4,
      [&](const auto& rc, const auto& rg, Worst& w) {
        compare_nominal_free_energy(rc, rg, w);
        w.costs = std::max(w.costs, rel_err(gpu.last_costs(), cpu.last_costs()));
        w.weights = std::max(w.weights, rel_err(gpu.last_weights(), cpu.last_weights()));
      },
      smooth_kick<4>());
  w.print(sizeof(S) == 4 ? "MPPI float" : "MPPI double");
  w.require(sizeof(S) == 4 ? 1e-4 : 1e-9);
  CHECK(gpu.iteration() == 4);
}

TEST_CASE("GPU MPPI: graph replay equals direct launches; bad input throws", "[rmppi][gpu]") {
  const auto s = scalar_cast<float>(di_settings());
  DIModel<float> m;
  m.dt = 0.02f;
  cuda::GpuSettings direct;
  direct.use_graph = false;
  cuda::GpuMppi<DIModel<float>, CircleCost<float>> a(m, circle_cost<float>(), s), b(m, circle_cost<float>(), s, direct);
  Vec<float, 4> x(2.0f, 0.1f, 0.0f, 1.5f);
  for (int k = 0; k < 3; ++k) {
    const auto ra = a.step(x), rb = b.step(x);
    REQUIRE(ra.u_applied == rb.u_applied);
    REQUIRE(ra.free_energy_real == rb.free_energy_real);
    x = m.step(x, ra.u_applied);
  }
  REQUIRE(a.control_sequence() == b.control_sequence());
  Vec<float, 4> bad = x;
  bad(2) = NAN;
  CHECK_THROWS_WITH(a.step(bad), Catch::Contains("not finite"));
  cuda::GpuSettings odd;
  odd.rollout_block = 48;
  CHECK_THROWS_WITH((cuda::GpuMppi<DIModel<float>, CircleCost<float>>(m, circle_cost<float>(), s, odd)),
                    Catch::Contains("rollout_block = 48"));
}

TEST_CASE("GPU set_settings: same sizes take effect as on the CPU; refused changes change nothing", "[rmppi][gpu]") {
  // A GPU RMPPI whose settings change at iteration 2 against the double CPU RMPPI changed the same
  // way: the steps after the change agree as the parity tests do.
  const auto sd = di_settings();
  DIModel<double> md;
  md.dt = 0.02;
  DIModel<float> mg;
  mg.dt = 0.02f;
  const auto pc = ilqg_provider(md, 10.0, 1.0);
  using CpuP = IlqgTrackingFeedback<DIModel<double>>;
  using GpuP = cuda::GpuIlqgFeedback<DIModel<float>>;
  Rmppi<DIModel<double>, CircleCost<double>, CpuP> cpu(md, circle_cost<double>(), sd, pc);
  cuda::GpuRmppi<DIModel<float>, CircleCost<float>, GpuP> gpu(mg, circle_cost<float>(), scalar_cast<float>(sd),
                                                              GpuP::like(pc, mg));
  Vec<double, 4> x(2.0, 0.0, 0.0, 1.5);
  auto changed = sd.rmppi();
  changed.lambda = 12;
  changed.alpha = 45;
  changed.sigma << 0.6, 0.05, 0.05, 0.3;
  changed.control_upper = Vec<double, 2>::Constant(4);
  changed.seed = 5;
  for (int k = 0; k < 5; ++k) {
    if (k == 2) {
      // Refused first (a size change on the GPU, an invalid value): nothing changes.
      auto resized = scalar_cast<float>(changed);
      resized.horizon += 1;
      const auto U_before = gpu.control_sequence();
      CHECK_THROWS_WITH(gpu.set_settings(resized), Catch::Contains("samples/horizon"));
      auto bad = scalar_cast<float>(changed);
      bad.lambda = -1;
      CHECK_THROWS_WITH(gpu.set_settings(bad), Catch::Contains("lambda"));
      CHECK(gpu.control_sequence() == U_before);
      CHECK(gpu.settings().lambda == float(sd.lambda));
      cpu.set_settings(changed);
      gpu.set_settings(scalar_cast<float>(changed));
      REQUIRE(rel_err(flatten(gpu.control_sequence()), flatten(cpu.control_sequence()), 1e-3) < 1e-4);
    }
    const auto rc = cpu.step(x);
    const auto rg = gpu.step(x.cast<float>());
    INFO("step " << k);
    REQUIRE(rel_err(flatten1(rg.u_applied), flatten1(rc.u_applied), 1e-3) < 1e-3);
    CHECK(scalar_rel(rg.free_energy_real, rc.free_energy_real) < 1e-3);
    CHECK(rg.alpha == float(k >= 2 ? 45 : sd.alpha));
    CHECK((rg.u_applied.array() <= float(k >= 2 ? 4 : 6) + 1e-6f).all());
    x = md.step(x, rc.u_applied);
  }
}

// ---- Tube-MPPI ------------------------------------------------------------------------------

TEMPLATE_TEST_CASE("GPU Tube-MPPI with iLQG gains (NU = 2) reproduces the CPU", "[rmppi][gpu]", float, double) {
  using S = TestType;
  auto sd = di_settings();
  sd.alpha = 5;  // some steps reset the nominal, some do not
  DIModel<double> md;
  md.dt = 0.02;
  DIModel<S> mg;
  mg.dt = S(0.02);
  const auto pc = ilqg_provider(md, 10.0, 1.0);
  using CpuP = IlqgTrackingFeedback<DIModel<double>>;
  using GpuP = cuda::GpuIlqgFeedback<DIModel<S>>;
  TubeMppi<DIModel<double>, CircleCost<double>, CpuP> cpu(md, circle_cost<double>(), sd, pc);
  cuda::GpuTubeMppi<DIModel<S>, CircleCost<S>, GpuP> gpu(mg, circle_cost<S>(), scalar_cast<S>(sd), GpuP::like(pc, mg));
  Vec<double, 4> x0(2.0, 0.0, 0.0, 1.5);
  int resets_cpu = 0, resets_gpu = 0;
  const Worst w = run_pair(
      cpu, gpu, x0, 5,
      [&](const auto& rc, const auto& rg, Worst& w) {
        resets_cpu += rc.nominal_reset;
        resets_gpu += rg.nominal_reset;
        compare_tube(cpu, gpu, rc, rg, w);
        compare_nominal_free_energy(rc, rg, w);
        REQUIRE(rel_err(flatten1(gpu.nominal_state()), flatten1(cpu.nominal_state()), 1e-3) < 1e-4);
      },
      constant_kick<4>(Vec<double, 4>(0.05, -0.03, 0.2, 0.1)));  // pushes the real state off
  w.print(sizeof(S) == 4 ? "Tube-MPPI iLQG float" : "Tube-MPPI iLQG double");
  w.require(sizeof(S) == 4 ? 1e-4 : 1e-9);
  INFO("nominal resets: " << resets_cpu);
  CHECK(resets_gpu == resets_cpu);
}

TEST_CASE("GPU Tube-MPPI with CCM feedback (Manchester-3, NU = 1) reproduces the CPU", "[rmppi][gpu][ccm]") {
  const auto sd = m3_settings();
  M3Model<double> md;
  md.dt = 0.02;
  M3Model<float> mg;
  mg.dt = 0.02f;
  using CpuP = FixedFeedback<ccm::CcmFeedback<Manchester3<double>, 8>>;
  using GpuP = cuda::GpuFixedFeedback<ccm::CcmFeedback<Manchester3<float>, 8>>;
  TubeMppi<M3Model<double>, QuadraticTrackingCost<double, 3>, CpuP> cpu(md, m3_cost<double>(), sd, CpuP{m3_ccm<double>()});
  cuda::GpuTubeMppi<M3Model<float>, QuadraticTrackingCost<float, 3>, GpuP> gpu(mg, m3_cost<float>(), scalar_cast<float>(sd),
                                                                             GpuP{m3_ccm<float>()});
  const Worst w = run_pair(
      cpu, gpu, Vec<double, 3>(1.0, -0.5, 0.8), 4,
      [&](const auto& rc, const auto& rg, Worst& w) { compare_tube(cpu, gpu, rc, rg, w); },
      constant_kick<3>(Vec<double, 3>(0.05, 0.02, -0.04)));
  w.print("Tube-MPPI CCM float");
  w.require(1e-4);
}

// ---- RMPPI ----------------------------------------------------------------------------------

TEMPLATE_TEST_CASE("GPU RMPPI with iLQG gains (NU = 2) reproduces the CPU", "[rmppi][gpu]", float, double) {
  using S = TestType;
  const auto sd = di_settings();
  DIModel<double> md;
  md.dt = 0.02;
  DIModel<S> mg;
  mg.dt = S(0.02);
  const auto pc = ilqg_provider(md, 10.0, 1.0);
  using CpuP = IlqgTrackingFeedback<DIModel<double>>;
  using GpuP = cuda::GpuIlqgFeedback<DIModel<S>>;
  Rmppi<DIModel<double>, CircleCost<double>, CpuP> cpu(md, circle_cost<double>(), sd, pc);
  cuda::GpuRmppi<DIModel<S>, CircleCost<S>, GpuP> gpu(mg, circle_cost<S>(), scalar_cast<S>(sd), GpuP::like(pc, mg));
  Vec<double, 4> x0(2.0, 0.0, 0.0, 1.5);
  std::vector<int> chosen_cpu, chosen_gpu;
  const Worst w = run_pair(
      cpu, gpu, x0, 6,
      [&](const auto& rc, const auto& rg, Worst& w) {
        chosen_cpu.push_back(rc.candidate);
        chosen_gpu.push_back(rg.candidate);
        compare_rmppi(cpu, gpu, w);
        compare_nominal_free_energy(rc, rg, w);
        REQUIRE(rel_err(flatten1(gpu.nominal_state()), flatten1(cpu.nominal_state()), 1e-3) < 1e-4);
        CHECK(scalar_rel(gpu.gamma_estimate(), cpu.gamma_estimate()) < 1e-3);
      },
      odd_step_kick<4>(Vec<double, 4>(0.15, -0.1, 0.6, 0.3)));
  CHECK(chosen_gpu == chosen_cpu);
  w.print(sizeof(S) == 4 ? "RMPPI iLQG float" : "RMPPI iLQG double");
  w.require(sizeof(S) == 4 ? 1e-4 : 1e-9);
}

TEST_CASE("GPU RMPPI with iLQG gains (Manchester-3, NU = 1) reproduces the CPU", "[rmppi][gpu]") {
  const auto sd = m3_settings();
  M3Model<double> md;
  md.dt = 0.02;
  M3Model<float> mg;
  mg.dt = 0.02f;
  const auto pc = ilqg_provider(md, 5.0, 1.0);
  using CpuP = IlqgTrackingFeedback<M3Model<double>>;
  using GpuP = cuda::GpuIlqgFeedback<M3Model<float>>;
  Rmppi<M3Model<double>, QuadraticTrackingCost<double, 3>, CpuP> cpu(md, m3_cost<double>(), sd, pc);
  cuda::GpuRmppi<M3Model<float>, QuadraticTrackingCost<float, 3>, GpuP> gpu(mg, m3_cost<float>(), scalar_cast<float>(sd),
                                                                          GpuP::like(pc, mg));
  const Worst w = run_pair(cpu, gpu, Vec<double, 3>(1.0, -0.5, 0.8), 5, rmppi_checks(cpu, gpu),
                           constant_kick<3>(Vec<double, 3>(0.05, 0.02, -0.04)));
  w.print("RMPPI iLQG Manchester-3 float");
  w.require(1e-4);
}

TEST_CASE("GPU RMPPI with CCM feedback reproduces the CPU (double integrator and Manchester-3)", "[rmppi][gpu][ccm]") {
  SECTION("double integrator, constant metric") {
    const auto sd = di_settings();
    DIModel<double> md;
    md.dt = 0.02;
    DIModel<float> mg;
    mg.dt = 0.02f;
    using CpuP = FixedFeedback<ccm::CcmFeedback<DoubleIntegrator<double>, 1>>;
    using GpuP = cuda::GpuFixedFeedback<ccm::CcmFeedback<DoubleIntegrator<float>, 1>>;
    Rmppi<DIModel<double>, CircleCost<double>, CpuP> cpu(md, circle_cost<double>(), sd, CpuP{di_ccm<double>()});
    cuda::GpuRmppi<DIModel<float>, CircleCost<float>, GpuP> gpu(mg, circle_cost<float>(), scalar_cast<float>(sd),
                                                                GpuP{di_ccm<float>()});
    const Worst w = run_pair(cpu, gpu, Vec<double, 4>(2.0, 0.0, 0.0, 1.5), 5, rmppi_checks(cpu, gpu),
                             odd_step_kick<4>(Vec<double, 4>(0.15, -0.1, 0.6, 0.3)));
    w.print("RMPPI CCM double integrator float");
    w.require(1e-4);
  }
  SECTION("Manchester-3, polynomial metric (a warm-started geodesic per sample and step)") {
    auto sd = m3_settings();
    sd.samples = test_samples(512);
    M3Model<double> md;
    md.dt = 0.02;
    M3Model<float> mg;
    mg.dt = 0.02f;
    using CpuP = FixedFeedback<ccm::CcmFeedback<Manchester3<double>, 8>>;
    using GpuP = cuda::GpuFixedFeedback<ccm::CcmFeedback<Manchester3<float>, 8>>;
    Rmppi<M3Model<double>, QuadraticTrackingCost<double, 3>, CpuP> cpu(md, m3_cost<double>(), sd, CpuP{m3_ccm<double>()});
    cuda::GpuRmppi<M3Model<float>, QuadraticTrackingCost<float, 3>, GpuP> gpu(mg, m3_cost<float>(), scalar_cast<float>(sd),
                                                                            GpuP{m3_ccm<float>()});
    // The same with 8 lanes per sample sharing the geodesic's quadrature nodes.
    cuda::GpuSettings grouped;
    grouped.ccm_group_size = 8;
    cuda::GpuRmppi<M3Model<float>, QuadraticTrackingCost<float, 3>, GpuP> gpu8(
        mg, m3_cost<float>(), scalar_cast<float>(sd), GpuP{m3_ccm<float>()}, grouped);
    Vec<double, 3> x0(1.0, -0.5, 0.8);
    Worst w, w8;
    for (int k = 0; k < 4; ++k) {
      const auto rc = cpu.step(x0);
      const auto rg = gpu.step(x0.cast<float>());
      const auto r8 = gpu8.step(x0.cast<float>());
      compare_step(rc, rg, cpu, gpu, w);
      rmppi_checks(cpu, gpu)(rc, rg, w);
      compare_step(rc, r8, cpu, gpu8, w8);
      rmppi_checks(cpu, gpu8)(rc, r8, w8);
      x0 = md.step(x0, rc.u_applied) + Vec<double, 3>(0.05, 0.02, -0.04);
    }
    w.print("RMPPI CCM Manchester-3 float");
    w.require(1e-4);
    w8.print("RMPPI CCM Manchester-3 float, 8 lanes per sample");
    w8.require(1e-4);
  }
}
