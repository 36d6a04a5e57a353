#include "ccmkit/offline/synthesis.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>
#include <random>
#include <stdexcept>
#include <string>

#include "ccm_nlp.hpp"
#include "ccmkit/systems/interrupt.hpp"

namespace ccmkit::offline {
namespace {

/// One progress line (verbosity >= 1): to settings.progress when set, else to stderr.
template <class Write>
void progress_line(const SynthesisSettings& s, Write write) {
  std::ostringstream os;
  write(os);
  if (s.progress) {
    s.progress(os.str());
  } else {
    std::cerr << os.str() << "\n";
  }
}

using detail::tri_index;
using detail::tri_size;

std::string vec_str(const Eigen::VectorXd& v) {
  std::string s = "(";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v(i));
  return s + ")";
}

// Symmetric unit E_ab (a >= b): e_a e_b^T + e_b e_a^T, or e_a e_a^T on the diagonal.
Eigen::MatrixXd sym_unit(int n, int a, int b) {
  Eigen::MatrixXd e = Eigen::MatrixXd::Zero(n, n);
  e(a, b) = 1.0;
  e(b, a) = 1.0;
  return e;
}

// The condition matrix as a linear map of [c; rho] at x, negated and packed (G in ccm_nlp.hpp).
Eigen::MatrixXd condition_map(const SystemModel& model, const MonomialBasis& basis, const MonomialBasis* rho_basis,
                              double lambda, const Eigen::VectorXd& x) {
  const int n = model.nx;
  const int tn = tri_size(n);
  const bool rho_form = rho_basis != nullptr;
  const int msz = rho_form ? n : model.nx - model.nu;
  const int n_coef = basis.size() * tn;
  const int n_rho = rho_form ? rho_basis->size() : 0;
  Eigen::MatrixXd G(tri_size(msz), n_coef + n_rho);
  const Eigen::VectorXd f = model.f(x);
  const Eigen::MatrixXd A = model.A(x);
  const Eigen::MatrixXd Bp = model.annihilator(x);
  Eigen::VectorXd mono;
  Eigen::MatrixXd grad;
  basis.values_and_gradients(x, mono, grad);
  const Eigen::VectorXd dfm = grad * f;
  auto pack_neg = [&](const Eigen::MatrixXd& c, int col) {
    for (int r = 0; r < msz; ++r)
      for (int s = 0; s <= r; ++s) G(tri_index(r, s), col) = -c(r, s);
  };
  for (int i = 0; i < basis.size(); ++i)
    for (int a = 0; a < n; ++a)
      for (int b = 0; b <= a; ++b) {
        const Eigen::MatrixXd E = sym_unit(n, a, b);
        const Eigen::MatrixXd full = (-dfm(i) + 2.0 * lambda * mono(i)) * E + mono(i) * (A * E + E * A.transpose());
        const int col = i * tn + tri_index(a, b);
        if (rho_form)
          pack_neg(full, col);
        else
          pack_neg(Bp.transpose() * full * Bp, col);
      }
  if (rho_form) {
    Eigen::VectorXd rm;
    rho_basis->values(x, rm);
    const Eigen::MatrixXd Bx = model.input_matrix(x);
    const Eigen::MatrixXd BBt = Bx * Bx.transpose();
    for (int j = 0; j < n_rho; ++j) pack_neg(-rm(j) * BBt, n_coef + j);
  }
  // Exact zeros keep the Jacobian sparse; round-off-level entries are dropped too.
  const double tiny = 1e-14 * std::max(1.0, G.cwiseAbs().maxCoeff());
  G = G.unaryExpr([tiny](double v) { return std::abs(v) < tiny ? 0.0 : v; });
  return G;
}

// The Killing condition C2 at x as a linear map of [c; rho]: for every column b_j of B, the packed
// K_j = B_perp^T (d_{b_j} W - (db_j/dx) W - W (db_j/dx)^T) B_perp, stacked (nu * tm rows).
Eigen::MatrixXd killing_map(const SystemModel& model, const MonomialBasis& basis, int n_rho, const Eigen::VectorXd& x) {
  const int n = model.nx;
  const int tn = tri_size(n);
  const int msz = model.nx - model.nu;
  const int tm = tri_size(msz);
  const Eigen::MatrixXd Bx = model.input_matrix(x);
  const Eigen::MatrixXd Bp = model.annihilator(x);
  const std::vector<Eigen::MatrixXd> Db = model.input_column_jacobians(x);
  Eigen::VectorXd mono;
  Eigen::MatrixXd grad;
  basis.values_and_gradients(x, mono, grad);
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(model.nu * tm, basis.size() * tn + n_rho);
  for (int j = 0; j < model.nu; ++j) {
    const Eigen::VectorXd dbm = grad * Bx.col(j);
    const Eigen::MatrixXd& D = Db[static_cast<std::size_t>(j)];
    for (int i = 0; i < basis.size(); ++i)
      for (int a = 0; a < n; ++a)
        for (int b = 0; b <= a; ++b) {
          const Eigen::MatrixXd E = sym_unit(n, a, b);
          const Eigen::MatrixXd k = Bp.transpose() * (dbm(i) * E - mono(i) * (D * E + E * D.transpose())) * Bp;
          for (int r = 0; r < msz; ++r)
            for (int s = 0; s <= r; ++s) K(j * tm + tri_index(r, s), i * tn + tri_index(a, b)) = k(r, s);
        }
  }
  return K;
}

// Largest |entry| of the Killing matrices K_j(x) of a metric (0 when C2 holds exactly).
double killing_violation(const SystemModel& model, const DualMetric& metric, const Eigen::VectorXd& x) {
  const Eigen::MatrixXd Bx = model.input_matrix(x);
  const Eigen::MatrixXd Bp = model.annihilator(x);
  const std::vector<Eigen::MatrixXd> Db = model.input_column_jacobians(x);
  const Eigen::MatrixXd W = metric.W(x);
  const std::vector<Eigen::MatrixXd> dW = metric.W_partials(x);
  double worst = 0.0;
  for (int j = 0; j < model.nu; ++j) {
    Eigen::MatrixXd dbW = Eigen::MatrixXd::Zero(model.nx, model.nx);
    for (int k = 0; k < model.nx; ++k) dbW += dW[static_cast<std::size_t>(k)] * Bx(k, j);
    const Eigen::MatrixXd& D = Db[static_cast<std::size_t>(j)];
    worst = std::max(worst, (Bp.transpose() * (dbW - D * W - W * D.transpose()) * Bp).cwiseAbs().maxCoeff());
  }
  return worst;
}

DualMetric metric_from_vector(const MonomialBasis& basis, const MonomialBasis* rho_basis, const Eigen::VectorXd& z,
                              int nx) {
  DualMetric m;
  m.basis = basis;
  const int tn = tri_size(nx);
  for (int i = 0; i < basis.size(); ++i) {
    Eigen::MatrixXd c(nx, nx);
    for (int a = 0; a < nx; ++a)
      for (int b = 0; b <= a; ++b) c(a, b) = c(b, a) = z(i * tn + tri_index(a, b));
    m.coefficients.push_back(c);
  }
  if (rho_basis != nullptr) {
    m.rho_basis = *rho_basis;
    for (int j = 0; j < rho_basis->size(); ++j) m.rho_coefficients.push_back(z(basis.size() * tn + j));
  }
  return m;
}

// Greedy choice of up to `count` violators (margin < 0), separated by `sep` in box-normalised
// infinity norm from each other and from the existing samples.
void add_violators(const std::vector<ScoredPoint>& worst, int count, double sep, const Eigen::VectorXd& lo,
                   const Eigen::VectorXd& hi, const std::vector<int>& proj, std::vector<Eigen::VectorXd>& samples) {
  auto norm_dist = [&](const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
    double d = 0.0;
    for (int j : proj) d = std::max(d, std::abs(a(j) - b(j)) / (hi(j) - lo(j)));
    return d;
  };
  int added = 0;
  const std::size_t existing = samples.size();
  for (const auto& p : worst) {
    if (p.margin >= 0.0 || added >= count) break;
    bool far = true;
    for (std::size_t i = 0; i < samples.size() && far; ++i) {
      const double s = i < existing ? 1e-6 : sep;  // never duplicate an existing sample
      far = norm_dist(samples[i], p.x) > s;
    }
    if (far) {
      samples.push_back(p.x);
      ++added;
    }
  }
}

// Tensor grid over `dims` with per_dim points each, except the dimensions in `endpoints_only`
// (2 points: the box ends). Other states at the box centre.
std::vector<Eigen::VectorXd> tensor_grid(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                                         const std::vector<int>& dims, int per_dim,
                                         const std::vector<int>& endpoints_only = {}) {
  const Eigen::VectorXd centre = 0.5 * (lo + hi);
  std::vector<int> count;
  long total = 1;
  for (int d : dims) {
    const bool ends = std::find(endpoints_only.begin(), endpoints_only.end(), d) != endpoints_only.end();
    count.push_back(ends ? 2 : per_dim);
    total *= count.back();
  }
  std::vector<Eigen::VectorXd> pts;
  for (long idx = 0; idx < total; ++idx) {
    Eigen::VectorXd x = centre;
    long rem = idx;
    for (std::size_t i = 0; i < dims.size(); ++i) {
      const int d = dims[i], g = count[i];
      const long k = rem % g;
      rem /= g;
      x(d) = g == 1 ? centre(d) : lo(d) + (hi(d) - lo(d)) * static_cast<double>(k) / static_cast<double>(g - 1);
    }
    pts.push_back(x);
  }
  return pts;
}

// States in which the condition map is affine (for the other states fixed), tested at random
// points: the condition matrix is then affine in that state, its largest eigenvalue convex in it,
// so its maximum over the state's interval is at an end. Such states need only their two ends as
// samples (e.g. PVTOL's vz and phidot, in which C1 is multi-affine). Metric states never qualify.
std::vector<int> affine_states(const SystemModel& model, const MonomialBasis& basis, const MonomialBasis* rho_basis,
                               const std::vector<int>& rel, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  std::mt19937 rng(4242);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<int> out;
  for (int j : rel) {
    if (basis.depends_on(j) || (rho_basis != nullptr && rho_basis->depends_on(j))) continue;
    bool affine = true;
    for (int t = 0; t < 6 && affine; ++t) {
      Eigen::VectorXd x(model.nx);
      for (int i = 0; i < model.nx; ++i) x(i) = lo(i) + (hi(i) - lo(i)) * u01(rng);
      const double lam = 0.5 + u01(rng);
      Eigen::VectorXd a = x, b = x, m = x;
      a(j) = lo(j);
      b(j) = hi(j);
      m(j) = lo(j) + (hi(j) - lo(j)) * (0.2 + 0.6 * u01(rng));
      const double w = (m(j) - lo(j)) / (hi(j) - lo(j));
      const Eigen::MatrixXd Ga = condition_map(model, basis, rho_basis, lam, a);
      const Eigen::MatrixXd Gb = condition_map(model, basis, rho_basis, lam, b);
      const Eigen::MatrixXd Gm = condition_map(model, basis, rho_basis, lam, m);
      const double scale = 1.0 + std::max(Ga.cwiseAbs().maxCoeff(), Gb.cwiseAbs().maxCoeff());
      affine = (Gm - ((1.0 - w) * Ga + w * Gb)).cwiseAbs().maxCoeff() <= 1e-9 * scale;
    }
    if (affine) out.push_back(j);
  }
  return out;
}

// Copies of x with the `ends` states at every combination of their box ends.
std::vector<ScoredPoint> corner_copies(const std::vector<ScoredPoint>& pts, const std::vector<int>& ends,
                                       const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  if (ends.empty()) return pts;
  std::vector<ScoredPoint> out;
  for (const auto& p : pts)
    for (long c = 0; c < (1L << ends.size()); ++c) {
      ScoredPoint q = p;
      for (std::size_t i = 0; i < ends.size(); ++i) q.x(ends[i]) = ((c >> i) & 1) ? hi(ends[i]) : lo(ends[i]);
      out.push_back(q);
    }
  return out;
}

// ---- Reflection symmetry (SynthesisSettings::symmetry) ----------------------------------------

// Throws std::invalid_argument unless `sign` (one +-1 per state) is a symmetry of the model and
// the box: f(S x) = S f(x), A(S x) = S A(x) S, B(S x) has the range of S B(x), lo = -hi where flipped.
void check_symmetry(const SystemModel& model, const std::vector<int>& sign, const Eigen::VectorXd& lo,
                    const Eigen::VectorXd& hi) {
  const int n = model.nx;
  if (static_cast<int>(sign.size()) != n)
    throw std::invalid_argument("synthesize: symmetry has " + std::to_string(sign.size()) + " signs, expected nx = " +
                                std::to_string(n));
  Eigen::VectorXd sv(n);
  for (int i = 0; i < n; ++i) {
    if (sign[static_cast<std::size_t>(i)] != 1 && sign[static_cast<std::size_t>(i)] != -1)
      throw std::invalid_argument("synthesize: symmetry sign " + std::to_string(i) + " is " +
                                  std::to_string(sign[static_cast<std::size_t>(i)]) + ", expected +1 or -1");
    sv(i) = sign[static_cast<std::size_t>(i)];
    if (sv(i) < 0 && std::abs(lo(i) + hi(i)) > 1e-12 * std::max(1.0, hi(i) - lo(i)))
      throw std::invalid_argument("synthesize: symmetry flips state " + std::to_string(i) + " but its box [" +
                                  std::to_string(lo(i)) + ", " + std::to_string(hi(i)) + "] is not symmetric about 0");
  }
  const Eigen::MatrixXd S = sv.asDiagonal();
  std::mt19937 rng(777);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (int t = 0; t < 8; ++t) {
    Eigen::VectorXd x(n);
    for (int i = 0; i < n; ++i) x(i) = lo(i) + (hi(i) - lo(i)) * u01(rng);
    const Eigen::VectorXd sx = S * x;
    const Eigen::VectorXd f = model.f(x);
    const Eigen::MatrixXd A = model.A(x);
    const double fs = 1.0 + f.cwiseAbs().maxCoeff(), as = 1.0 + A.cwiseAbs().maxCoeff();
    const Eigen::MatrixXd Bx = model.input_matrix(x);
    const double range_err = (model.annihilator(sx).transpose() * S * Bx).cwiseAbs().maxCoeff() /
                             (1.0 + Bx.cwiseAbs().maxCoeff());
    if ((model.f(sx) - S * f).cwiseAbs().maxCoeff() > 1e-9 * fs ||
        (model.A(sx) - S * A * S).cwiseAbs().maxCoeff() > 1e-7 * as || range_err > 1e-9)
      throw std::invalid_argument("synthesize: the symmetry " + vec_str(sv) + " is not a symmetry of system '" +
                                  model.name + "' at " + vec_str(x) +
                                  " (expected f(Sx) = S f(x), A(Sx) = S A(x) S, range B(Sx) = S range B(x))");
  }
}

// +1 or -1: m_i(S x) = parity * m_i(x) for monomial i under the sign flips.
int monomial_parity(const MonomialBasis& basis, int i, const std::vector<int>& sign) {
  int p = 1;
  const auto& e = basis.exponents()[static_cast<std::size_t>(i)];
  for (std::size_t v = 0; v < basis.vars().size(); ++v)
    if (sign[static_cast<std::size_t>(basis.vars()[v])] < 0 && (e[v] % 2) == 1) p = -p;
  return p;
}

// Rows E with E [c; rho] = 0 exactly for the symmetric metrics W(S x) = S W(x) S, rho(S x) = rho(x):
// one row per coefficient that must vanish.
Eigen::MatrixXd symmetry_rows(const MonomialBasis& basis, const MonomialBasis* rho_basis, const std::vector<int>& sign,
                              int nx) {
  const int tn = tri_size(nx);
  const int n_rho = rho_basis != nullptr ? rho_basis->size() : 0;
  const int n_lin = basis.size() * tn + n_rho;
  std::vector<int> zero;
  for (int i = 0; i < basis.size(); ++i) {
    const int p = monomial_parity(basis, i, sign);
    for (int a = 0; a < nx; ++a)
      for (int b = 0; b <= a; ++b)
        if (p * sign[static_cast<std::size_t>(a)] * sign[static_cast<std::size_t>(b)] < 0) zero.push_back(i * tn + tri_index(a, b));
  }
  for (int j = 0; j < n_rho; ++j)
    if (monomial_parity(*rho_basis, j, sign) < 0) zero.push_back(basis.size() * tn + j);
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(zero.size()), n_lin);
  for (std::size_t r = 0; r < zero.size(); ++r) E(static_cast<Eigen::Index>(r), zero[r]) = 1.0;
  return E;
}

