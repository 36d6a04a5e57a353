#include "ccmkit/racing/track.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ccmkit::racing {
namespace {

constexpr double kPi = 3.141592653589793;

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

// Closed-polyline resampling at n points uniformly spaced in arc length.
std::vector<Eigen::Vector2d> resample_closed(const std::vector<Eigen::Vector2d>& pts, int n) {
  const std::size_t m = pts.size();
  std::vector<double> cum(m + 1, 0.0);
  for (std::size_t i = 0; i < m; ++i) cum[i + 1] = cum[i] + (pts[(i + 1) % m] - pts[i]).norm();
  const double total = cum[m];
  std::vector<Eigen::Vector2d> out;
  out.reserve(static_cast<std::size_t>(n));
  std::size_t seg = 0;
  for (int k = 0; k < n; ++k) {
    const double s = total * static_cast<double>(k) / static_cast<double>(n);
    while (seg + 1 < m && cum[seg + 1] <= s) ++seg;
    const double len = cum[seg + 1] - cum[seg];
    const double t = len > 0 ? (s - cum[seg]) / len : 0.0;
    out.push_back(pts[seg] + t * (pts[(seg + 1) % m] - pts[seg]));
  }
  return out;
}

}  // namespace

Track Track::from_polyline(const std::vector<Eigen::Vector2d>& points, double half_width, double spacing) {
  if (points.size() < 8)
    throw std::invalid_argument("Track::from_polyline: need at least 8 points, got " + std::to_string(points.size()));
  if (!(half_width > 0)) throw std::invalid_argument("Track: half_width must be > 0, got " + std::to_string(half_width));
  if (!(spacing > 0)) throw std::invalid_argument("Track: spacing must be > 0, got " + std::to_string(spacing));
  double area2 = 0, perimeter = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& a = points[i];
    const auto& b = points[(i + 1) % points.size()];
    area2 += cross2(a, b);
    perimeter += (b - a).norm();
  }
  if (!(area2 > 0))
    throw std::invalid_argument("Track::from_polyline: polygon must be counter-clockwise (signed area " +
                                std::to_string(0.5 * area2) + ")");
  const int n = std::max(8, static_cast<int>(std::lround(perimeter / spacing)));

  Track t;
  t.half_width_ = half_width;
  t.points_ = resample_closed(points, n);
  const std::size_t m = t.points_.size();
  t.s_.assign(m, 0.0);
  for (std::size_t i = 1; i < m; ++i) t.s_[i] = t.s_[i - 1] + (t.points_[i] - t.points_[i - 1]).norm();
  t.length_ = t.s_[m - 1] + (t.points_[0] - t.points_[m - 1]).norm();
  t.curvature_.assign(m, 0.0);
  for (std::size_t i = 0; i < m; ++i) {
    // Menger curvature of three consecutive points (signed, left turn positive).
    const auto& p0 = t.points_[(i + m - 1) % m];
    const auto& p1 = t.points_[i];
    const auto& p2 = t.points_[(i + 1) % m];
    const double denom = (p1 - p0).norm() * (p2 - p1).norm() * (p2 - p0).norm();
    t.curvature_[i] = denom > 0 ? 2.0 * cross2(p1 - p0, p2 - p1) / denom : 0.0;
  }
  return t;
}

Track Track::generate(const TrackSettings& st) {
  if (!(st.length > 10)) throw std::invalid_argument("Track::generate: length must be > 10 m, got " + std::to_string(st.length));
  if (!(std::abs(st.a2) + std::abs(st.a3) + std::abs(st.a5) < 0.8))
    throw std::invalid_argument("Track::generate: |a2| + |a3| + |a5| must be < 0.8 (r(theta) > 0), got " +
                                std::to_string(std::abs(st.a2) + std::abs(st.a3) + std::abs(st.a5)));
  const int dense = 20000;
  std::vector<Eigen::Vector2d> pts;
  pts.reserve(dense);
  for (int k = 0; k < dense; ++k) {
    const double th = 2.0 * kPi * k / dense;
    const double r = 1.0 + st.a2 * std::cos(2 * th) + st.a3 * std::sin(3 * th + st.phase3) + st.a5 * std::cos(5 * th + st.phase5);
    pts.emplace_back(r * std::cos(th), r * std::sin(th));
  }
  double perimeter = 0;
  for (int k = 0; k < dense; ++k) perimeter += (pts[static_cast<std::size_t>((k + 1) % dense)] - pts[static_cast<std::size_t>(k)]).norm();
  for (auto& p : pts) p *= st.length / perimeter;
  Track t = from_polyline(pts, st.half_width, st.spacing);
  const double rmin = t.min_radius();
  if (!(rmin > st.half_width * 1.5))
    throw std::invalid_argument("Track::generate: smallest radius of curvature " + std::to_string(rmin) +
                                " m must exceed 1.5 x half_width = " + std::to_string(1.5 * st.half_width) + " m");
  return t;
}

