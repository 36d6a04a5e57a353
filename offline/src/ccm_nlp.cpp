// The CCM synthesis NLP for Ipopt.
//
// Formulation (docs/models.md sec. 2, issue 4). Every matrix inequality P(z) >= 0 at a sample is
// replaced by the equality P(z) = L L^T with L lower triangular and diag(L) >= delta (a Cholesky
// slack). Why this form: a symmetric matrix is positive semidefinite iff it has such a factor with
// delta = 0, the constraint is a polynomial (quadratic) in the slacks and linear in the metric
// coefficients, so first and second derivatives are exact and cheap, and Ipopt's interior point
// handles the diagonal bounds. The certified strictness comes from the margins in P itself (eps on
// C1, w_lower on W). delta (NlpData::slack_diagonal_min) is the synthesis default 0.1
// (SynthesisSettings::slack_diagonal_min): a lower bound on diag(L) keeps the constraint Jacobian,
// which is linear in L, away from rank deficiency where P is nearly singular; its price is a small
// extra margin (P's diagonal entries >= delta^2 and det P >= delta^(2n)), which is scale-dependent and
// the reason delta is a setting (`ccmkit synthesize --slack-delta`) rather than a constant.
//
// Objective: w_upper + regularization * (|c|^2 + |rho|^2). With w_lower fixed (C1 is homogeneous in
// W), w_upper / w_lower is the condition bound. The regulariser keeps the otherwise flat directions
// of the coefficient space (polynomial terms that no sample constrains) bounded.
//
// Hessian: exact. The objective contributes 2 * regularization on the coefficient diagonal; each
// equality constraint row (r, s) of a slack block with multiplier y contributes -y to
// d^2/dL(r,q)dL(s,q) (r > s) or -2y to d^2/dL(r,q)^2 (r = s). There are no cross terms between
// coefficients and slacks, since the coefficients enter linearly.

#include "ccm_nlp.hpp"

#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>
#include <IpSolveStatistics.hpp>
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "ccmkit/systems/interrupt.hpp"

namespace ccmkit::offline::detail {
namespace {

using Ipopt::Index;
using Ipopt::Number;

class CcmTnlp : public Ipopt::TNLP {
 public:
  explicit CcmTnlp(const NlpData& d) : d_(d) {
    tm_ = tri_size(d_.m);
    tn_ = tri_size(d_.nx);
    n_lin_ = d_.n_coef + d_.n_rho;
    w_index_ = d_.n_coef;  // w_upper sits between c and rho
    n_c1_ = static_cast<int>(d_.cond_maps.size());
    n_b_ = static_cast<int>(d_.bound_monomials.size());
    n_ = n_lin_ + 1 + n_c1_ * tm_ + n_b_ * 2 * tn_;
    m_ = n_c1_ * tm_ + n_b_ * 2 * tn_;
    build_structure();
  }

  NlpResult result;

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& index_style) override {
    n = n_;
    m = m_;
    nnz_jac_g = static_cast<Index>(jac_rows_.size());
    nnz_h_lag = static_cast<Index>(hess_rows_.size());
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l, Number* g_u) override {
    for (Index i = 0; i < n; ++i) {
      x_l[i] = -1e19;
      x_u[i] = 1e19;
    }
    x_l[w_index_] = d_.w_lower;
    x_u[w_index_] = d_.w_upper_cap;
    auto diag_bounds = [&](int off, int p) {
      for (int r = 0; r < p; ++r) x_l[off + tri_index(r, r)] = d_.slack_diagonal_min;
    };
    for (int k = 0; k < n_c1_; ++k) diag_bounds(c1_slack(k), d_.m);
    for (int j = 0; j < n_b_; ++j) {
      diag_bounds(lo_slack(j), d_.nx);
      diag_bounds(hi_slack(j), d_.nx);
    }
    for (Index i = 0; i < m; ++i) g_l[i] = g_u[i] = 0.0;
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number*, Number*, Index, bool init_lambda,
                          Number*) override {
    if (!init_x || init_z || init_lambda) return false;
    Eigen::Map<Eigen::VectorXd> z(x, n);
    z.setZero();
    z.head(d_.n_coef) = d_.initial_coefficients.head(d_.n_coef);
    z.segment(w_index_ + 1, d_.n_rho) = d_.initial_coefficients.tail(d_.n_rho);
    // Slacks: Cholesky factor of the (shifted, if needed) constraint matrix at the initial coefficients.
    const Eigen::VectorXd lin = d_.initial_coefficients;
    double wmax = d_.w_lower;
    for (int j = 0; j < n_b_; ++j) wmax = std::max(wmax, W_at(j, z).selfadjointView<Eigen::Lower>().eigenvalues().maxCoeff());
    z(w_index_) = std::clamp(1.05 * wmax, d_.w_lower, d_.w_upper_cap);
    for (int k = 0; k < n_c1_; ++k) {
      const Eigen::VectorXd packed = d_.cond_maps[static_cast<std::size_t>(k)] * lin;
      set_factor(z, c1_slack(k), unpack(packed, d_.m) - d_.eps * Eigen::MatrixXd::Identity(d_.m, d_.m));
    }
    const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(d_.nx, d_.nx);
    for (int j = 0; j < n_b_; ++j) {
      const Eigen::MatrixXd w = W_at(j, z);
      set_factor(z, lo_slack(j), w - d_.w_lower * I);
      set_factor(z, hi_slack(j), z(w_index_) * I - w);
    }
    return true;
  }

