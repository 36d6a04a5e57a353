#include "ccmkit/offline/polynomial_basis.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>

namespace ccmkit::offline {

MonomialBasis::MonomialBasis(int nx, std::vector<int> vars, int degree, std::vector<double> scale)
    : nx_(nx), degree_(degree), vars_(std::move(vars)), scale_(std::move(scale)) {
  if (nx <= 0) throw std::invalid_argument("MonomialBasis: nx = " + std::to_string(nx) + ", expected > 0");
  if (degree < 0 || degree > 12)
    throw std::invalid_argument("MonomialBasis: degree = " + std::to_string(degree) + ", expected 0..12");
  for (std::size_t a = 0; a < vars_.size(); ++a) {
    if (vars_[a] < 0 || vars_[a] >= nx)
      throw std::invalid_argument("MonomialBasis: variable index " + std::to_string(vars_[a]) +
                                  " out of range 0.." + std::to_string(nx - 1));
    for (std::size_t b = 0; b < a; ++b)
      if (vars_[a] == vars_[b])
        throw std::invalid_argument("MonomialBasis: variable index " + std::to_string(vars_[a]) + " repeated");
  }
  if (vars_.size() > 16)
    throw std::invalid_argument("MonomialBasis: " + std::to_string(vars_.size()) + " variables, at most 16 supported");
  if (scale_.empty()) scale_.assign(vars_.size(), 1.0);
  if (scale_.size() != vars_.size())
    throw std::invalid_argument("MonomialBasis: " + std::to_string(scale_.size()) + " scale factors for " +
                                std::to_string(vars_.size()) + " variables");
  for (double s : scale_)
    if (!(s > 0.0) || !std::isfinite(s))
      throw std::invalid_argument("MonomialBasis: scale factor " + std::to_string(s) + ", expected finite > 0");

  const int nv = static_cast<int>(vars_.size());
  std::vector<int> e(static_cast<std::size_t>(nv), 0);
  // Enumerate exponents of total degree exactly d, lexicographically descending in the first var.
  for (int d = 0; d <= (nv == 0 ? 0 : degree); ++d) {
    std::function<void(int, int)> rec = [&](int v, int left) {
      if (v == nv - 1) {
        e[static_cast<std::size_t>(v)] = left;
        exponents_.push_back(e);
        return;
      }
      for (int k = left; k >= 0; --k) {
        e[static_cast<std::size_t>(v)] = k;
        rec(v + 1, left - k);
      }
    };
    if (nv == 0) {
      exponents_.push_back(e);
    } else {
      rec(0, d);
    }
  }
}

bool MonomialBasis::depends_on(int j) const {
  return std::find(vars_.begin(), vars_.end(), j) != vars_.end();
}

namespace {
// z^k for small integer k, with z^0 = 1 (also for z = 0).
inline double ipow(double z, int k) {
  double r = 1.0;
  for (int i = 0; i < k; ++i) r *= z;
  return r;
}
}  // namespace

void MonomialBasis::values(const Eigen::VectorXd& x, Eigen::VectorXd& m) const {
  m.resize(size());
  const std::size_t nv = vars_.size();
  double z[16];
  for (std::size_t v = 0; v < nv && v < 16; ++v) z[v] = x(vars_[v]) / scale_[v];
  for (int i = 0; i < size(); ++i) {
    double p = 1.0;
    const auto& ex = exponents_[static_cast<std::size_t>(i)];
    for (std::size_t v = 0; v < nv; ++v) p *= ipow(z[v], ex[v]);
    m(i) = p;
  }
}

void MonomialBasis::values_and_gradients(const Eigen::VectorXd& x, Eigen::VectorXd& m,
                                         Eigen::MatrixXd& grad) const {
  values(x, m);
  grad.setZero(size(), nx_);
  const std::size_t nv = vars_.size();
  double z[16];
  for (std::size_t v = 0; v < nv && v < 16; ++v) z[v] = x(vars_[v]) / scale_[v];
  for (int i = 0; i < size(); ++i) {
    const auto& ex = exponents_[static_cast<std::size_t>(i)];
    for (std::size_t w = 0; w < nv; ++w) {
      if (ex[w] == 0) continue;
      double p = static_cast<double>(ex[w]) / scale_[w];
      for (std::size_t v = 0; v < nv; ++v) p *= ipow(z[v], v == w ? ex[v] - 1 : ex[v]);
      grad(i, vars_[w]) = p;
    }
  }
}

}  // namespace ccmkit::offline
