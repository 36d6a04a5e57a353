// The sampled CCM conditions as a semidefinite program, solved with DSDP (the convex back end of
// `ccmkit synthesize --solver sdp`).
//
// For a fixed lambda every sampled condition is affine in the metric coefficients c (and rho), so
// instead of the NLP's Cholesky slacks each condition is one linear matrix inequality (LMI) block
//
//   F_k(y) = F_k0 + sum_v F_kv y_v >= 0,     y = [t; w_upper],   [c; rho] = N t,
//
// with N a basis of the null space of the linear equalities (the Killing condition C2 at samples;
// N = I without them). Blocks: per C1 sample G_k [c; rho] - eps I >= 0 (G_k = minus the condition
// matrix, ccm_nlp.hpp); per bound sample W(x_j) - w_lower I >= 0 and w_upper I - W(x_j) >= 0; one
// 1x1 block w_upper <= cap. Objective: minimise w_upper (w_lower is fixed: C1 is homogeneous in W).
//
// Two interior-point solvers from Debian take the same blocks:
//  - SDPA (primal-dual, HKM search direction; K. Fujisawa, M. Kojima, M. Nakata, M. Yamashita):
//    min c^T x  s.t.  sum_v F_v x_v - F_0 >= 0, so x = y, F_0 = -F_k0, c = e_{w_upper};
//  - DSDP (dual scaling; S. Benson, Y. Ye): max b^T y  s.t.  C - sum_v A_v y_v >= 0, so C = F_k0,
//    A_v = -F_kv, b = -e_{w_upper}. Its packed storage (format 'P') puts entry (r, s), r >= s, at
//    r (r + 1) / 2 + s: exactly tri_index.
// SDPA is the default: timed against DSDP and CSDP with the stand-alone programs on the same problems
// (write_sdpa_sparse), it was the fastest (docs/benchmarks.md). Every solution is checked here
// independently (smallest eigenvalue of every block at the returned y) before it counts as a success.

#include <dsdp/dsdp5.h>
#include <sdpa_call.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <cmath>
#include <ostream>
#include <stdexcept>
#include <string>

#include "ccm_nlp.hpp"