// The representative of {x, S x} kept as a sample: the one whose first flipped state that is not
// (numerically) zero is positive. Only states in `dims` (those the conditions depend on) count.
Eigen::VectorXd canonical_sample(const Eigen::VectorXd& x, const std::vector<int>& sign, const std::vector<int>& dims,
                                 const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  for (int j : dims) {
    if (sign[static_cast<std::size_t>(j)] > 0) continue;
    const double tol = 1e-12 * (hi(j) - lo(j));
    if (x(j) > tol) return x;
    if (x(j) < -tol) {
      Eigen::VectorXd y = x;
      for (std::size_t i = 0; i < sign.size(); ++i)
        if (sign[i] < 0) y(static_cast<Eigen::Index>(i)) = -y(static_cast<Eigen::Index>(i));
      return y;
    }
  }
  return x;
}

// Canonical representatives, duplicates (within 1e-9 of the box, on `dims`) dropped.
std::vector<Eigen::VectorXd> canonical_samples(const std::vector<Eigen::VectorXd>& pts, const std::vector<int>& sign,
                                               const std::vector<int>& dims, const Eigen::VectorXd& lo,
                                               const Eigen::VectorXd& hi) {
  std::vector<Eigen::VectorXd> out;
  for (const auto& p : pts) {
    const Eigen::VectorXd c = canonical_sample(p, sign, dims, lo, hi);
    bool dup = false;
    for (const auto& q : out) {
      double d = 0.0;
      for (int j : dims) d = std::max(d, std::abs(q(j) - c(j)) / (hi(j) - lo(j)));
      if (d < 1e-9) {
        dup = true;
        break;
      }
    }
    if (!dup) out.push_back(c);
  }
  return out;
}

