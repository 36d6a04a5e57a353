#pragma once
// A 1/5-scale rally car (AutoRally-like) as a dynamic single-track ("bicycle") model with
// Pacejka magic-formula tyres, a friction-circle limited rear drive and a first-order roll mode.
// It is the simulated plant of the racing benchmark; the controllers use deliberately mismatched
// models (NeuralCarModel, or this same struct with TyreLaw::kLinearSaturated and perturbed
// parameters, see autorally_mismatched_model()).
//
// State (the AutoRally layout, world frame for position, body frame for velocities):
//   x = (px [m], py [m], yaw [rad], roll [rad], vx [m/s], vy [m/s], yaw_rate [rad/s]).
// Control (normalised like AutoRally's servo commands):
//   u = (steering in [-0.99, 0.99] (positive = turn left), throttle in [-0.99, 0.65]); negative
//   throttle is braking (no reverse gear).
//
// Equations (body frame, m mass, Iz yaw inertia, lf/lr axle distances from the centre of mass):
//   vx'  = (Fx_r - Fy_f sin(delta)) / m + vy r - drag
//   vy'  = (Fy_f cos(delta) + Fy_r) / m - vx r + a_push
//   r'   = (lf Fy_f cos(delta) - lr Fy_r) / Iz
//   roll' = (m h a_y + m g h sin(roll) - M_s(roll)) / c_roll,   a_y = (Fy_f cos(delta) + Fy_r) / m,
//   M_s(roll) = M_max tanh(k_roll roll / M_max)  (suspension moment saturating when wheels lift).
// Positive roll is the body leaning to the right, i.e. outwards in a left turn. With the default
// parameters a quasi-static rollover (|roll| passing pi/2) needs about 1.05 g of lateral
// acceleration, just above the tyres' grip (mu = 1), so pushes and friction changes at the grip
// limit can tip the car, as in the paper's simulator. Tyre forces fade with cos(roll) (a car on
// its side has no grip) and a sliding body friction takes over.
// Pacejka lateral force: Fy = D sin(C atan(B a - E (B a - atan(B a)))), D = mu Fz, slip angles
//   a_f = delta - atan2(vy + lf r, vx_eff), a_r = -atan2(vy - lr r, vx_eff),
//   vx_eff = sqrt(vx^2 + v_eps^2) (regularised at standstill).
// Rear-wheel drive: commanded force Fx = throttle * F_drive (or braking throttle * F_brake *
// tanh(vx / v_brake)), saturated smoothly at mu Fz_r; the rear lateral capacity shrinks by the
// friction circle factor sqrt(1 - (Fx_r / mu Fz_r)^2).
// Integration: classical RK4 (or forward Euler) with the control held, `substeps` sub-steps per
// control period dt.
// Lane form: S may be a SIMD batch (one sample per lane, the batched CPU executor): every branch on
// a value of S is a where() (systems/lanes.hpp) and the math goes through lane_math.hpp; for
// scalars the results are bit-identical to the plain ternaries. cast<To>() gives the model in
// scalar To (a lane type, float, double).

#include <cmath>

#include "ccmkit/racing/lane_math.hpp"
#include "ccmkit/systems/config.hpp"

namespace ccmkit {

/// Per-step external disturbance acting on the plant (see notebooks_cpp/racing/disturbances).
template <class S>
struct CarDisturbance {
  S friction_scale = S(1);  // multiplies the tyre friction coefficient (friction patches)
  S lateral_accel = S(0);   // body-frame lateral acceleration [m/s^2] (lateral pushes)
};

enum class TyreLaw { kPacejka, kLinearSaturated };

template <class S>
struct AutorallyPlant {
  using Scalar = S;
  static constexpr int kNX = 7;
  static constexpr int kNU = 2;
  using State = Vec<S, kNX>;
  using Control = Vec<S, kNU>;
  CCMKIT_HD static constexpr const char* name() { return "autorally_plant"; }

  // State indices (AutoRally layout).
  static constexpr int kPx = 0, kPy = 1, kYaw = 2, kRoll = 3, kVx = 4, kVy = 5, kYawRate = 6;
  static constexpr int kSteer = 0, kThrottle = 1;

  S dt = S(0.02);             // control period [s] (50 Hz)
  int substeps = 4;           // integration sub-steps per control period
  bool forward_euler = false;  // sub-step with forward Euler instead of RK4

  // Chassis (1/5-scale AutoRally-like values).
  S mass = S(21.88);            // [kg]
  S yaw_inertia = S(1.12);      // Iz [kg m^2]
  S lf = S(0.34);               // centre of mass to front axle [m]
  S lr = S(0.23);               // centre of mass to rear axle [m]
  S cg_height = S(0.15);        // [m]
  S gravity = S(9.81);          // [m/s^2]
  S max_steer_angle = S(0.38);  // road-wheel angle at steering command 1 [rad]

