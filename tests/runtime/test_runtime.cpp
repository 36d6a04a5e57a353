// ccmkit::runtime against the templates it wraps: the run-time controller must produce exactly the
// controls of the compiled controller it selects (same settings, same counter-based noise), the
// registry must agree with the models, and the CCM capacity dispatch must pick the smallest
// capacity and name the limit when none fits.
#include <catch2/catch.hpp>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/runtime/ccm_feedback.hpp"
#include "ccmkit/runtime/controller.hpp"
#include "ccmkit/runtime/system.hpp"
#include "ccmkit/systems/builtin_systems.hpp"

using namespace ccmkit;

namespace {
ccm::MetricFileData load(const char* name) {
  return ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/" + name);
}
}  // namespace

TEST_CASE("registry: names, sizes and forwarding to the models", "[runtime]") {
  const auto& reg = runtime::system_registry();
  REQUIRE(reg.size() == builtin_system_names().size());
  for (const auto& info : reg) {
    const auto sys = runtime::make_system(info.name);
    CHECK(sys->nx() == info.nx);
    CHECK(sys->nu() == info.nu);
    CHECK(!info.description.empty());
  }
  const auto pvtol = runtime::make_system("pvtol");
  const Pvtol<double> p;
  const Vec<double, 6> x = (Vec<double, 6>() << 1, -2, 0.3, 0.5, -0.2, 0.1).finished();
  CHECK((pvtol->f(x) - p.f(x)).norm() == 0.0);
  CHECK((pvtol->A(x) - p.A(x)).norm() == 0.0);
  CHECK_THROWS_WITH(runtime::make_system("segway"), Catch::Contains("unknown system 'segway', expected one of: double_integrator"));
  CHECK_THROWS_WITH(pvtol->f(Eigen::VectorXd::Zero(5)), Catch::Contains("x has 5 entries, expected 6"));
}

TEST_CASE("run-time RMPPI with CCM feedback equals the compiled controller", "[runtime]") {
  using DI = DoubleIntegrator<double>;
  using Model = DiscretizedSystem<DI, ForwardEuler>;
  using Cost = rmppi::QuadraticTrackingCost<double, 4>;
  const auto data = load("double_integrator.json");
  const auto sys = runtime::make_system("double_integrator");

  runtime::ControllerSettings rs;
  rs.samples = 64;
  rs.horizon = 12;
  rs.candidate_samples = 8;
  rs.dt = 0.05;
  rs.seed = 7;
  runtime::QuadraticCost rc;
  rc.Q = Eigen::Vector4d(10, 10, 1, 1).asDiagonal();
  runtime::FeedbackSpec fb;
  fb.type = runtime::FeedbackType::Ccm;
  fb.metric = std::make_shared<const ccm::MetricFileData>(data);
  auto ctrl = runtime::make_controller(runtime::Algorithm::Rmppi, runtime::Backend::Cpu, *sys, rc, fb, rs);
  CHECK(ctrl->info().ccm_capacity == 4);

  rmppi::Settings<double, 2> s;
  s.samples = 64;
  s.horizon = 12;
  s.candidate_samples = 8;
  s.seed = 7;
  Cost cost;
  cost.Q = rc.Q;
  cost.Qf.setZero();
  const Model model{DI{}, 0.05};
  using Law = ccm::CcmFeedback<DI, 4, 5, 12>;
  const Law law(DI{}, ccm::to_polynomial_metric<double, 4, 4>(data));
  rmppi::Rmppi<Model, Cost, rmppi::FixedFeedback<Law>> ref(model, cost, s, rmppi::FixedFeedback<Law>{law});

  Vec<double, 4> x(1.0, -0.5, 0.0, 0.2);
  for (int k = 0; k < 8; ++k) {
    const auto a = ctrl->step(x);
    const auto b = ref.step(x);
    REQUIRE((a.u_applied - b.u_applied).norm() == 0.0);
    REQUIRE((a.x_nominal - b.x_nominal).norm() == 0.0);
    REQUIRE(a.candidate == b.candidate);
    x = model.step(x, b.u_applied);
  }
  // reset reproduces the first step.
  ctrl->reset();
  rmppi::Rmppi<Model, Cost, rmppi::FixedFeedback<Law>> fresh(model, cost, s, rmppi::FixedFeedback<Law>{law});
  const Vec<double, 4> x0(1.0, -0.5, 0.0, 0.2);
  CHECK((ctrl->step(x0).u_applied - fresh.step(x0).u_applied).norm() == 0.0);
}

TEST_CASE("CCM capacity follows the metric; errors name the limit", "[runtime]") {
  CHECK(runtime::ccm_capacity_for(1) == 4);
  CHECK(runtime::ccm_capacity_for(6) == 16);
  CHECK(runtime::ccm_capacity_for(84) == 84);
  CHECK_THROWS_WITH(runtime::ccm_capacity_for(85), Catch::Contains("largest compiled capacity 84"));
  const auto m3 = load("manchester3.json");
  const runtime::CcmFeedback fb(*runtime::make_system("manchester3"), m3);
  CHECK(fb.capacity() == runtime::ccm_capacity_for(static_cast<int>(m3.exponents.size())));
  // Same k as the fixed-size law at the capacity 16.
  const ccm::CcmFeedback<Manchester3<double>, 16, 5, 12> law(Manchester3<double>{},
                                                           ccm::to_polynomial_metric<double, 3, 16>(m3));
  const Vec<double, 3> x(1, -1, 0.5), xn(0, 0.2, 0);
  const Vec<double, 1> u(0.3);
  CHECK((fb.compute(x, xn, u).k - law.compute(x, xn, u).k).norm() == 0.0);
  CHECK_THROWS_WITH(runtime::CcmFeedback(*runtime::make_system("pvtol"), m3), Catch::Contains("expected 'pvtol'"));
  runtime::FeedbackSpec spec;
  spec.type = runtime::FeedbackType::Ccm;
  std::string why;
  const bool device = runtime::gpu_device_available(&why);
  if (!runtime::backend_available(runtime::Backend::Gpu)) {
    CHECK(!device);
    CHECK(why.find("without CUDA") != std::string::npos);
    CHECK_THROWS_WITH(runtime::make_controller(runtime::Algorithm::Rmppi, runtime::Backend::Gpu,
                                               *runtime::make_system("manchester3"), {}, spec, {}),
                      Catch::Contains("GPU back end not built"));
  } else {
    // The GPU path checks the feedback spec like the CPU path, before touching the device.
    CHECK_THROWS_WITH(runtime::make_controller(runtime::Algorithm::Rmppi, runtime::Backend::Gpu,
                                               *runtime::make_system("manchester3"), {}, spec, {}),
                      Catch::Contains("CCM feedback needs a metric"));
    if (!device) {
      CHECK_THROWS_WITH(runtime::make_controller(runtime::Algorithm::Mppi, runtime::Backend::Gpu,
                                                 *runtime::make_system("manchester3"), {}, {}, {}),
                        Catch::Contains("no usable CUDA device"));
    }
  }
}
