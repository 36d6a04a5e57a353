#include "ccmkit/racing/disturbances.hpp"

#include <random>
#include <stdexcept>
#include <string>

namespace ccmkit::racing {

Disturbances Disturbances::generate(const Track& track, const DisturbanceSettings& st, double duration) {
  if (st.friction_patches < 0)
    throw std::invalid_argument("Disturbances: friction_patches must be >= 0, got " + std::to_string(st.friction_patches));
  if (!(st.patch_radius > 0)) throw std::invalid_argument("Disturbances: patch_radius must be > 0, got " + std::to_string(st.patch_radius));
  if (!(st.friction_min > 0 && st.friction_min <= st.friction_max))
    throw std::invalid_argument("Disturbances: need 0 < friction_min <= friction_max, got " + std::to_string(st.friction_min) +
                                ", " + std::to_string(st.friction_max));
  if (!(st.push_rate >= 0)) throw std::invalid_argument("Disturbances: push_rate must be >= 0, got " + std::to_string(st.push_rate));
  if (!(st.push_duration > 0)) throw std::invalid_argument("Disturbances: push_duration must be > 0, got " + std::to_string(st.push_duration));
  if (!(st.push_accel_min >= 0 && st.push_accel_min <= st.push_accel_max))
    throw std::invalid_argument("Disturbances: need 0 <= push_accel_min <= push_accel_max, got " +
                                std::to_string(st.push_accel_min) + ", " + std::to_string(st.push_accel_max));
  if (!(duration >= 0)) throw std::invalid_argument("Disturbances: duration must be >= 0, got " + std::to_string(duration));
  Disturbances d;
  std::mt19937_64 rng(st.seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int k = 0; k < st.friction_patches; ++k) {
    FrictionPatch p;
    p.centre = track.position(U(rng) * track.length());
    p.radius = st.patch_radius;
    p.friction_scale = st.friction_min + (st.friction_max - st.friction_min) * U(rng);
    d.patches_.push_back(p);
  }
  if (st.push_rate > 0) {
    std::exponential_distribution<double> gap(st.push_rate);
    double t = gap(rng);
    while (t < duration) {
      LateralPush push;
      push.t_start = t;
      push.duration = st.push_duration;
      const double mag = st.push_accel_min + (st.push_accel_max - st.push_accel_min) * U(rng);
      push.accel = U(rng) < 0.5 ? -mag : mag;
      d.pushes_.push_back(push);
      t += st.push_duration + gap(rng);
    }
  }
  return d;
}

CarDisturbance<double> Disturbances::at(double t, const Eigen::Vector2d& p) const {
  CarDisturbance<double> out;
  for (const auto& patch : patches_)
    if ((p - patch.centre).squaredNorm() <= patch.radius * patch.radius) out.friction_scale *= patch.friction_scale;
  for (const auto& push : pushes_)
    if (t >= push.t_start && t < push.t_start + push.duration) out.lateral_accel += push.accel;
  return out;
}

}  // namespace ccmkit::racing
