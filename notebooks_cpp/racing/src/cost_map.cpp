#include "ccmkit/racing/cost_map.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ccmkit::racing {

CostMap CostMap::build(const Track& track, const CostMapSettings& st) {
  if (!(st.resolution > 0)) throw std::invalid_argument("CostMap: resolution must be > 0, got " + std::to_string(st.resolution));
  if (!(st.margin >= 0)) throw std::invalid_argument("CostMap: margin must be >= 0, got " + std::to_string(st.margin));
  if (!(st.cap >= 1)) throw std::invalid_argument("CostMap: cap must be >= 1, got " + std::to_string(st.cap));
  CostMap map;
  const Eigen::Vector2d lo = track.lower_corner() - Eigen::Vector2d::Constant(st.margin);
  const Eigen::Vector2d hi = track.upper_corner() + Eigen::Vector2d::Constant(st.margin);
  map.resolution_ = st.resolution;
  map.x0_ = lo.x();
  map.y0_ = lo.y();
  map.nx_ = static_cast<int>(std::ceil((hi.x() - lo.x()) / st.resolution)) + 1;
  map.ny_ = static_cast<int>(std::ceil((hi.y() - lo.y()) / st.resolution)) + 1;
  const double w = track.half_width();
  const double reach = st.cap * w + st.resolution;  // beyond this distance the value is the cap
  std::vector<double> dist(static_cast<std::size_t>(map.nx_) * static_cast<std::size_t>(map.ny_),
                           std::numeric_limits<double>::infinity());
  map.tangent_x_.assign(dist.size(), 0.0f);
  map.tangent_y_.assign(dist.size(), 0.0f);
  // Each segment updates only the nodes within `reach` of it: exact where it matters, O(length).
  const auto& pts = track.points();
  const std::size_t m = pts.size();
  for (std::size_t k = 0; k < m; ++k) {
    const Eigen::Vector2d a = pts[k];
    const Eigen::Vector2d d = pts[(k + 1) % m] - a;
    const double len2 = d.squaredNorm();
    const Eigen::Vector2d dir = len2 > 0 ? Eigen::Vector2d(d / std::sqrt(len2)) : Eigen::Vector2d::Zero();
    const Eigen::Vector2d bmin = a.cwiseMin(a + d) - Eigen::Vector2d::Constant(reach);
    const Eigen::Vector2d bmax = a.cwiseMax(a + d) + Eigen::Vector2d::Constant(reach);
    const int i0 = std::max(0, static_cast<int>(std::floor((bmin.x() - map.x0_) / st.resolution)));
    const int i1 = std::min(map.nx_ - 1, static_cast<int>(std::ceil((bmax.x() - map.x0_) / st.resolution)));
    const int j0 = std::max(0, static_cast<int>(std::floor((bmin.y() - map.y0_) / st.resolution)));
    const int j1 = std::min(map.ny_ - 1, static_cast<int>(std::ceil((bmax.y() - map.y0_) / st.resolution)));
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const Eigen::Vector2d p(map.x0_ + i * st.resolution, map.y0_ + j * st.resolution);
        double t = len2 > 0 ? (p - a).dot(d) / len2 : 0.0;
        t = std::clamp(t, 0.0, 1.0);
        const double dd = (p - (a + t * d)).norm();
        const std::size_t c = static_cast<std::size_t>(j) * static_cast<std::size_t>(map.nx_) + static_cast<std::size_t>(i);
        if (dd < dist[c]) {
          dist[c] = dd;
          map.tangent_x_[c] = static_cast<float>(dir.x());
          map.tangent_y_[c] = static_cast<float>(dir.y());
        }
      }
    }
  }
  map.values_.resize(dist.size());
  for (std::size_t c = 0; c < dist.size(); ++c) map.values_[c] = static_cast<float>(std::min(dist[c] / w, st.cap));
  return map;
}

}  // namespace ccmkit::racing
