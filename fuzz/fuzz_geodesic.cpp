// libFuzzer harness: ccm's geodesic solver (GeodesicSolver::solve) with random polynomial dual
// metrics W(x) (random monomials, random symmetric coefficients: definite, indefinite, huge, NaN),
// random end points and random solver settings. Contract: invalid settings throw
// std::invalid_argument from the constructor; solve never throws, never crashes, and a result whose
// metric was positive definite on the curve, from finite end points, has a finite energy >= 0 and
// starts and ends at the end points.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>

#include "ccmkit/ccm/geodesic.hpp"
#include "ccmkit/ccm/metric.hpp"
#include "fuzz_input.hpp"

namespace {
constexpr int kNX = 3, kTerms = 6, kMaxDegree = 6, kMaxNodes = 12;
using Metric = ccmkit::ccm::PolynomialDualMetric<double, kNX, kTerms>;
using Solver = ccmkit::ccm::GeodesicSolver<double, kNX, kMaxDegree, kMaxNodes>;
using State = Metric::State;
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ccmkit::fuzz::FuzzInput in(data, size);
  ccmkit::ccm::GeodesicSettings gs;
  gs.degree = static_cast<int>(in.range(0, kMaxDegree + 1));
  gs.nodes = static_cast<int>(in.range(0, kMaxNodes + 1));
  gs.max_iterations = static_cast<int>(in.range(-1, 30));
  const std::uint8_t tol = in.byte();
  gs.tolerance = tol < 250 ? std::pow(10.0, -1.0 - tol % 15) : (tol == 250 ? 0.0 : (tol == 251 ? 1.0 : NAN));
  gs.constant_metric_fast_path = (in.byte() & 1) != 0;
  Metric m;
  m.basis.n_terms = static_cast<int>(in.range(1, kTerms));
  m.basis.n_dep = static_cast<int>(in.range(0, kNX));
  for (int a = 0; a < m.basis.n_dep; ++a) m.basis.dep[a] = (a + static_cast<int>(in.range(0, kNX - 1))) % kNX;
  // Distinct dependencies (the file reader guarantees it): drop duplicates.
  int kept = 0;
  for (int a = 0; a < m.basis.n_dep; ++a) {
    bool dup = false;
    for (int b = 0; b < kept; ++b) dup = dup || m.basis.dep[b] == m.basis.dep[a];
    if (!dup) m.basis.dep[kept++] = m.basis.dep[a];
  }
  m.basis.n_dep = kept;
  for (int i = 0; i < m.basis.n_terms; ++i)
    for (int a = 0; a < kNX; ++a) m.basis.exponent[i][a] = a < kept ? static_cast<int>(in.range(0, 4)) : 0;
  for (int i = 0; i < kTerms; ++i) {
    Metric::Matrix C = Metric::Matrix::Zero();
    if (i < m.basis.n_terms) {
      for (int r = 0; r < kNX; ++r)
        for (int c = r; c < kNX; ++c) C(r, c) = C(c, r) = in.real(2.0);
      if (i == 0 && (in.byte() & 1)) C += 3.0 * Metric::Matrix::Identity();  // often definite
    }
    m.coefficient[i] = C;
  }
  State a, b;
  for (int i = 0; i < kNX; ++i) a(i) = in.real(3.0);
  for (int i = 0; i < kNX; ++i) b(i) = in.real(3.0);
  try {
    const Solver solver(gs);
    Solver::Result r, again;
    solver.solve(m, a, b, nullptr, r);
    solver.solve(m, a, b, &r, again);  // warm start from the first result
    for (const Solver::Result* res : {&r, &again}) {
      if (!res->metric_positive_definite || !a.allFinite() || !b.allFinite()) continue;
      if (a.cwiseAbs().maxCoeff() > 1e6 || b.cwiseAbs().maxCoeff() > 1e6) continue;  // overflow is allowed there
      if (!std::isfinite(res->energy) || res->energy < -1e-9 * (1.0 + std::abs(res->energy))) __builtin_trap();
      State g0, gs0, g1, gs1;
      res->evaluate(0.0, g0, gs0);
      res->evaluate(1.0, g1, gs1);
      if ((g0 - a).norm() > 1e-8 * (1.0 + a.norm()) || (g1 - b).norm() > 1e-8 * (1.0 + b.norm())) __builtin_trap();
    }
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
