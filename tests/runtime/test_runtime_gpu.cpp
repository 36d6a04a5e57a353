// The run-time GPU controllers against the run-time CPU controllers (which test_runtime ties to the
// compiled templates): with the same settings and seed, every algorithm x feedback must give the
// same controls, nominal states, free energies and sequences (double on both back ends; the GPU
// sums in another order, so agreement is to rounding, not bit for bit). Also the strong guarantee
// of a refused step on the GPU. Skipped (ctest "Skipped", with the reason) without a CUDA device.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <string>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/runtime/controller.hpp"
#include "ccmkit/runtime/system.hpp"

using namespace ccmkit;

namespace {

double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(1.0, b.norm());
}
double rel(double a, double b) { return std::abs(a - b) / std::max(1.0, std::abs(b)); }

struct Case {
  std::string system;
  runtime::Algorithm algorithm;
  runtime::FeedbackType feedback;
};

}  // namespace

TEST_CASE("GPU run-time controllers reproduce the CPU ones (every algorithm x feedback)", "[runtime][gpu]") {
  REQUIRE(runtime::backend_available(runtime::Backend::Gpu));
  using A = runtime::Algorithm;
  using F = runtime::FeedbackType;
  const Case cases[] = {{"double_integrator", A::Mppi, F::None},      {"double_integrator", A::TubeMppi, F::None},
                        {"double_integrator", A::TubeMppi, F::Ilqg},  {"double_integrator", A::Rmppi, F::Ilqg},
                        {"double_integrator", A::Rmppi, F::Ccm},      {"manchester3", A::Mppi, F::None},
                        {"manchester3", A::TubeMppi, F::Ccm},         {"manchester3", A::Rmppi, F::None},
                        {"manchester3", A::Rmppi, F::Ilqg},           {"manchester3", A::Rmppi, F::Ccm}};
  double worst = 0;
  for (const Case& c : cases) {
    const auto sys = runtime::make_system(c.system);
    const int nx = sys->nx();
    runtime::ControllerSettings st;
    st.samples = 256;
    st.horizon = 20;
    st.candidate_samples = 32;
    st.dt = 0.05;
    st.seed = 11;
    st.lambda = 0.5;
    runtime::QuadraticCost cost;
    cost.Q = Eigen::MatrixXd::Identity(nx, nx) * 4.0;
    cost.Qf = Eigen::MatrixXd::Identity(nx, nx);
    // A moving reference in one case per system: the GPU keeps it in device memory.
    if (c.algorithm == A::Mppi)
      for (int t = 0; t < 40; ++t) cost.reference.push_back(Eigen::VectorXd::Constant(nx, 0.01 * t));
    runtime::FeedbackSpec fb;
    fb.type = c.feedback;
    if (c.feedback == F::Ccm)
      fb.metric = std::make_shared<const ccm::MetricFileData>(
          ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/" + c.system + ".json"));
    auto cpu = runtime::make_controller(c.algorithm, runtime::Backend::Cpu, *sys, cost, fb, st);
    auto gpu = runtime::make_controller(c.algorithm, runtime::Backend::Gpu, *sys, cost, fb, st);
    INFO(c.system << " " << runtime::to_string(c.algorithm) << " " << runtime::to_string(c.feedback));
    CHECK(gpu->info().ccm_capacity == (c.feedback == F::Ccm ? runtime::kGpuCcmCapacity : 0));
    Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(nx, 0.8, -0.4);
    for (int k = 0; k < 6; ++k) {
      const auto a = cpu->step(x);
      const auto b = gpu->step(x);
      const double e = std::max({rel(b.u_applied, a.u_applied), rel(b.x_nominal, a.x_nominal),
                                 rel(b.free_energy_real, a.free_energy_real),
                                 rel(b.free_energy_nominal, a.free_energy_nominal),
                                 rel(gpu->control_sequence(), cpu->control_sequence())});
      worst = std::max(worst, e);
      CHECK(e < 1e-8);
      CHECK(b.candidate == a.candidate);
      CHECK(b.nominal_reset == a.nominal_reset);
      if (a.u_nominal.size() > 0) CHECK(rel(b.u_nominal, a.u_nominal) < 1e-8);
      // Next state: the Euler model under the applied control plus a small push.
      x = x + st.dt * (sys->f(x) + sys->B(x) * a.u_applied);
      x(0) += 0.02;
    }
    CHECK(gpu->iteration() == 6);
    // reset reproduces the first step on both back ends.
    cpu->reset();
    gpu->reset();
    const Eigen::VectorXd x0 = Eigen::VectorXd::LinSpaced(nx, 0.8, -0.4);
    CHECK(rel(gpu->step(x0).u_applied, cpu->step(x0).u_applied) < 1e-8);
  }
  WARN("worst relative GPU-CPU difference over the run-time cases: " << worst);
}

TEST_CASE("GPU run-time controller: a refused step leaves it as before", "[runtime][gpu]") {
  const auto sys = runtime::make_system("manchester3");
  runtime::ControllerSettings st;
  st.samples = 128;
  st.horizon = 15;
  st.candidate_samples = 16;
  runtime::FeedbackSpec fb;
  fb.type = runtime::FeedbackType::Ilqg;
  auto gpu = runtime::make_controller(runtime::Algorithm::Rmppi, runtime::Backend::Gpu, *sys, {}, fb, st);
  const Eigen::Vector3d x(1, -1, 0.5);
  (void)gpu->step(x);
  const Eigen::MatrixXd U = gpu->control_sequence();
  const Eigen::VectorXd xn = gpu->nominal_state();
  CHECK_THROWS_AS(gpu->step(Eigen::Vector3d(NAN, 0, 0)), std::invalid_argument);
  CHECK_THROWS_AS(gpu->step(Eigen::Vector2d(0, 0)), std::invalid_argument);
  CHECK(gpu->iteration() == 1);
  CHECK((gpu->control_sequence() - U).norm() == 0.0);
  CHECK((gpu->nominal_state() - xn).norm() == 0.0);
  // The next step equals that of a twin that never saw the refused calls.
  auto twin = runtime::make_controller(runtime::Algorithm::Rmppi, runtime::Backend::Gpu, *sys, {}, fb, st);
  (void)twin->step(x);
  CHECK((gpu->step(x).u_applied - twin->step(x).u_applied).norm() == 0.0);
}
