#include "ccmkit/offline/presets.hpp"

#include "ccmkit/systems/builtin_systems.hpp"

namespace ccmkit::offline {
namespace {

constexpr double kPi = 3.14159265358979323846;

// One overload per built-in system that needs more than the generic defaults; found through the
// registry (visit_builtin_system), so a new system without an overload gets the generic settings
// on its model box. Each states why its metric depends on the states it does.

// A system without a preset: SynthesisSettings' defaults on the model's box (the caller then names
// the metric states).
template <class Sys>
void synthesis_preset(const Sys&, SynthesisSettings&) {}

void synthesis_preset(const DoubleIntegrator<double>&, SynthesisSettings& s) {
  // docs/models.md: constant metrics W = [[a I, b I], [b I, c I]]; C1 does not depend on x.
  s.metric_states = {};
  s.degree = 0;
  s.region_lower = Eigen::VectorXd::Constant(4, -5.0);
  s.region_upper = Eigen::VectorXd::Constant(4, 5.0);
  s.lambda_min = 0.2;
  s.lambda_max = 4.0;
  s.bisection_steps = 6;
}

void synthesis_preset(const Manchester3<double>&, SynthesisSettings& s) {
  // W polynomial in (x1, x2) (x3 is actuated), on the model box |x_i| <= 10 (the published
  // initial states reach (9, 9, 9)).
  s.metric_states = {0, 1};
  s.degree = 2;
  s.region_lower = Eigen::VectorXd::Constant(3, -10.0);
  s.region_upper = Eigen::VectorXd::Constant(3, 10.0);
  s.lambda_min = 0.5;
  s.lambda_max = 1.0;
  s.bisection_steps = 3;
  s.condition_cap = 200.0;
}

void synthesis_preset(const Pvtol<double>&, SynthesisSettings& s) {
  // Published box (Singh et al.): |phi| <= pi/3, |vx| <= 2, |vz| <= 1, |phidot| <= pi/3; W in (phi, vx).
  s.metric_states = {2, 3};
  s.degree = 4;
  s.region_lower.resize(6);
  s.region_upper.resize(6);
  s.region_lower << -10, -10, -kPi / 3, -2, -1, -kPi / 3;
  s.region_upper << 10, 10, kPi / 3, 2, 1, kPi / 3;
  s.condition_cap = 150.0;
  s.lambda_min = 0.3;
  s.lambda_max = 1.2;
  s.bisection_steps = 4;
  s.initial_grid = 5;
  // Mirror symmetry (px, phi, vx, phidot) -> -(px, phi, vx, phidot), u1 <-> u2: f(Sx) = S f(x),
  // S B = B P. It halves the LMI problem (SynthesisSettings::symmetry) without changing its optimum.
  s.symmetry = {-1, 1, -1, -1, 1, -1};
}

void synthesis_preset(const FlexibleLink<double>&, SynthesisSettings& s) {
  // docs/models.md: W polynomial in x1 of degree 2, |x1| <= pi, |x2| <= 5.
  s.metric_states = {0};
  s.degree = 2;
  s.region_lower(0) = -kPi;
  s.region_upper(0) = kPi;
  s.region_lower(1) = -5;
  s.region_upper(1) = 5;
  s.lambda_min = 0.5;
  s.lambda_max = 3.0;
}

void synthesis_preset(const KinematicCar<double>&, SynthesisSettings& s) {
  // theta and v are actuated, so a structurally Killing metric can only depend on (px, py);
  // the conditions do not involve positions, hence a constant metric.
  s.metric_states = {};
  s.degree = 0;
}

void synthesis_preset(const Quadrotor10<double>&, SynthesisSettings& s) {
  // A depends on (tau, roll, pitch) only; W is polynomial in them. They are actuated, so the
  // Killing condition is imposed as equalities (solver sdp): it leaves the (p, v) block of W
  // constant and lets the blocks that touch (tau, angles) vary (the structure of the published
  // quadrotor metrics, whose W also depends on thrust and tilt).
  s.metric_states = {6, 7, 8};
  s.degree = 2;
  s.condition_cap = 1000.0;
  s.lambda_min = 0.5;
  s.lambda_max = 2.0;
  s.bisection_steps = 3;
  s.initial_grid = 4;
  s.bound_grid = 4;
}

void synthesis_preset(const CartPendulum<double>&, SynthesisSettings& s) {
  // B(x) = (0, -cos(theta) / l): W polynomial in (theta, omega). omega is actuated, so C2 is
  // imposed (solver sdp): it keeps W_11 = B_perp^T W B_perp independent of omega.
  s.metric_states = {0, 1};
  s.degree = 2;
  s.condition_cap = 100.0;
  s.lambda_min = 0.5;
  s.lambda_max = 3.0;
  s.bisection_steps = 4;
  s.initial_grid = 7;
  // Mirror symmetry (theta, omega) -> -(theta, omega), a -> -a.
  s.symmetry = {-1, -1};
}

}  // namespace

SynthesisSettings default_synthesis_settings(const std::string& name) {
  const SystemModel model = system_model_by_name(name);  // throws for unknown names
  SynthesisSettings s;
  s.region_lower = model.lower;
  s.region_upper = model.upper;
  visit_offline_system(name, [&](const auto& sys) { synthesis_preset(sys, s); });
  return s;
}

}  // namespace ccmkit::offline