void validate(const SystemModel& model, const SynthesisSettings& s) {
  const int n = model.nx;
  if (s.degree < 0 || s.degree > 8)
    throw std::invalid_argument("synthesize: degree = " + std::to_string(s.degree) + ", expected 0..8");
  if (s.rho_form && (s.rho_degree < 0 || s.rho_degree > 8))
    throw std::invalid_argument("synthesize: rho_degree = " + std::to_string(s.rho_degree) + ", expected 0..8");
  if (s.region_lower.size() != n || s.region_upper.size() != n)
    throw std::invalid_argument("synthesize: region has " + std::to_string(s.region_lower.size()) + "/" +
                                std::to_string(s.region_upper.size()) + " entries, expected nx = " + std::to_string(n));
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(s.region_lower(i)) || !std::isfinite(s.region_upper(i)) || !(s.region_lower(i) < s.region_upper(i)))
      throw std::invalid_argument("synthesize: region dimension " + std::to_string(i) + " is [" +
                                  std::to_string(s.region_lower(i)) + ", " + std::to_string(s.region_upper(i)) +
                                  "], expected finite lower < upper");
  if (s.solver != "sdp" && s.solver != "sdpa" && s.solver != "dsdp" && s.solver != "ipopt")
    throw std::invalid_argument("synthesize: solver '" + s.solver + "', expected 'sdp' (= 'sdpa'), 'sdpa', 'dsdp' or 'ipopt'");
  const auto act = model.actuated_states();
  for (int v : s.metric_states) {
    if (v < 0 || v >= n)
      throw std::invalid_argument("synthesize: metric state " + std::to_string(v) + " out of range 0.." +
                                  std::to_string(n - 1));
    if (s.solver == "ipopt" && std::find(act.begin(), act.end(), v) != act.end())
      throw std::invalid_argument("synthesize: metric state " + std::to_string(v) +
                                  " is actuated; with solver 'ipopt' W must not depend on it (the Killing condition "
                                  "holds by structure only then; solver 'sdp' imposes it as linear constraints)");
  }
  if (s.solver == "ipopt" && !model.constant_input())
    throw std::invalid_argument("synthesize: system '" + model.name +
                                "' has a state-dependent B; solver 'ipopt' needs a constant B (use solver 'sdp')");
  if (!(s.time_limit_s >= 0.0))
    throw std::invalid_argument("synthesize: time_limit_s = " + std::to_string(s.time_limit_s) + ", expected >= 0");
  if (s.degree > 0 && s.metric_states.empty())
    throw std::invalid_argument("synthesize: degree " + std::to_string(s.degree) + " needs at least one metric state");
  if (s.lambda < 0.0 || !std::isfinite(s.lambda))
    throw std::invalid_argument("synthesize: lambda = " + std::to_string(s.lambda) + ", expected > 0 (or 0 for bisection)");
  if (s.lambda == 0.0 && !(0.0 < s.lambda_min && s.lambda_min < s.lambda_max))
    throw std::invalid_argument("synthesize: lambda range [" + std::to_string(s.lambda_min) + ", " +
                                std::to_string(s.lambda_max) + "], expected 0 < min < max");
  if (!(s.eps >= 0.0)) throw std::invalid_argument("synthesize: eps = " + std::to_string(s.eps) + ", expected >= 0");
  if (!(s.w_lower > 0.0)) throw std::invalid_argument("synthesize: w_lower = " + std::to_string(s.w_lower) + ", expected > 0");
  if (!(s.condition_cap > 1.0))
    throw std::invalid_argument("synthesize: condition_cap = " + std::to_string(s.condition_cap) + ", expected > 1");
  if (s.initial_grid < 1 || s.bound_grid < 1)
    throw std::invalid_argument("synthesize: initial_grid/bound_grid must be >= 1");
  auto require_non_negative = [](int v, const char* name) {
    if (v < 0) throw std::invalid_argument(std::string("synthesize: ") + name + " = " + std::to_string(v) + ", expected >= 0");
  };
  require_non_negative(s.violators_per_round, "violators_per_round");
  require_non_negative(s.killing_samples, "killing_samples");
  require_non_negative(s.local_search_starts, "local_search_starts");
}

}  // namespace