double Track::wrap(double s) const {
  double w = std::fmod(s, length_);
  if (w < 0) w += length_;
  if (w >= length_) w -= length_;
  return w;
}

double Track::delta_s(double s_from, double s_to) const {
  double d = std::fmod(s_to - s_from, length_);
  if (d >= 0.5 * length_) d -= length_;
  if (d < -0.5 * length_) d += length_;
  return d;
}

Eigen::Vector2d Track::position(double s) const {
  const double w = wrap(s);
  const std::size_t m = points_.size();
  const std::size_t i = static_cast<std::size_t>(std::upper_bound(s_.begin(), s_.end(), w) - s_.begin()) - 1;
  const std::size_t j = (i + 1) % m;
  const double seg_len = (j == 0 ? length_ : s_[j]) - s_[i];
  const double t = seg_len > 0 ? (w - s_[i]) / seg_len : 0.0;
  return points_[i] + t * (points_[j] - points_[i]);
}

double Track::heading(double s) const {
  const double w = wrap(s);
  const std::size_t m = points_.size();
  const std::size_t i = static_cast<std::size_t>(std::upper_bound(s_.begin(), s_.end(), w) - s_.begin()) - 1;
  const std::size_t j = (i + 1) % m;
  auto tangent = [&](std::size_t k) { return Eigen::Vector2d(points_[(k + 1) % m] - points_[(k + m - 1) % m]).normalized(); };
  const double seg_len = (j == 0 ? length_ : s_[j]) - s_[i];
  const double t = seg_len > 0 ? (w - s_[i]) / seg_len : 0.0;
  const Eigen::Vector2d d = (1 - t) * tangent(i) + t * tangent(j);
  return std::atan2(d.y(), d.x());
}

double Track::curvature(double s) const {
  const double w = wrap(s);
  const std::size_t m = points_.size();
  const std::size_t i = static_cast<std::size_t>(std::upper_bound(s_.begin(), s_.end(), w) - s_.begin()) - 1;
  const std::size_t j = (i + 1) % m;
  const double seg_len = (j == 0 ? length_ : s_[j]) - s_[i];
  const double t = seg_len > 0 ? (w - s_[i]) / seg_len : 0.0;
  return (1 - t) * curvature_[i] + t * curvature_[j];
}

double Track::min_radius() const {
  double kmax = 0;
  for (double k : curvature_) kmax = std::max(kmax, std::abs(k));
  return kmax > 0 ? 1.0 / kmax : std::numeric_limits<double>::infinity();
}

Track::Projection Track::project_segments(const Eigen::Vector2d& p, int first, int count) const {
  const int m = static_cast<int>(points_.size());
  Projection best;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (int c = 0; c < count; ++c) {
    const int i = ((first + c) % m + m) % m;
    const int j = (i + 1) % m;
    const Eigen::Vector2d a = points_[static_cast<std::size_t>(i)];
    const Eigen::Vector2d d = points_[static_cast<std::size_t>(j)] - a;
    const double len2 = d.squaredNorm();
    double t = len2 > 0 ? (p - a).dot(d) / len2 : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    const Eigen::Vector2d q = a + t * d;
    const double d2 = (p - q).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best.s = wrap(s_[static_cast<std::size_t>(i)] + t * std::sqrt(len2));
      best.distance = std::sqrt(d2);
      best.lateral = cross2(d, p - q) >= 0 ? best.distance : -best.distance;
    }
  }
  return best;
}

Track::Projection Track::project(const Eigen::Vector2d& p) const {
  return project_segments(p, 0, static_cast<int>(points_.size()));
}

Track::Projection Track::project_near(const Eigen::Vector2d& p, double s_hint, double window) const {
  const int m = static_cast<int>(points_.size());
  const int half = static_cast<int>(std::ceil(window / spacing())) + 1;
  if (2 * half + 1 >= m) return project(p);
  const int centre = static_cast<int>(std::floor(wrap(s_hint) / spacing()));
  return project_segments(p, centre - half, 2 * half + 1);
}

Eigen::Vector2d Track::lower_corner() const {
  Eigen::Vector2d lo = points_[0];
  for (const auto& p : points_) lo = lo.cwiseMin(p);
  return lo - Eigen::Vector2d::Constant(half_width_);
}

Eigen::Vector2d Track::upper_corner() const {
  Eigen::Vector2d hi = points_[0];
  for (const auto& p : points_) hi = hi.cwiseMax(p);
  return hi + Eigen::Vector2d::Constant(half_width_);
}

}  // namespace ccmkit::racing
