#pragma once
// Lap timing and distance. The start/finish line is the centre-line arc length of the car at
// reset(); progress is the unwrapped arc length travelled along the centre line since then, and
// lap k ends when progress first reaches k * track.length() (crossing times are linearly
// interpolated between samples). Distance is the driven path length (sum of |p_{i+1} - p_i|),
// split at the crossing by the same interpolation. Per-lap speed statistics are over the samples
// (uniform in time) that fall in the lap; speed is |(vx, vy)|.

#include <vector>

#include "ccmkit/racing/track.hpp"
#include "ccmkit/systems/config.hpp"

namespace ccmkit::racing {

struct LapRecord {
  int index = 0;            // 1-based lap number
  double start_time = 0;    // [s]
  double time = 0;          // lap time [s]
  double distance = 0;      // driven distance [m]
  double mean_speed = 0;    // [m/s]
  double speed_std = 0;     // [m/s]
  double top_speed = 0;     // [m/s]
  double max_slip = 0;      // max |atan(vy / |vx|)| [rad]
  int crashes = 0;          // crashes flagged during the lap
  int samples = 0;
};

class LapTimer {
 public:
  explicit LapTimer(const Track& track) : track_(&track) {}

  /// Starts timing: the line is at the projection of (x(0), x(1)); lap 1 starts at time t.
  void reset(double t, const Vec<double, 7>& x);
  /// Adds the sample at time t. `teleported` (a reset of the car after a crash) moves the
  /// progress to the new position without adding driven distance; `crashed` counts a crash in the
  /// current lap. Throws std::logic_error before reset() and std::invalid_argument if t does not
  /// increase.
  void update(double t, const Vec<double, 7>& x, bool crashed = false, bool teleported = false);

  const std::vector<LapRecord>& laps() const { return laps_; }
  double progress() const { return progress_; }  // [m] since reset
  int total_crashes() const { return total_crashes_; }

 private:
  void close_lap(double t_end, double dist_part);
  const Track* track_;
  bool started_ = false;
  double t_prev_ = 0, s_prev_ = 0, progress_ = 0;
  Eigen::Vector2d p_prev_ = Eigen::Vector2d::Zero();
  int total_crashes_ = 0;
  // Accumulators of the lap in progress.
  LapRecord cur_;
  double speed_sum_ = 0, speed_sq_sum_ = 0;
  std::vector<LapRecord> laps_;
};

}  // namespace ccmkit::racing