  bool eval_f(Index n, const Number* x, bool, Number& obj) override {
    Eigen::Map<const Eigen::VectorXd> z(x, n);
    obj = z(w_index_) + d_.regularization * (z.head(d_.n_coef).squaredNorm() + z.segment(w_index_ + 1, d_.n_rho).squaredNorm());
    return true;
  }

  bool eval_grad_f(Index n, const Number* x, bool, Number* grad) override {
    Eigen::Map<const Eigen::VectorXd> z(x, n);
    Eigen::Map<Eigen::VectorXd> g(grad, n);
    g.setZero();
    g.head(d_.n_coef) = 2.0 * d_.regularization * z.head(d_.n_coef);
    g.segment(w_index_ + 1, d_.n_rho) = 2.0 * d_.regularization * z.segment(w_index_ + 1, d_.n_rho);
    g(w_index_) = 1.0;
    return true;
  }

  bool eval_g(Index n, const Number* x, bool, Index m, Number* gout) override {
    Eigen::Map<const Eigen::VectorXd> z(x, n);
    Eigen::Map<Eigen::VectorXd> g(gout, m);
    const Eigen::VectorXd lin = linear_part(z);
    int row = 0;
    for (int k = 0; k < n_c1_; ++k) {
      const Eigen::VectorXd packed = d_.cond_maps[static_cast<std::size_t>(k)] * lin;
      for (int r = 0; r < d_.m; ++r)
        for (int s = 0; s <= r; ++s)
          g(row++) = packed(tri_index(r, s)) - (r == s ? d_.eps : 0.0) - llt_entry(z, c1_slack(k), r, s);
    }
    for (int j = 0; j < n_b_; ++j) {
      const Eigen::MatrixXd w = W_at(j, z);
      for (int r = 0; r < d_.nx; ++r)
        for (int s = 0; s <= r; ++s) g(row++) = w(r, s) - (r == s ? d_.w_lower : 0.0) - llt_entry(z, lo_slack(j), r, s);
      for (int r = 0; r < d_.nx; ++r)
        for (int s = 0; s <= r; ++s)
          g(row++) = (r == s ? z(w_index_) : 0.0) - w(r, s) - llt_entry(z, hi_slack(j), r, s);
    }
    return true;
  }