std::vector<int> relevant_states(const SystemModel& model, const std::vector<int>& metric_states,
                                 const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<int> out;
  for (int j = 0; j < model.nx; ++j) {
    bool rel = std::find(metric_states.begin(), metric_states.end(), j) != metric_states.end();
    for (int t = 0; t < 8 && !rel; ++t) {
      Eigen::VectorXd x(model.nx);
      for (int i = 0; i < model.nx; ++i) x(i) = lower(i) + (upper(i) - lower(i)) * u01(rng);
      Eigen::VectorXd y = x;
      y(j) = lower(j) + (upper(j) - lower(j)) * u01(rng);
      // Relative tolerance: a finite-difference A(x) (a Python-defined system) carries rounding
      // noise of about 1e-10 relative, which must not make every state relevant.
      const Eigen::MatrixXd Ax = model.A(x), Ay = model.A(y);
      const double scale = 1.0 + std::max(Ax.cwiseAbs().maxCoeff(), Ay.cwiseAbs().maxCoeff());
      if ((Ax - Ay).cwiseAbs().maxCoeff() > 1e-8 * scale) rel = true;
      const Eigen::VectorXd fx = model.f(x), fy = model.f(y);
      for (int v : metric_states)
        if (fx(v) != fy(v)) rel = true;
    }
    if (rel) out.push_back(j);
  }
  return out;
}