namespace ccmkit::offline::detail {
namespace {

// F(y) = F.col(0) + sum_v F.col(1 + v) y_v, packed lower triangle.
struct LmiBlock {
  int size = 0;
  Eigen::MatrixXd F;
};

struct LmiProblem {
  Eigen::MatrixXd basis;  // N: [c; rho] = N t; empty when there are no equalities (N = I)
  int n_lin = 0;          // size of [c; rho]
  int n_t = 0;            // free variables t
  std::vector<LmiBlock> blocks;
  int n_y() const { return n_t + 1; }  // [t; w_upper]
};

Eigen::MatrixXd null_space_basis(const Eigen::MatrixXd& E, int n) {
  Eigen::BDCSVD<Eigen::MatrixXd> svd(E, Eigen::ComputeFullV);
  const Eigen::VectorXd& sv = svd.singularValues();
  const double tol = 1e-9 * std::max(1.0, sv.size() > 0 ? sv(0) : 0.0);
  int rank = 0;
  for (Eigen::Index i = 0; i < sv.size(); ++i)
    if (sv(i) > tol) ++rank;
  return svd.matrixV().rightCols(n - rank);
}

LmiProblem build_problem(const NlpData& d) {
  if (d.nx <= 0 || d.m <= 0 || d.n_coef <= 0 || d.n_rho < 0)
    throw std::invalid_argument("solve_ccm_sdp: sizes nx " + std::to_string(d.nx) + ", m " + std::to_string(d.m) +
                                ", n_coef " + std::to_string(d.n_coef) + ", expected positive");
  LmiProblem P;
  P.n_lin = d.n_coef + d.n_rho;
  if (d.equalities.rows() > 0) {
    if (d.equalities.cols() != P.n_lin)
      throw std::invalid_argument("solve_ccm_sdp: equalities have " + std::to_string(d.equalities.cols()) +
                                  " columns, expected n_coef + n_rho = " + std::to_string(P.n_lin));
    P.basis = null_space_basis(d.equalities, P.n_lin);
    P.n_t = static_cast<int>(P.basis.cols());
    if (P.n_t == 0) throw std::invalid_argument("solve_ccm_sdp: the equalities (Killing condition) admit only W = 0");
  } else {
    P.n_t = P.n_lin;
  }
  const int tn = tri_size(d.nx), tm = tri_size(d.m);
  const int nl = P.n_lin;
  // A block given in z = [c; rho] coordinates: Fz = [const | lin (n_lin) | w_upper].
  auto add = [&](int size, const Eigen::MatrixXd& Fz) {
    LmiBlock b;
    b.size = size;
    b.F.resize(Fz.rows(), 1 + P.n_y());
    b.F.col(0) = Fz.col(0);
    if (P.basis.size() > 0)
      b.F.middleCols(1, P.n_t) = Fz.middleCols(1, nl) * P.basis;
    else
      b.F.middleCols(1, P.n_t) = Fz.middleCols(1, nl);
    b.F.col(1 + P.n_t) = Fz.col(1 + nl);
    P.blocks.push_back(std::move(b));
  };
  for (const Eigen::MatrixXd& G : d.cond_maps) {
    if (G.rows() != tm || G.cols() != nl)
      throw std::invalid_argument("solve_ccm_sdp: condition map is " + std::to_string(G.rows()) + "x" +
                                  std::to_string(G.cols()) + ", expected " + std::to_string(tm) + "x" + std::to_string(nl));
    Eigen::MatrixXd Fz = Eigen::MatrixXd::Zero(tm, nl + 2);
    for (int r = 0; r < d.m; ++r) Fz(tri_index(r, r), 0) = -d.eps;
    Fz.middleCols(1, nl) = G;
    add(d.m, Fz);
  }
  for (const Eigen::VectorXd& mono : d.bound_monomials) {
    if (mono.size() != d.n_monomials)
      throw std::invalid_argument("solve_ccm_sdp: bound sample has " + std::to_string(mono.size()) + " monomials, expected " +
                                  std::to_string(d.n_monomials));
    Eigen::MatrixXd lo = Eigen::MatrixXd::Zero(tn, nl + 2), hi = Eigen::MatrixXd::Zero(tn, nl + 2);
    for (int i = 0; i < d.n_monomials; ++i)
      for (int t = 0; t < tn; ++t) {
        lo(t, 1 + i * tn + t) = mono(i);
        hi(t, 1 + i * tn + t) = -mono(i);
      }
    for (int r = 0; r < d.nx; ++r) {
      lo(tri_index(r, r), 0) = -d.w_lower;
      hi(tri_index(r, r), nl + 1) = 1.0;
    }
    add(d.nx, lo);
    add(d.nx, hi);
  }
  Eigen::MatrixXd cap = Eigen::MatrixXd::Zero(1, nl + 2);
  cap(0, 0) = d.w_upper_cap;
  cap(0, nl + 1) = -1.0;
  add(1, cap);
  return P;
}

Eigen::MatrixXd unpack(const Eigen::VectorXd& packed, int p) {
  Eigen::MatrixXd a(p, p);
  for (int r = 0; r < p; ++r)
    for (int s = 0; s <= r; ++s) a(r, s) = a(s, r) = packed(tri_index(r, s));
  return a;
}

// Smallest eigenvalue over the blocks at y, each relative to 1 + the block's constant term.
double worst_block_eigenvalue(const LmiProblem& P, const Eigen::VectorXd& y) {
  Eigen::VectorXd one_y(1 + y.size());
  one_y << 1.0, y;
  double worst = std::numeric_limits<double>::infinity();
  for (const LmiBlock& b : P.blocks) {
    const Eigen::MatrixXd M = unpack(b.F * one_y, b.size);
    const double e = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(M, Eigen::EigenvaluesOnly).eigenvalues().minCoeff();
    worst = std::min(worst, e / (1.0 + b.F.col(0).cwiseAbs().maxCoeff()));
  }
  return worst;
}

void check_dsdp(int info, const char* what) {
  if (info != 0) throw std::runtime_error(std::string("solve_ccm_sdp: DSDP ") + what + " failed (code " + std::to_string(info) + ")");
}

}  // namespace

NlpResult solve_ccm_sdpa(const NlpData& d) {
  const LmiProblem P = build_problem(d);
  const int ny = P.n_y();
  const int nblocks = static_cast<int>(P.blocks.size());
  // SDPA writes its diagnostics ("cholesky miss condition ...") to std::cout; they would mix with
  // the command line's output. They are captured for the duration of the solve and shown only with
  // print_level > 0. (synthesize calls this from one thread.)
  struct CoutCapture {
    std::ostringstream text;
    std::streambuf* saved;
    bool active;
    explicit CoutCapture(bool on) : saved(std::cout.rdbuf()), active(on) {
      if (active) std::cout.rdbuf(text.rdbuf());
    }
    ~CoutCapture() {
      if (active) std::cout.rdbuf(saved);
    }
    CoutCapture(const CoutCapture&) = delete;
    CoutCapture& operator=(const CoutCapture&) = delete;
  } capture(d.print_level <= 0);
  SDPA sdpa;
  sdpa.setParameterType(SDPA::PARAMETER_DEFAULT);
  sdpa.setParameterMaxIteration(d.max_iterations);
  sdpa.setParameterEpsilonStar(std::max(1e-9, d.tolerance));
  sdpa.setParameterEpsilonDash(std::max(1e-9, d.tolerance));
  sdpa.setDisplay(d.print_level > 0 ? stdout : nullptr);
  sdpa.setResultFile(nullptr);
  sdpa.setNumThreads(1);
  sdpa.inputConstraintNumber(ny);
  sdpa.inputBlockNumber(nblocks);
  for (int b = 0; b < nblocks; ++b) {
    sdpa.inputBlockSize(b + 1, P.blocks[static_cast<std::size_t>(b)].size);
    sdpa.inputBlockType(b + 1, SDPA::SDP);
  }
  sdpa.initializeUpperTriangleSpace();
  sdpa.inputCVec(ny, 1.0);
  for (int b = 0; b < nblocks; ++b) {
    const LmiBlock& blk = P.blocks[static_cast<std::size_t>(b)];
    for (int c = 0; c <= ny; ++c)
      for (int r = 0; r < blk.size; ++r)
        for (int s = 0; s <= r; ++s) {
          const double v = blk.F(tri_index(r, s), c);
          if (v != 0.0) sdpa.inputElement(c, b + 1, s + 1, r + 1, c == 0 ? -v : v);
        }
  }
  sdpa.initializeUpperTriangle();
  sdpa.initializeSolve();
  sdpa.solve();
  NlpResult res;
  res.iterations = sdpa.getIteration();
  const SDPA::PhaseType phase = sdpa.getPhaseValue();
  char phase_name[64] = {0};
  sdpa.getPhaseString(phase_name);
  const double* xv = sdpa.getResultXVec();
  Eigen::VectorXd y = Eigen::Map<const Eigen::VectorXd>(xv, ny);
  sdpa.terminate();
  const Eigen::VectorXd t = y.head(P.n_t);
  res.coefficients = P.basis.size() > 0 ? Eigen::VectorXd(P.basis * t) : t;
  res.w_upper = y(P.n_t);
  const double worst = worst_block_eigenvalue(P, y);
  res.max_constraint_violation = std::max(0.0, -worst);
  // SDPA's primal is our LMI problem: it is infeasible when SDPA reports pINF_dFEAS, pdINF or an
  // unbounded dual (dUNBD). Decided on the phase text (getPhaseValue's enum disagreed with the
  // text in this Debian build).
  std::string phase_text(phase_name);
  phase_text.erase(phase_text.find_last_not_of(' ') + 1);
  (void)phase;
  const bool infeasible = phase_text == "pINF_dFEAS" || phase_text == "pdINF" || phase_text == "dUNBD";
  res.infeasible = infeasible;
  res.iteration_limit = !infeasible && res.iterations >= d.max_iterations;
  res.status = "SDPA " + phase_text + (infeasible ? ": the LMIs are infeasible" : "") +
               (res.iteration_limit ? ": iteration limit reached" : "");
  res.success = !infeasible && y.allFinite() && worst >= -1e-7;
  return res;
}

NlpResult solve_ccm_sdp(const NlpData& d) {
  const LmiProblem P = build_problem(d);
  const int ny = P.n_y();
  const int nblocks = static_cast<int>(P.blocks.size());
  DSDP dsdp = nullptr;
  SDPCone cone = nullptr;
  check_dsdp(DSDPCreate(ny, &dsdp), "DSDPCreate");
  // DSDP keeps pointers to the data arrays: they must outlive DSDPSolve.
  std::vector<std::vector<int>> ind;
  std::vector<std::vector<double>> val;
  ind.reserve(static_cast<std::size_t>(nblocks) * static_cast<std::size_t>(ny + 1));
  val.reserve(ind.capacity());
  NlpResult res;
  try {
    check_dsdp(DSDPCreateSDPCone(dsdp, nblocks, &cone), "DSDPCreateSDPCone");
    for (int b = 0; b < nblocks; ++b) {
      const LmiBlock& blk = P.blocks[static_cast<std::size_t>(b)];
      check_dsdp(SDPConeSetBlockSize(cone, b, blk.size), "SDPConeSetBlockSize");
      for (int c = 0; c <= ny; ++c) {
        std::vector<int> ix;
        std::vector<double> vx;
        for (Eigen::Index t = 0; t < blk.F.rows(); ++t) {
          const double v = blk.F(t, c);
          if (v != 0.0) {
            ix.push_back(static_cast<int>(t));
            vx.push_back(c == 0 ? v : -v);  // C = F0, A_v = -F_v
          }
        }
        if (ix.empty()) continue;
        ind.push_back(std::move(ix));
        val.push_back(std::move(vx));
        check_dsdp(SDPConeSetASparseVecMat(cone, b, c, blk.size, 1.0, 0, ind.back().data(), val.back().data(),
                                           static_cast<int>(ind.back().size())),
                   "SDPConeSetASparseVecMat");
      }
    }
    for (int v = 1; v <= ny; ++v) check_dsdp(DSDPSetDualObjective(dsdp, v, v == ny ? -1.0 : 0.0), "DSDPSetDualObjective");
    check_dsdp(DSDPSetGapTolerance(dsdp, std::max(1e-9, d.tolerance)), "DSDPSetGapTolerance");
    check_dsdp(DSDPSetMaxIts(dsdp, d.max_iterations), "DSDPSetMaxIts");
    check_dsdp(DSDPSetYBounds(dsdp, -1e8, 1e8), "DSDPSetYBounds");
    check_dsdp(DSDPSetStandardMonitor(dsdp, d.print_level > 0 ? 1 : 0), "DSDPSetStandardMonitor");
    check_dsdp(DSDPSetup(dsdp), "DSDPSetup");
    const int solve_info = DSDPSolve(dsdp);
    DSDPTerminationReason reason = DSDP_CONVERGED;
    DSDPSolutionType type = DSDP_PDUNKNOWN;
    DSDPStopReason(dsdp, &reason);
    DSDPGetSolutionType(dsdp, &type);
    int its = 0;
    DSDPGetIts(dsdp, &its);
    res.iterations = its;
    Eigen::VectorXd y(ny);
    check_dsdp(DSDPGetY(dsdp, y.data(), ny), "DSDPGetY");
    DSDPDestroy(dsdp);
    dsdp = nullptr;

    const Eigen::VectorXd t = y.head(P.n_t);
    res.coefficients = P.basis.size() > 0 ? Eigen::VectorXd(P.basis * t) : t;
    res.w_upper = y(P.n_t);
    const double worst = worst_block_eigenvalue(P, y);
    res.max_constraint_violation = std::max(0.0, -worst);
    const bool feasible = y.allFinite() && worst >= -1e-7;
    switch (type) {
      case DSDP_PDFEASIBLE: res.status = "DSDP pdFEAS"; break;
      case DSDP_INFEASIBLE: res.status = "DSDP: the LMIs are infeasible"; break;
      case DSDP_UNBOUNDED: res.status = "DSDP: unbounded"; break;
      default: res.status = "DSDP: feasibility unknown"; break;
    }
    if (reason != DSDP_CONVERGED) res.status += " (stop reason " + std::to_string(static_cast<int>(reason)) + ")";
    res.infeasible = type == DSDP_INFEASIBLE || type == DSDP_UNBOUNDED;
    res.iteration_limit = reason == DSDP_MAX_IT;
    if (res.iteration_limit) res.status += ": iteration limit reached";
    if (solve_info != 0) res.status += " (DSDPSolve code " + std::to_string(solve_info) + ")";
    res.success = feasible && type != DSDP_INFEASIBLE && type != DSDP_UNBOUNDED;
  } catch (...) {
    if (dsdp != nullptr) DSDPDestroy(dsdp);
    throw;
  }
  return res;
}

void write_sdpa_sparse(const NlpData& d, std::ostream& os) {
  const LmiProblem P = build_problem(d);
  const int ny = P.n_y();
  os << "\"ccmkit sampled CCM LMIs: min w_upper, variables [t; w_upper]\n" << ny << "\n" << P.blocks.size() << "\n";
  for (const LmiBlock& b : P.blocks) os << b.size << " ";
  os << "\n";
  for (int v = 0; v < ny; ++v) os << (v == ny - 1 ? 1 : 0) << " ";
  os << "\n";
  os.precision(17);
  // SDPA: sum_v F_v x_v - F_0 >= 0, entries "matrix block i j value" with i <= j, 1-based.
  for (std::size_t b = 0; b < P.blocks.size(); ++b) {
    const LmiBlock& blk = P.blocks[b];
    for (int c = 0; c <= ny; ++c)
      for (int r = 0; r < blk.size; ++r)
        for (int s = 0; s <= r; ++s) {
          const double v = blk.F(tri_index(r, s), c);
          if (v != 0.0) os << c << " " << b + 1 << " " << s + 1 << " " << r + 1 << " " << (c == 0 ? -v : v) << "\n";
        }
  }
}

}  // namespace ccmkit::offline::detail
