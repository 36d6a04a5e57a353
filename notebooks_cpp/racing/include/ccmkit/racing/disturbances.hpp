#pragma once
// Seeded disturbances of the racing plant: friction patches (circular regions of the track where
// the tyre friction coefficient is scaled down, e.g. wet or loose dirt) and lateral pushes (a
// body-frame lateral acceleration held for a short time, e.g. a bump or a gust). They enter the
// plant through ccmkit::CarDisturbance; the controllers' models know nothing of them.

#include <cstdint>
#include <vector>

#include "ccmkit/racing/track.hpp"
#include "ccmkit/racing/autorally_plant.hpp"

namespace ccmkit::racing {

struct FrictionPatch {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 3.0;          // [m]
  double friction_scale = 0.6;  // multiplies mu inside the patch [-]
};

struct LateralPush {
  double t_start = 0;   // [s]
  double duration = 0;  // [s]
  double accel = 0;     // body-frame lateral acceleration, positive to the left [m/s^2]
};

struct DisturbanceSettings {
  int friction_patches = 4;       // patches placed at random arc lengths on the centre line
  double patch_radius = 3.0;      // [m]
  double friction_min = 0.55;     // patch friction scale drawn uniformly in [min, max]
  double friction_max = 0.75;
  double push_rate = 0.1;         // pushes per second (Poisson process)
  double push_duration = 0.3;     // [s]
  double push_accel_min = 3.0;    // |accel| drawn uniformly in [min, max] [m/s^2], random sign
  double push_accel_max = 6.0;
  std::uint64_t seed = 1;
};

class Disturbances {
 public:
  /// Draws patches and pushes (over [0, duration] s) from `settings.seed`; throws
  /// std::invalid_argument on negative counts/rates, non-positive radius/duration or min > max.
  static Disturbances generate(const Track& track, const DisturbanceSettings& settings, double duration);
  /// No disturbance at all.
  static Disturbances none() { return Disturbances{}; }

  /// The disturbance acting at time t [s] on a car at position p.
  CarDisturbance<double> at(double t, const Eigen::Vector2d& p) const;

  const std::vector<FrictionPatch>& patches() const { return patches_; }
  const std::vector<LateralPush>& pushes() const { return pushes_; }
  void add_patch(const FrictionPatch& patch) { patches_.push_back(patch); }
  void add_push(const LateralPush& push) { pushes_.push_back(push); }

 private:
  std::vector<FrictionPatch> patches_;
  std::vector<LateralPush> pushes_;  // sorted by t_start
};

}  // namespace ccmkit::racing