  bool eval_jac_g(Index n, const Number* x, bool, Index, Index nele, Index* iRow, Index* jCol, Number* values) override {
    if (values == nullptr) {
      for (Index e = 0; e < nele; ++e) {
        iRow[e] = jac_rows_[static_cast<std::size_t>(e)];
        jCol[e] = jac_cols_[static_cast<std::size_t>(e)];
      }
      return true;
    }
    Eigen::Map<const Eigen::VectorXd> z(x, n);
    std::size_t e = 0;
    int row = 0;
    // Must visit entries in exactly the order of build_structure().
    for (int k = 0; k < n_c1_; ++k) {
      const Eigen::MatrixXd& G = d_.cond_maps[static_cast<std::size_t>(k)];
      for (int r = 0; r < d_.m; ++r)
        for (int s = 0; s <= r; ++s, ++row) {
          for (int v : lin_nz_[static_cast<std::size_t>(k)][static_cast<std::size_t>(tri_index(r, s))])
            values[e++] = G(tri_index(r, s), v);
          slack_jacobian(z, c1_slack(k), r, s, values, e);
        }
    }
    for (int j = 0; j < n_b_; ++j) {
      const Eigen::VectorXd& mono = d_.bound_monomials[static_cast<std::size_t>(j)];
      for (int side = 0; side < 2; ++side) {
        const double sign = side == 0 ? 1.0 : -1.0;
        const int off = side == 0 ? lo_slack(j) : hi_slack(j);
        for (int r = 0; r < d_.nx; ++r)
          for (int s = 0; s <= r; ++s, ++row) {
            if (side == 1 && r == s) values[e++] = 1.0;  // d/dw_upper
            for (int i : mono_nz_[static_cast<std::size_t>(j)]) values[e++] = sign * mono(i);
            slack_jacobian(z, off, r, s, values, e);
          }
      }
    }
    (void)row;
    return true;
  }

  bool eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number* lambda, bool, Index nele, Index* iRow,
              Index* jCol, Number* values) override {
    if (values == nullptr) {
      for (Index e = 0; e < nele; ++e) {
        iRow[e] = hess_rows_[static_cast<std::size_t>(e)];
        jCol[e] = hess_cols_[static_cast<std::size_t>(e)];
      }
      return true;
    }
    std::size_t e = 0;
    for (int v = 0; v < n_lin_; ++v) values[e++] = 2.0 * d_.regularization * obj_factor;
    int row = 0;
    auto block = [&](int p) {
      for (int r = 0; r < p; ++r)
        for (int s = 0; s <= r; ++s, ++row)
          for (int q = 0; q <= s; ++q) values[e++] = (r == s ? -2.0 : -1.0) * lambda[row];
    };
    for (int k = 0; k < n_c1_; ++k) block(d_.m);
    for (int j = 0; j < 2 * n_b_; ++j) block(d_.nx);
    return true;
  }

  // Called by Ipopt once per iteration: returning false stops the solve (User_Requested_Stop), so a
  // single long solve (PVTOL's first one takes about a minute) polls the interrupt hook too.
  bool intermediate_callback(Ipopt::AlgorithmMode, Index, Number, Number, Number, Number, Number, Number, Number,
                             Number, Index, const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    return !interrupt_requested();
  }

  void finalize_solution(Ipopt::SolverReturn status, Index n, const Number* x, const Number*, const Number*, Index m,
                         const Number* g, const Number*, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    Eigen::Map<const Eigen::VectorXd> z(x, n);
    result.coefficients = linear_part(z);
    result.w_upper = z(w_index_);
    double viol = 0.0;
    for (Index i = 0; i < m; ++i) viol = std::max(viol, std::abs(g[i]));
    result.max_constraint_violation = viol;
    result.success = (status == Ipopt::SUCCESS || status == Ipopt::STOP_AT_ACCEPTABLE_POINT) && viol < 1e-5;
  }

 private:
  const NlpData& d_;
  int tm_ = 0, tn_ = 0, n_lin_ = 0, w_index_ = 0, n_c1_ = 0, n_b_ = 0, n_ = 0, m_ = 0;
  std::vector<Index> jac_rows_, jac_cols_, hess_rows_, hess_cols_;
  std::vector<std::vector<std::vector<int>>> lin_nz_;  // per C1 sample, per packed entry: columns of G that are non-zero
  std::vector<std::vector<int>> mono_nz_;              // per bound sample: monomials that are non-zero there

  int c1_slack(int k) const { return n_lin_ + 1 + k * tm_; }
  int lo_slack(int j) const { return n_lin_ + 1 + n_c1_ * tm_ + j * 2 * tn_; }
  int hi_slack(int j) const { return lo_slack(j) + tn_; }
  // Column of the linear variable v (c then rho) in z: rho comes after w_upper.
  int lin_col(int v) const { return v < d_.n_coef ? v : v + 1; }

