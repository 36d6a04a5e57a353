#pragma once
// The track cost map: a regular grid holding the normalised distance to the centre line,
//   value = min(distance / half_width, cap),
// so it reads 0 on the centre line and 1 on the boundary (AutoRally's convention; the crash
// threshold 0.65 of the cost then means 65 % of the half width). Values are stored at grid nodes
// (x0 + i res, y0 + j res) as float (what a GPU texture would hold) and read back with bilinear
// interpolation through CostMapView, a trivially copyable non-owning view usable in CCMKIT_HD code.
// Points outside the grid read the value of the nearest edge node (the grid's margin puts every
// edge node off the track, so they read the cap).
// A second pair of channels holds the unit tangent (driving direction) of the closest centre-line
// segment, so costs can tell the driving direction (the distance channel alone is symmetric and a
// slow car could turn round at no cost); nodes farther than cap * half_width from the centre line
// hold a zero tangent.
// Lane form: CostMapView<L> with L a SIMD batch (one sample per lane) clamps with where() and reads
// the four nodes with lane_gather (systems/lanes.hpp); for scalars it computes what the plain
// branches did, bit for bit. cast<To>() gives the view in scalar To (the same grid).

#include <vector>

#include "ccmkit/racing/track.hpp"
#include "ccmkit/systems/config.hpp"
#include "ccmkit/systems/lanes.hpp"

namespace ccmkit::racing {

template <class S>
struct CostMapView {
  const float* data = nullptr;  // row-major: data[j * nx + i] is node (i, j)
  const float* tangent_x = nullptr;  // same layout: driving direction (may be null)
  const float* tangent_y = nullptr;
  int nx = 0, ny = 0;
  S x0 = S(0), y0 = S(0);  // position of node (0, 0) [m]
  S inv_resolution = S(1); // 1 / node spacing [1/m]

  CCMKIT_HD S operator()(S x, S y) const { return interpolate(data, x, y); }

  /// Bilinearly interpolated driving direction (not renormalised); zero without tangent channels.
  CCMKIT_HD void tangent(S x, S y, S& tx, S& ty) const {
    if (tangent_x == nullptr || tangent_y == nullptr) {
      tx = ty = S(0);
      return;
    }
    tx = interpolate(tangent_x, x, y);
    ty = interpolate(tangent_y, x, y);
  }

  CCMKIT_HD S interpolate(const float* grid, S x, S y) const {
    using std::floor;
    S gx = (x - x0) * inv_resolution;
    S gy = (y - y0) * inv_resolution;
    const S gx_max = S(nx - 1), gy_max = S(ny - 1);
    gx = where<S>(gx < S(0), S(0), where<S>(gx > gx_max, gx_max, gx));
    gy = where<S>(gy < S(0), S(0), where<S>(gy > gy_max, gy_max, gy));
    // The cell's corner, clamped to the last full cell (integers, exact in S).
    S fi = floor(gx), fj = floor(gy);
    fi = where<S>(fi > S(nx - 2), S(nx - 2), fi);
    fj = where<S>(fj > S(ny - 2), S(ny - 2), fj);
    const S fx = gx - fi, fy = gy - fj;
    const S v00 = node(grid, fi, fj, 0, 0), v10 = node(grid, fi, fj, 1, 0);
    const S v01 = node(grid, fi, fj, 0, 1), v11 = node(grid, fi, fj, 1, 1);
    return (S(1) - fy) * ((S(1) - fx) * v00 + fx * v10) + fy * ((S(1) - fx) * v01 + fx * v11);
  }

  /// grid at node (i + di, j + dj), i and j integer-valued S.
  CCMKIT_HD S node(const float* grid, const S& i, const S& j, int di, int dj) const {
    if constexpr (lane_width<S> > 1) {
      return lane_gather<S>(grid, lane_index(S((j + S(dj)) * S(nx) + i + S(di))));
    } else {
      const int ii = static_cast<int>(i), jj = static_cast<int>(j);
      return S(grid[(jj + dj) * nx + ii + di]);
    }
  }

  /// The same view in scalar To (the same grid).
  template <class To>
  CostMapView<To> cast() const {
    CostMapView<To> v;
    v.data = data;
    v.tangent_x = tangent_x;
    v.tangent_y = tangent_y;
    v.nx = nx;
    v.ny = ny;
    v.x0 = To(x0);
    v.y0 = To(y0);
    v.inv_resolution = To(inv_resolution);
    return v;
  }
};

struct CostMapSettings {
  double resolution = 0.1;  // node spacing [m]
  double margin = 3.0;      // grid extends this far beyond the track's boundaries [m]
  double cap = 1.0;         // values saturate here (1 = the boundary value)
};

class CostMap {
 public:
  /// Exact distance of every node to the centre-line polyline. Throws std::invalid_argument on a
  /// non-positive resolution, a negative margin or a cap below 1.
  static CostMap build(const Track& track, const CostMapSettings& settings = {});

  template <class S>
  CostMapView<S> view() const {
    CostMapView<S> v;
    v.data = values_.data();
    v.tangent_x = tangent_x_.data();
    v.tangent_y = tangent_y_.data();
    v.nx = nx_;
    v.ny = ny_;
    v.x0 = S(x0_);
    v.y0 = S(y0_);
    v.inv_resolution = S(1.0 / resolution_);
    return v;
  }
  double operator()(double x, double y) const { return view<double>()(x, y); }

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  double resolution() const { return resolution_; }
  double x0() const { return x0_; }
  double y0() const { return y0_; }
  const std::vector<float>& values() const { return values_; }
  const std::vector<float>& tangent_x() const { return tangent_x_; }
  const std::vector<float>& tangent_y() const { return tangent_y_; }

 private:
  std::vector<float> values_, tangent_x_, tangent_y_;
  int nx_ = 0, ny_ = 0;
  double x0_ = 0, y0_ = 0, resolution_ = 1;
};

}  // namespace ccmkit::racing
