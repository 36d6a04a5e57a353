#pragma once
// A closed race track: a smooth counter-clockwise centre line resampled at (nearly) uniform
// arc-length spacing, with a constant half width. Arc length s runs from the start/finish line
// (s = 0) in the driving direction; lateral offsets are positive to the LEFT of the driving
// direction (towards the inside of a counter-clockwise loop).

#include "ccmkit/systems/config.hpp"  // Eigen/Core (with nvcc's Eigen warning handled)
#include <vector>

namespace ccmkit::racing {

/// Settings of the generated track. The centre line is the polar curve
///   r(theta) = 1 + a2 cos(2 theta) + a3 sin(3 theta + phase3) + a5 cos(5 theta + phase5)
/// scaled so that its length equals `length`; the harmonics give straights and corners of
/// different radii (defaults: radii from 8.9 m, left and right bends). Defaults: a 175 m lap (the
/// paper's laps are 173-186 m), 4 m wide.
struct TrackSettings {
  double length = 175.0;      // centre-line length [m]
  double half_width = 2.0;    // distance from the centre line to either boundary [m]
  double a2 = 0.22;           // second harmonic (elongation) [-]
  double a3 = 0.08;           // third harmonic [-]
  double phase3 = 0.6;        // [rad]
  double a5 = 0.025;          // fifth harmonic (small bumps in curvature) [-]
  double phase5 = 1.3;        // [rad]
  double spacing = 0.1;       // arc-length spacing of the stored centre-line points [m]
};

class Track {
 public:
  struct Projection {
    double s = 0;          // arc length of the closest centre-line point [m], in [0, length)
    double lateral = 0;    // signed offset, positive to the left [m]
    double distance = 0;   // |lateral| (distance to the centre line) [m]
  };

  /// Builds the polar track of `settings`; throws std::invalid_argument when a setting is out of
  /// range or the centre line's smallest radius of curvature is not larger than the half width
  /// (the offset boundaries would fold).
  static Track generate(const TrackSettings& settings = {});

  /// Builds a track from a closed, counter-clockwise polyline (first point not repeated at the
  /// end), resampled at `spacing`. Throws std::invalid_argument on fewer than 8 points, a
  /// non-positive half width/spacing or a clockwise polygon.
  static Track from_polyline(const std::vector<Eigen::Vector2d>& points, double half_width, double spacing);

  double length() const { return length_; }
  double half_width() const { return half_width_; }
  double spacing() const { return length_ / static_cast<double>(points_.size()); }
  const std::vector<Eigen::Vector2d>& points() const { return points_; }

  /// Centre-line point, unit tangent heading and signed curvature (left turns positive) at s
  /// (any real s; wrapped into [0, length)), linearly interpolated between stored points.
  Eigen::Vector2d position(double s) const;
  double heading(double s) const;
  double curvature(double s) const;
  /// Smallest |radius of curvature| of the stored centre line [m].
  double min_radius() const;

  /// Closest centre-line point over the whole track (exact over the polyline's segments).
  Projection project(const Eigen::Vector2d& p) const;
  /// Closest point among segments within `window` metres of arc length around `s_hint`
  /// (cheap; use for tracking a moving car whose previous projection is known).
  Projection project_near(const Eigen::Vector2d& p, double s_hint, double window) const;

  /// Wraps s into [0, length).
  double wrap(double s) const;
  /// Signed arc-length difference s_to - s_from wrapped into [-length/2, length/2).
  double delta_s(double s_from, double s_to) const;

  /// Bounding box of the two boundaries.
  Eigen::Vector2d lower_corner() const;
  Eigen::Vector2d upper_corner() const;

 private:
  Projection project_segments(const Eigen::Vector2d& p, int first, int count) const;
  std::vector<Eigen::Vector2d> points_;  // centre line, closed implicitly
  std::vector<double> s_;                // arc length at each point
  std::vector<double> curvature_;        // at each point
  double length_ = 0;
  double half_width_ = 0;
};

}  // namespace ccmkit::racing