  Eigen::VectorXd linear_part(const Eigen::VectorXd& z) const {
    Eigen::VectorXd lin(n_lin_);
    lin.head(d_.n_coef) = z.head(d_.n_coef);
    lin.tail(d_.n_rho) = z.segment(w_index_ + 1, d_.n_rho);
    return lin;
  }
  // W at bound sample j (lower triangle filled, symmetric).
  Eigen::MatrixXd W_at(int j, const Eigen::Ref<const Eigen::VectorXd>& z) const {
    const Eigen::VectorXd& mono = d_.bound_monomials[static_cast<std::size_t>(j)];
    Eigen::MatrixXd w = Eigen::MatrixXd::Zero(d_.nx, d_.nx);
    for (int i = 0; i < d_.n_monomials; ++i)
      for (int r = 0; r < d_.nx; ++r)
        for (int s = 0; s <= r; ++s) w(r, s) += mono(i) * z(i * tn_ + tri_index(r, s));
    return w.selfadjointView<Eigen::Lower>();
  }
  static Eigen::MatrixXd unpack(const Eigen::VectorXd& packed, int p) {
    Eigen::MatrixXd a(p, p);
    for (int r = 0; r < p; ++r)
      for (int s = 0; s <= r; ++s) a(r, s) = a(s, r) = packed(tri_index(r, s));
    return a;
  }
  static double llt_entry(const Eigen::Ref<const Eigen::VectorXd>& z, int off, int r, int s) {
    double acc = 0.0;
    for (int q = 0; q <= s; ++q) acc += z(off + tri_index(r, q)) * z(off + tri_index(s, q));
    return acc;
  }
  // Writes the Cholesky factor of P (shifted to be safely positive definite) into the slack block.
  static void set_factor(Eigen::Ref<Eigen::VectorXd> z, int off, const Eigen::MatrixXd& P) {
    const int p = static_cast<int>(P.rows());
    const double lmin = P.selfadjointView<Eigen::Lower>().eigenvalues().minCoeff();
    const double shift = lmin < 1e-3 ? 1e-3 - lmin : 0.0;
    Eigen::LLT<Eigen::MatrixXd> llt(P + shift * Eigen::MatrixXd::Identity(p, p));
    const Eigen::MatrixXd L = llt.matrixL();
    for (int r = 0; r < p; ++r)
      for (int s = 0; s <= r; ++s) z(off + tri_index(r, s)) = L(r, s);
  }
  // Jacobian entries of -(L L^T)(r, s) w.r.t. the slack block, in build_structure order.
  static void slack_jacobian(const Eigen::Ref<const Eigen::VectorXd>& z, int off, int r, int s, Number* values,
                             std::size_t& e) {
    for (int q = 0; q <= s; ++q) {
      if (r == s) {
        values[e++] = -2.0 * z(off + tri_index(r, q));
      } else {
        values[e++] = -z(off + tri_index(s, q));  // d/dL(r,q)
        values[e++] = -z(off + tri_index(r, q));  // d/dL(s,q)
      }
    }
  }
  void slack_structure(int row, int off, int r, int s) {
    for (int q = 0; q <= s; ++q) {
      jac_rows_.push_back(row);
      jac_cols_.push_back(off + tri_index(r, q));
      if (r != s) {
        jac_rows_.push_back(row);
        jac_cols_.push_back(off + tri_index(s, q));
      }
    }
  }