  // Tyres.
  TyreLaw tyre_law = TyreLaw::kPacejka;
  S mu = S(1.0);                      // friction coefficient (front and rear)
  S pacejka_b_front = S(7.0), pacejka_b_rear = S(7.5);
  S pacejka_c = S(1.4);
  S pacejka_e = S(0.2);
  S slip_speed_eps = S(0.5);  // v_eps of vx_eff [m/s] (keeps the sub-steps stable at standstill)

  // Drive train and resistances.
  S drive_force = S(175.0);    // rear force at throttle 1 before saturation [N]
  S brake_force = S(175.0);    // braking force at throttle -1 [N]
  S brake_speed = S(0.3);      // speed scale of the brake's tanh (no reversing) [m/s]
  S drag_coeff = S(0.43);      // aerodynamic drag: F = drag_coeff vx |vx| [N s^2/m^2]
  S rolling_coeff = S(0.02);   // rolling resistance coefficient (times m g) [-]
  S body_friction = S(0.6);    // sliding friction coefficient of a car lying on its side [-]

  // Roll mode.
  S roll_stiffness = S(258.0);    // k_roll [N m / rad] (about 8 m g h)
  S roll_moment_max = S(47.0);    // M_max [N m]
  S roll_damping = S(18.0);       // c_roll [N m s / rad] (time constant about 0.08 s)

  CCMKIT_HD Control control_lower() const {
    Control r;
    r << S(-0.99), S(-0.99);
    return r;
  }
  CCMKIT_HD Control control_upper() const {
    Control r;
    r << S(0.99), S(0.65);
    return r;
  }
  CCMKIT_HD Control clamp(const Control& u) const { return racing::car_clamp<S, kNU>(u, control_lower(), control_upper()); }

  /// Lateral tyre force [N] for slip angle `alpha` [rad] with peak force `d` [N].
  CCMKIT_HD S lateral_force(S alpha, S b, S d) const {
    using std::sin;
    if (tyre_law == TyreLaw::kLinearSaturated) {  // (a parameter: the same branch in every lane)
      // Same cornering stiffness B C D as the magic formula, clipped at the peak force.
      const S f = b * pacejka_c * d * alpha;
      return where<S>(f > d, d, where<S>(f < -d, S(-d), f));
    }
    const S ba = b * alpha;
    return d * sin(pacejka_c * racing::car_atan(S(ba - pacejka_e * (ba - racing::car_atan(ba)))));
  }

  /// Continuous-time state derivative with the (clamped) control held.
  CCMKIT_HD State derivatives(const State& x, const Control& u_in, const CarDisturbance<S>& dist = {}) const {
    using racing::car_atan2;
    using racing::car_max;
    using racing::car_tanh;
    using std::cos;
    using std::sin;
    using std::sqrt;
    const Control u = clamp(u_in);
    const S yaw = x(kYaw), roll = x(kRoll), vx = x(kVx), vy = x(kVy), r = x(kYawRate);
    const S wheelbase = lf + lr;
    const S delta = u(kSteer) * max_steer_angle;

    // Grip fades as the car tips over (cos(roll), floored at 0).
    const S cr = cos(roll);
    const S grip = car_max(cr, S(0));
    const S mu_eff = mu * dist.friction_scale;
    const S fz_front = mass * gravity * lr / wheelbase;
    const S fz_rear = mass * gravity * lf / wheelbase;
    const S cap_front = mu_eff * fz_front * grip;
    const S cap_rear = mu_eff * fz_rear * grip;

    // Rear drive / brake force, saturated smoothly at the rear friction capacity.
    const S throttle = u(kThrottle);
    const S fx_cmd = where<S>(throttle >= S(0), S(throttle * drive_force), S(throttle * brake_force * car_tanh(S(vx / brake_speed))));
    const S cap_rear_safe = car_max(cap_rear, S(1e-6));
    const S fx_rear = cap_rear_safe * car_tanh(S(fx_cmd / cap_rear_safe));
    const S ratio = fx_rear / cap_rear_safe;
    const S circle = sqrt(car_max(S(S(1) - ratio * ratio), S(0)));

    const S vx_eff = sqrt(vx * vx + slip_speed_eps * slip_speed_eps);
    const S alpha_f = delta - car_atan2(S(vy + lf * r), vx_eff);
    const S alpha_r = -car_atan2(S(vy - lr * r), vx_eff);
    const S fy_front = lateral_force(alpha_f, pacejka_b_front, cap_front);
    const S fy_rear = lateral_force(alpha_r, pacejka_b_rear, cap_rear * circle);

    // Resistances: aerodynamic drag, rolling resistance, body sliding friction when tipped.
    const S speed = sqrt(vx * vx + vy * vy);
    const S resist_x = drag_coeff * vx * racing::car_abs(vx) + rolling_coeff * mass * gravity * grip * car_tanh(S(vx / S(0.1)));
    const S slide = body_friction * mass * gravity * (S(1) - grip);
    const S speed_safe = car_max(speed, S(0.05));
    const S slide_x = slide * vx / speed_safe;
    const S slide_y = slide * vy / speed_safe;

    const S fy_body = fy_front * cos(delta) + fy_rear;
    const S a_y = fy_body / mass;
    const S susp = roll_moment_max * car_tanh(S(roll_stiffness * roll / roll_moment_max));

    State xd;
    xd(kPx) = vx * cos(yaw) - vy * sin(yaw);
    xd(kPy) = vx * sin(yaw) + vy * cos(yaw);
    xd(kYaw) = r;
    xd(kRoll) = (mass * cg_height * (a_y + gravity * sin(roll)) - susp) / roll_damping;
    xd(kVx) = (fx_rear - fy_front * sin(delta) - resist_x - slide_x) / mass + vy * r;
    xd(kVy) = (fy_body - slide_y) / mass - vx * r + dist.lateral_accel;
    xd(kYawRate) = (lf * fy_front * cos(delta) - lr * fy_rear) / yaw_inertia - (S(1) - grip) * S(2) * r;
    return xd;
  }