PointEvaluator make_point_evaluator(const SystemModel& model, const DualMetric& metric, double lambda, bool rho_form) {
  // C2 is evaluated only where it can fail: W depends on an actuated state, or B is not constant.
  const auto act = model.actuated_states();
  bool check_killing = !model.constant_input();
  for (int v : metric.basis.vars())
    if (std::find(act.begin(), act.end(), v) != act.end()) check_killing = true;
  return [model, metric, lambda, rho_form, check_killing](const Eigen::VectorXd& x) {
    Eigen::MatrixXd W, dW;
    metric.W_and_directional_derivative(x, model.f(x), W, dW);
    const Eigen::MatrixXd A = model.A(x);
    Eigen::MatrixXd C = -dW + A * W + W * A.transpose() + 2.0 * lambda * W;
    if (rho_form) {
      const Eigen::MatrixXd Bx = model.input_matrix(x);
      C -= metric.rho(x) * Bx * Bx.transpose();
    } else {
      const Eigen::MatrixXd Bp = model.annihilator(x);
      C = Bp.transpose() * C * Bp;
    }
    PointConditions pc;
    pc.condition_max_eig = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(C, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
    const Eigen::VectorXd we = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(W, Eigen::EigenvaluesOnly).eigenvalues();
    pc.w_min_eig = we.minCoeff();
    pc.w_max_eig = we.maxCoeff();
    if (check_killing) pc.killing_max_abs = killing_violation(model, metric, x);
    return pc;
  };
}

std::vector<Eigen::MatrixXd> raw_coefficients(const DualMetric& metric) {
  std::vector<Eigen::MatrixXd> out;
  const auto& ex = metric.basis.exponents();
  for (std::size_t i = 0; i < metric.coefficients.size(); ++i) {
    double f = 1.0;
    for (std::size_t v = 0; v < metric.basis.vars().size(); ++v) f *= std::pow(metric.basis.scale()[v], ex[i][v]);
    out.push_back(metric.coefficients[i] / f);
  }
  return out;
}

std::vector<double> raw_rho_coefficients(const DualMetric& metric) {
  std::vector<double> out;
  const auto& ex = metric.rho_basis.exponents();
  for (std::size_t i = 0; i < metric.rho_coefficients.size(); ++i) {
    double f = 1.0;
    for (std::size_t v = 0; v < metric.rho_basis.vars().size(); ++v) f *= std::pow(metric.rho_basis.scale()[v], ex[i][v]);
    out.push_back(metric.rho_coefficients[i] / f);
  }
  return out;
}

SynthesisResult synthesize(const SystemModel& model, const SynthesisSettings& s) {
  validate(model, s);
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  const int n = model.nx;
  const int tn = tri_size(n);
  const Eigen::VectorXd& lo = s.region_lower;
  const Eigen::VectorXd& hi = s.region_upper;
  const bool sdp = s.solver != "ipopt";
  const bool use_dsdp = s.solver == "dsdp";

  std::vector<double> scale;
  for (int v : s.metric_states) scale.push_back(std::max({std::abs(lo(v)), std::abs(hi(v)), 1e-12}));
  const MonomialBasis basis(n, s.metric_states, s.metric_states.empty() ? 0 : s.degree, scale);
  MonomialBasis rho_basis_storage;
  if (s.rho_form) rho_basis_storage = MonomialBasis(n, s.metric_states, s.metric_states.empty() ? 0 : s.rho_degree, scale);
  const MonomialBasis* rho_basis = s.rho_form ? &rho_basis_storage : nullptr;
  const int n_coef = basis.size() * tn;
  const int n_rho = s.rho_form ? rho_basis_storage.size() : 0;

  std::vector<int> rel = relevant_states(model, s.metric_states, lo, hi);
  // With B(x), B_perp(x) brings in the states B depends on.
  if (!model.constant_input())
    for (int j = 0; j < n; ++j)
      if (std::find(rel.begin(), rel.end(), j) == rel.end()) {
        Eigen::VectorXd a = 0.5 * (lo + hi), b = a;
        a(j) = lo(j);
        b(j) = hi(j);
        if ((model.input_matrix(a) - model.input_matrix(b)).cwiseAbs().maxCoeff() > 0.0) rel.push_back(j);
      }
  std::sort(rel.begin(), rel.end());
  const std::vector<int> ends = affine_states(model, basis, rho_basis, rel, lo, hi);
  std::vector<Eigen::VectorXd> c1_samples = tensor_grid(lo, hi, rel, s.initial_grid, ends);
  if (s.verbosity >= 1 && !ends.empty())
    progress_line(s, [&](std::ostream& os) {
      os << "[synthesize] the conditions are affine in state(s)";
      for (int j : ends) os << " " << j;
      os << ": sampled at their box ends only";
    });
  std::vector<Eigen::VectorXd> bound_samples = tensor_grid(lo, hi, s.metric_states, s.bound_grid);
  // The reflection symmetry (sdp back ends): half the coefficients and half the samples.
  const bool symmetric = sdp && !s.symmetry.empty();
  if (!s.symmetry.empty()) check_symmetry(model, s.symmetry, lo, hi);
  if (symmetric) {
    const std::size_t c1_before = c1_samples.size(), b_before = bound_samples.size();
    c1_samples = canonical_samples(c1_samples, s.symmetry, rel, lo, hi);
    bound_samples = canonical_samples(bound_samples, s.symmetry, s.metric_states, lo, hi);
    if (s.verbosity >= 1)
      progress_line(s, [&](std::ostream& os) {
        os << "[synthesize] reflection symmetry " << vec_str(Eigen::Map<const Eigen::VectorXi>(s.symmetry.data(), n).cast<double>())
           << ": initial samples " << c1_before << " -> " << c1_samples.size() << " C1, " << b_before << " -> "
           << bound_samples.size() << " bound";
      });
  } else if (!s.symmetry.empty() && s.verbosity >= 1) {
    progress_line(s, [&](std::ostream& os) { os << "[synthesize] solver ipopt: the symmetry setting is not used"; });
  }
  CertifySettings cert = s.certify;
  cert.local_search_starts = std::max(cert.local_search_starts, s.local_search_starts);
  cert.grid_dims = rel;
  if (cert.grid_dims.empty()) cert.grid_budget = 1;

  // The Killing condition C2 as linear equalities, where it does not hold by structure: at
  // Halton points of the box (enough of them that a polynomial identity is pinned down).
  Eigen::MatrixXd killing_rows;
  {
    const auto act = model.actuated_states();
    bool need = !model.constant_input();
    for (int v : s.metric_states)
      if (std::find(act.begin(), act.end(), v) != act.end()) need = true;
    if (need) {
      const int tm = tri_size(n - model.nu);
      const int per_point = model.nu * tm;
      const int count = s.killing_samples > 0 ? s.killing_samples : std::max(20, 3 * (n_coef + per_point - 1) / per_point);
      killing_rows.resize(static_cast<Eigen::Index>(count) * per_point, n_coef + n_rho);
      for (int k = 0; k < count; ++k) {
        const Eigen::VectorXd x = lo + (hi - lo).cwiseProduct(halton_point(k + 7, n));
        killing_rows.middleRows(static_cast<Eigen::Index>(k) * per_point, per_point) = killing_map(model, basis, n_rho, x);
      }
      if (s.verbosity >= 1)
        progress_line(s, [&](std::ostream& os) {
          os << "[synthesize] Killing condition C2 imposed at " << count << " points (" << killing_rows.rows()
             << " linear equalities on " << n_coef + n_rho << " coefficients)";
        });
    }
  }
  if (symmetric) {
    const Eigen::MatrixXd sym = symmetry_rows(basis, rho_basis, s.symmetry, n);
    Eigen::MatrixXd all(killing_rows.rows() + sym.rows(), n_coef + n_rho);
    if (killing_rows.rows() > 0) all.topRows(killing_rows.rows()) = killing_rows;
    all.bottomRows(sym.rows()) = sym;
    killing_rows = all;
    if (s.verbosity >= 1)
      progress_line(s, [&](std::ostream& os) {
        os << "[synthesize] symmetric W(Sx) = S W(x) S: " << sym.rows() << " of " << n_coef + n_rho
           << " coefficients fixed at 0";
      });
  }

  // Initial guess: W = 2 w_lower I (constant monomial first in the basis).
  Eigen::VectorXd coefs = Eigen::VectorXd::Zero(n_coef + n_rho);
  for (int a = 0; a < n; ++a) coefs(tri_index(a, a)) = 2.0 * s.w_lower;
  if (s.rho_form) coefs(n_coef) = 1.0;

  SynthesisResult best;
  best.region_lower = lo;
  best.region_upper = hi;
  best.eps = s.eps;
  best.w_lower = s.w_lower;
  int solves = 0, iterations = 0;
  bool out_of_time = false;

  // Exchange loop at one lambda. Returns true when the dense check passes; fills `out`.
  auto attempt = [&](double lambda, Eigen::VectorXd& warm, SynthesisResult& out) -> bool {
    for (int round = 0; round < s.max_exchange_rounds; ++round) {
      // Between solves; Ipopt also polls per iteration, SDPA only between solves (one solve).
      throw_if_interrupted("synthesize");
      if (s.time_limit_s > 0.0 && elapsed() > s.time_limit_s) {
        out_of_time = true;
        out.message = "time limit of " + std::to_string(s.time_limit_s) + " s reached at lambda " + std::to_string(lambda);
        return false;
      }
      detail::NlpData d;
      d.nx = n;
      d.m = s.rho_form ? n : n - model.nu;
      d.n_coef = n_coef;
      d.n_rho = n_rho;
      d.n_monomials = basis.size();
      d.eps = s.eps * s.nlp_eps_factor;
      d.w_lower = s.w_lower * s.nlp_w_lower_factor;
      d.w_upper_cap = s.condition_cap * s.w_lower;
      d.regularization = s.regularization;
      d.slack_diagonal_min = s.slack_diagonal_min;
      d.max_iterations = s.ipopt_max_iterations;
      d.print_level = s.verbosity >= 2 ? 5 : 0;
      d.equalities = killing_rows;
      for (const auto& x : c1_samples) d.cond_maps.push_back(condition_map(model, basis, rho_basis, lambda, x));
      for (const auto& x : bound_samples) {
        Eigen::VectorXd mono;
        basis.values(x, mono);
        d.bound_monomials.push_back(mono);
      }
      d.initial_coefficients = warm;
      if (sdp && !s.sdp_dump_path.empty()) {
        std::ofstream dump(s.sdp_dump_path);
        detail::write_sdpa_sparse(d, dump);
      }
      const double ts = elapsed();
      const detail::NlpResult r = !sdp      ? detail::solve_ccm_nlp(d)
                                  : use_dsdp ? detail::solve_ccm_sdp(d)
                                             : detail::solve_ccm_sdpa(d);
      ++solves;
      iterations += r.iterations;
      if (s.verbosity >= 1)
        progress_line(s, [&](std::ostream& os) {
          os << "[synthesize] lambda " << lambda << " round " << round << ": " << c1_samples.size() << " C1 + "
             << bound_samples.size() << " bound samples, " << r.status << " ("
             << r.iterations << " it, " << elapsed() - ts << " s), w_upper " << r.w_upper;
        });
      if (!r.success) {
        std::ostringstream lam;
        lam << lambda;
        out.message = std::string(sdp ? "LMIs" : "NLP") + " at lambda " + lam.str() + ": " + r.status +
                      " (constraint violation " + std::to_string(r.max_constraint_violation) + ")";
        if (r.infeasible)
          out.message += ": infeasible, no W of degree " + std::to_string(s.degree) + " with condition number <= " +
                         std::to_string(s.condition_cap) + " satisfies the sampled conditions on this box at lambda " +
                         lam.str() + "; try a smaller lambda, a larger --condition-cap, a higher degree or a smaller region";
        else if (r.iteration_limit)
          out.message += ": the solver's iteration limit (" + std::to_string(s.ipopt_max_iterations) +
                         ") was reached; raise --ipopt-max-iterations";
        return false;
      }
      warm = r.coefficients;
      const DualMetric metric = metric_from_vector(basis, rho_basis, r.coefficients, n);
      const PointEvaluator ev = make_point_evaluator(model, metric, lambda, s.rho_form);
      const CertificateResult c = certify_region(ev, lo, hi, s.eps, s.w_lower, s.condition_cap * s.w_lower, cert);
      if (s.verbosity >= 1)
        progress_line(s, [&](std::ostream& os) {
          os << "[synthesize]   dense check of " << c.points_checked << " points: C1 margin " << c.worst_condition_margin
             << ", W in [" << c.w_min << ", " << c.w_max << "]";
          if (c.worst_killing_violation > 0.0) os << ", C2 violation " << c.worst_killing_violation;
        });
      if (c.passed()) {
        out.certified = true;
        out.metric = metric;
        out.lambda = lambda;
        // Both bounds are outcomes measured on the dense set (rounded outwards by 1e-4 relative, so that the local search between the points finds no smaller or larger eigenvalue):
        // W >= w_lower * nlp_w_lower_factor at the samples, so the true lower bound is above w_lower.
        out.w_upper = c.w_max * (1.0 + 1e-4);
        out.w_lower = std::max(s.w_lower, c.w_min * (1.0 - 1e-4));
        out.certificate = certify_region(ev, lo, hi, s.eps, out.w_lower, out.w_upper, cert);
        return true;
      }
      const std::size_t before_c1 = c1_samples.size(), before_b = bound_samples.size();
      // A violator's affine states are moved to their ends (where the maximum over them lies).
      std::vector<ScoredPoint> c1_new = corner_copies(c.worst_condition, ends, lo, hi), b_new = c.worst_bounds;
      if (symmetric) {
        for (auto& p : c1_new) p.x = canonical_sample(p.x, s.symmetry, rel, lo, hi);
        for (auto& p : b_new) p.x = canonical_sample(p.x, s.symmetry, s.metric_states, lo, hi);
      }
      add_violators(c1_new, s.violators_per_round, 0.02, lo, hi, rel, c1_samples);
      add_violators(b_new, s.violators_per_round, 0.02, lo, hi, s.metric_states, bound_samples);
      if (c1_samples.size() == before_c1 && bound_samples.size() == before_b) {
        out.message = "dense check fails at " + vec_str(c.worst_point) + " (margin " + std::to_string(c.worst_margin) +
                      ") and no new sample could be added";
        return false;
      }
    }
    out.message = "dense check still failing after " + std::to_string(s.max_exchange_rounds) + " exchange rounds at lambda " +
                  std::to_string(lambda);
    return false;
  };

  auto finish = [&](SynthesisResult r) {
    r.region_lower = lo;
    r.region_upper = hi;
    r.eps = s.eps;
    if (!r.certified) r.w_lower = s.w_lower;
    r.nlp_solves = solves;
    r.solver_iterations = iterations;
    r.solver = s.solver == "sdp" ? "sdpa" : s.solver;
    r.c1_samples = static_cast<int>(c1_samples.size());
    r.bound_samples = static_cast<int>(bound_samples.size());
    r.seconds = elapsed();
    return r;
  };
  auto report_certified = [&](const SynthesisResult& r) {
    if (s.on_certified) s.on_certified(finish(r));
  };

  if (s.lambda > 0.0) {
    SynthesisResult r;
    if (attempt(s.lambda, coefs, r)) report_certified(r);
    return finish(r);
  }
  double lam_lo = s.lambda_min, lam_hi = s.lambda_max;
  {
    SynthesisResult r;
    if (!attempt(lam_lo, coefs, r)) {
      r.message = "lambda_min = " + std::to_string(lam_lo) + " not certified: " + r.message;
      return finish(r);
    }
    best = r;
    report_certified(best);
  }
  Eigen::VectorXd best_coefs = coefs;
  for (int step = 0; step < s.bisection_steps && !out_of_time; ++step) {
    const double mid = 0.5 * (lam_lo + lam_hi);
    SynthesisResult r;
    Eigen::VectorXd warm = best_coefs;  // warm start from the last certified metric
    if (attempt(mid, warm, r)) {
      lam_lo = mid;
      best = r;
      best_coefs = warm;
      report_certified(best);
    } else {
      lam_hi = mid;
    }
    if (s.verbosity >= 1)
      progress_line(s, [&](std::ostream& os) {
        os << "[synthesize] bisection: certified lambda " << lam_lo << ", bracket [" << lam_lo << ", " << lam_hi << "]"
           << (out_of_time ? " (time limit reached, keeping the best certified metric)" : "");
      });
  }
  return finish(best);
}

}  // namespace ccmkit::offline