  void build_structure() {
    lin_nz_.resize(static_cast<std::size_t>(n_c1_));
    int row = 0;
    for (int k = 0; k < n_c1_; ++k) {
      const Eigen::MatrixXd& G = d_.cond_maps[static_cast<std::size_t>(k)];
      auto& nz = lin_nz_[static_cast<std::size_t>(k)];
      nz.resize(static_cast<std::size_t>(tm_));
      for (int r = 0; r < d_.m; ++r)
        for (int s = 0; s <= r; ++s, ++row) {
          const int t = tri_index(r, s);
          for (int v = 0; v < n_lin_; ++v)
            if (G(t, v) != 0.0) {
              nz[static_cast<std::size_t>(t)].push_back(v);
              jac_rows_.push_back(row);
              jac_cols_.push_back(lin_col(v));
            }
          slack_structure(row, c1_slack(k), r, s);
        }
    }
    mono_nz_.resize(static_cast<std::size_t>(n_b_));
    for (int j = 0; j < n_b_; ++j) {
      const Eigen::VectorXd& mono = d_.bound_monomials[static_cast<std::size_t>(j)];
      auto& nz = mono_nz_[static_cast<std::size_t>(j)];
      for (int i = 0; i < d_.n_monomials; ++i)
        if (mono(i) != 0.0) nz.push_back(i);
      for (int side = 0; side < 2; ++side) {
        const int off = side == 0 ? lo_slack(j) : hi_slack(j);
        for (int r = 0; r < d_.nx; ++r)
          for (int s = 0; s <= r; ++s, ++row) {
            if (side == 1 && r == s) {
              jac_rows_.push_back(row);
              jac_cols_.push_back(w_index_);
            }
            for (int i : nz) {
              jac_rows_.push_back(row);
              jac_cols_.push_back(i * tn_ + tri_index(r, s));
            }
            slack_structure(row, off, r, s);
          }
      }
    }
    // Hessian (lower triangle: row >= col), in eval_h order.
    for (int v = 0; v < n_lin_; ++v) {
      hess_rows_.push_back(lin_col(v));
      hess_cols_.push_back(lin_col(v));
    }
    auto block = [&](int off, int p) {
      for (int r = 0; r < p; ++r)
        for (int s = 0; s <= r; ++s)
          for (int q = 0; q <= s; ++q) {
            hess_rows_.push_back(off + tri_index(r, q));  // tri_index(r,q) >= tri_index(s,q) since r >= s
            hess_cols_.push_back(off + tri_index(s, q));
          }
    };
    for (int k = 0; k < n_c1_; ++k) block(c1_slack(k), d_.m);
    for (int j = 0; j < n_b_; ++j) {
      block(lo_slack(j), d_.nx);
      block(hi_slack(j), d_.nx);
    }
  }
};

}  // namespace

NlpResult solve_ccm_nlp(const NlpData& data) {
  if (data.initial_coefficients.size() != data.n_coef + data.n_rho)
    throw std::invalid_argument("solve_ccm_nlp: initial_coefficients has " +
                                std::to_string(data.initial_coefficients.size()) + " entries, expected " +
                                std::to_string(data.n_coef + data.n_rho));
  Ipopt::SmartPtr<CcmTnlp> nlp = new CcmTnlp(data);
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Options()->SetIntegerValue("print_level", data.print_level);
  app->Options()->SetStringValue("sb", "yes");
  app->Options()->SetNumericValue("tol", data.tolerance);
  app->Options()->SetNumericValue("constr_viol_tol", 1e-8);
  app->Options()->SetIntegerValue("max_iter", data.max_iterations);
  app->Options()->SetStringValue("mu_strategy", "adaptive");
  app->Options()->SetStringValue("hessian_approximation", "exact");
  if (app->Initialize() != Ipopt::Solve_Succeeded) throw std::runtime_error("solve_ccm_nlp: Ipopt failed to initialise");
  const Ipopt::ApplicationReturnStatus st = app->OptimizeTNLP(nlp);
  if (st == Ipopt::User_Requested_Stop) throw Interrupted("synthesize: Ipopt solve");
  NlpResult res = nlp->result;
  res.iterations = static_cast<int>(Ipopt::IsValid(app->Statistics()) ? app->Statistics()->IterationCount() : 0);
  switch (st) {
    case Ipopt::Solve_Succeeded: res.status = "Solve_Succeeded"; break;
    case Ipopt::Solved_To_Acceptable_Level: res.status = "Solved_To_Acceptable_Level"; break;
    case Ipopt::Infeasible_Problem_Detected: res.status = "Infeasible_Problem_Detected"; res.success = false; res.infeasible = true; break;
    case Ipopt::Maximum_Iterations_Exceeded: res.status = "Maximum_Iterations_Exceeded"; res.success = false; res.iteration_limit = true; break;
    case Ipopt::Restoration_Failed: res.status = "Restoration_Failed"; res.success = false; break;
    default: res.status = "Ipopt status " + std::to_string(static_cast<int>(st)); res.success = false; break;
  }
  return res;
}

}  // namespace ccmkit::offline::detail