  /// One control period dt: RK4 (or Euler) sub-steps of derivatives() with the clamped control held.
  CCMKIT_HD State step(const State& x, const Control& u, const CarDisturbance<S>& dist) const {
    const int n = substeps > 0 ? substeps : 1;
    const S h = dt / S(n);
    State xs = x;
    for (int i = 0; i < n; ++i) {
      if (forward_euler) {
        xs += h * derivatives(xs, u, dist);
        continue;
      }
      const State k1 = derivatives(xs, u, dist);
      const State k2 = derivatives(State(xs + S(0.5) * h * k1), u, dist);
      const State k3 = derivatives(State(xs + S(0.5) * h * k2), u, dist);
      const State k4 = derivatives(State(xs + h * k3), u, dist);
      xs += (h / S(6)) * (k1 + S(2) * k2 + S(2) * k3 + k4);
    }
    return xs;
  }
  CCMKIT_HD State step(const State& x, const Control& u) const { return step(x, u, CarDisturbance<S>{}); }

  /// Slip angle atan(vy / |vx|) [rad] of a state (|vx| floored at 0.1 m/s).
  CCMKIT_HD static S slip_angle(const State& x) {
    const S avx = racing::car_abs(x(kVx));
    return racing::car_atan(S(x(kVy) / racing::car_max(avx, S(0.1))));
  }

  /// The same model in scalar To (float, double, or a lane type); every field is copied.
  template <class To>
  AutorallyPlant<To> cast() const {
    AutorallyPlant<To> m;
    m.dt = To(dt);
    m.substeps = substeps;
    m.forward_euler = forward_euler;
    m.mass = To(mass);
    m.yaw_inertia = To(yaw_inertia);
    m.lf = To(lf);
    m.lr = To(lr);
    m.cg_height = To(cg_height);
    m.gravity = To(gravity);
    m.max_steer_angle = To(max_steer_angle);
    m.tyre_law = tyre_law;
    m.mu = To(mu);
    m.pacejka_b_front = To(pacejka_b_front);
    m.pacejka_b_rear = To(pacejka_b_rear);
    m.pacejka_c = To(pacejka_c);
    m.pacejka_e = To(pacejka_e);
    m.slip_speed_eps = To(slip_speed_eps);
    m.drive_force = To(drive_force);
    m.brake_force = To(brake_force);
    m.brake_speed = To(brake_speed);
    m.drag_coeff = To(drag_coeff);
    m.rolling_coeff = To(rolling_coeff);
    m.body_friction = To(body_friction);
    m.roll_stiffness = To(roll_stiffness);
    m.roll_moment_max = To(roll_moment_max);
    m.roll_damping = To(roll_damping);
    return m;
  }
};

/// The simpler analytic controller model: the same single-track equations with linear tyres
/// clipped at the peak force, a heavier car with more yaw inertia, less grip, softer cornering,
/// more drive force, a stronger slip regularisation and a single RK4 step per control period.
/// The mismatch is deliberate (the paper's learned model "poorly represents" its simulator).
/// (Forward Euler with one step per period is unstable for this model once the car spins at
/// high speed, so the analytic model keeps RK4.)
template <class S>
CCMKIT_HD inline AutorallyPlant<S> autorally_mismatched_model() {
  AutorallyPlant<S> m;
  m.tyre_law = TyreLaw::kLinearSaturated;
  m.substeps = 1;
  m.slip_speed_eps = S(1.0);
  m.mass = S(24.0);
  m.yaw_inertia = S(1.35);
  m.mu = S(0.85);
  m.pacejka_b_front = S(6.0);
  m.pacejka_b_rear = S(6.0);
  m.drive_force = S(190.0);
  m.roll_damping = S(25.0);
  return m;
}

}  // namespace ccmkit