namespace ccmkit::offline::detail {

std::pair<int, int> nlp_dimensions(const NlpData& data) {
  Ipopt::SmartPtr<CcmTnlp> nlp = new CcmTnlp(data);
  Ipopt::Index n = 0, m = 0, nj = 0, nh = 0;
  Ipopt::TNLP::IndexStyleEnum style;
  nlp->get_nlp_info(n, m, nj, nh, style);
  return {n, m};
}

std::pair<double, double> nlp_derivative_errors(const NlpData& data, const Eigen::VectorXd& z, const Eigen::VectorXd& y,
                                                double sigma) {
  Ipopt::SmartPtr<CcmTnlp> nlp = new CcmTnlp(data);
  Ipopt::Index n = 0, m = 0, nj = 0, nh = 0;
  Ipopt::TNLP::IndexStyleEnum style;
  nlp->get_nlp_info(n, m, nj, nh, style);
  if (z.size() != n || y.size() != m) throw std::invalid_argument("nlp_derivative_errors: wrong sizes");
  std::vector<Ipopt::Index> jr(static_cast<std::size_t>(nj)), jc(static_cast<std::size_t>(nj)),
      hr(static_cast<std::size_t>(nh)), hc(static_cast<std::size_t>(nh));
  std::vector<double> jv(static_cast<std::size_t>(nj)), hv(static_cast<std::size_t>(nh));
  nlp->eval_jac_g(n, z.data(), true, m, nj, jr.data(), jc.data(), nullptr);
  nlp->eval_jac_g(n, z.data(), true, m, nj, nullptr, nullptr, jv.data());
  nlp->eval_h(n, z.data(), true, sigma, m, y.data(), true, nh, hr.data(), hc.data(), nullptr);
  nlp->eval_h(n, z.data(), true, sigma, m, y.data(), true, nh, nullptr, nullptr, hv.data());
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(m, n), H = Eigen::MatrixXd::Zero(n, n);
  for (std::size_t e = 0; e < jv.size(); ++e) J(jr[e], jc[e]) += jv[e];
  for (std::size_t e = 0; e < hv.size(); ++e) {
    if (hr[e] < hc[e]) return {1e300, 1e300};  // must be the lower triangle
    H(hr[e], hc[e]) += hv[e];
    if (hr[e] != hc[e]) H(hc[e], hr[e]) += hv[e];
  }
  // Finite differences of g (Jacobian) and of the Lagrangian gradient (Hessian).
  auto g_at = [&](const Eigen::VectorXd& x) {
    Eigen::VectorXd g(m);
    nlp->eval_g(n, x.data(), true, m, g.data());
    return g;
  };
  auto lag_grad = [&](const Eigen::VectorXd& x) {
    Eigen::VectorXd gf(n);
    nlp->eval_grad_f(n, x.data(), true, gf.data());
    Eigen::MatrixXd Jx = Eigen::MatrixXd::Zero(m, n);
    std::vector<double> v(static_cast<std::size_t>(nj));
    nlp->eval_jac_g(n, x.data(), true, m, nj, nullptr, nullptr, v.data());
    for (std::size_t e = 0; e < v.size(); ++e) Jx(jr[e], jc[e]) += v[e];
    return Eigen::VectorXd(sigma * gf + Jx.transpose() * y);
  };
  const double h = 1e-6;
  double ej = 0.0, eh = 0.0;
  for (Ipopt::Index i = 0; i < n; ++i) {
    Eigen::VectorXd zp = z, zm = z;
    zp(i) += h;
    zm(i) -= h;
    const Eigen::VectorXd dj = (g_at(zp) - g_at(zm)) / (2 * h);
    ej = std::max(ej, (dj - J.col(i)).cwiseAbs().maxCoeff() / (1.0 + J.col(i).cwiseAbs().maxCoeff()));
    const Eigen::VectorXd dh = (lag_grad(zp) - lag_grad(zm)) / (2 * h);
    eh = std::max(eh, (dh - H.col(i)).cwiseAbs().maxCoeff() / (1.0 + H.col(i).cwiseAbs().maxCoeff()));
  }
  return {ej, eh};
}

}  // namespace ccmkit::offline::detail
