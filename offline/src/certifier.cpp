#include "ccmkit/offline/certifier.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <iostream>
#include <limits>
#include <stdexcept>
#include <string>
#include <mutex>
#include <nlopt.h>
#include <system_error>
#include <thread>
#include <vector>

#include "ccmkit/systems/interrupt.hpp"

namespace ccmkit::offline {
namespace {

constexpr int kPrimes[16] = {2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53};

void validate_box(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  if (lower.size() == 0 || lower.size() != upper.size())
    throw std::invalid_argument("certify: box lower has " + std::to_string(lower.size()) + " entries, upper " +
                                std::to_string(upper.size()) + "; expected equal and > 0");
  if (lower.size() > 16) throw std::invalid_argument("certify: dimension " + std::to_string(lower.size()) + " > 16");
  for (Eigen::Index i = 0; i < lower.size(); ++i)
    if (!std::isfinite(lower(i)) || !std::isfinite(upper(i)) || !(lower(i) < upper(i)))
      throw std::invalid_argument("certify: box dimension " + std::to_string(i) + " is [" + std::to_string(lower(i)) +
                                  ", " + std::to_string(upper(i)) + "], expected finite lower < upper");
}

// Keeps the k smallest-margin points (max-heap on margin).
struct WorstList {
  std::size_t k = 0;
  std::vector<ScoredPoint> heap;
  void offer(double margin, const Eigen::VectorXd& x) {
    auto cmp = [](const ScoredPoint& a, const ScoredPoint& b) { return a.margin < b.margin; };
    if (heap.size() < k) {
      heap.push_back({margin, x});
      std::push_heap(heap.begin(), heap.end(), cmp);
    } else if (k > 0 && margin < heap.front().margin) {
      std::pop_heap(heap.begin(), heap.end(), cmp);
      heap.back() = {margin, x};
      std::push_heap(heap.begin(), heap.end(), cmp);
    }
  }
};

struct Partial {
  double worst = std::numeric_limits<double>::infinity();
  Eigen::VectorXd worst_point;
  double cond = std::numeric_limits<double>::infinity();
  double lo = std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  double wmin = std::numeric_limits<double>::infinity();
  double wmax = -std::numeric_limits<double>::infinity();
  double kill = 0.0;
  WorstList wc, wb;
  long count = 0;
};

// margin(x) of the header, NaN-safe (a non-finite evaluation counts as a violation).
struct Margins {
  double cond, lower, upper, killing, total;
};
Margins point_margins(const PointConditions& c, double eps, double w_lower, double w_upper, double killing_tolerance) {
  Margins m{};
  m.cond = std::isfinite(c.condition_max_eig) ? -eps - c.condition_max_eig : -1e300;
  m.lower = std::isfinite(c.w_min_eig) ? c.w_min_eig - w_lower : -1e300;
  m.upper = std::isfinite(c.w_max_eig) ? w_upper - c.w_max_eig : -1e300;
  // C2 only where it was evaluated (killing_max_abs >= 0; NaN counts as a violation).
  const bool killing_checked = !(c.killing_max_abs < 0.0);
  // In units of W's eigenvalues (max(1, lambda_max(W)) - |K| / tol_K), so that a C2 that holds to
  // round-off never becomes the reported worst margin, and any |K| > tol_K max(1, lambda_max(W)) fails.
  m.killing = !killing_checked ? std::numeric_limits<double>::infinity()
              : std::isfinite(c.killing_max_abs)
                  ? std::max(1.0, c.w_max_eig) - c.killing_max_abs / std::max(killing_tolerance, 1e-300)
                  : -1e300;
  m.total = std::min({m.cond, m.lower, m.upper, m.killing});
  return m;
}

struct LocalSearchData {
  const PointEvaluator* eval = nullptr;
  double eps = 0.0, w_lower = 0.0, w_upper = 0.0, killing_tolerance = 0.0;
  long evaluations = 0;
  double best = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_x;
};

double local_objective(unsigned n, const double* x, double* grad, void* data) {
  auto* d = static_cast<LocalSearchData*>(data);
  if (grad != nullptr)
    for (unsigned i = 0; i < n; ++i) grad[i] = 0.0;  // BOBYQA is derivative-free; never asked
  const Eigen::VectorXd xv = Eigen::Map<const Eigen::VectorXd>(x, static_cast<Eigen::Index>(n));
  const double m = point_margins((*d->eval)(xv), d->eps, d->w_lower, d->w_upper, d->killing_tolerance).total;
  ++d->evaluations;
  if (m < d->best) {
    d->best = m;
    d->best_x = xv;
  }
  return std::max(m, -1e30);  // keep NLopt's arithmetic finite
}

}  // namespace

Eigen::VectorXd halton_point(long index, int dim) {
  if (index < 1 || dim < 1 || dim > 16)
    throw std::invalid_argument("halton_point: index " + std::to_string(index) + ", dim " + std::to_string(dim) +
                                ", expected index >= 1 and 1 <= dim <= 16");
  Eigen::VectorXd p(dim);
  for (int d = 0; d < dim; ++d) {
    const long b = kPrimes[d];
    double f = 1.0, r = 0.0;
    long i = index;
    while (i > 0) {
      f /= static_cast<double>(b);
      r += f * static_cast<double>(i % b);
      i /= b;
    }
    p(d) = r;
  }
  return p;
}

std::vector<Eigen::VectorXd> dense_points(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                                          const CertifySettings& s) {
  validate_box(lower, upper);
  const int n = static_cast<int>(lower.size());
  std::vector<Eigen::VectorXd> pts;
  const Eigen::VectorXd centre = 0.5 * (lower + upper);
  // Tensor grid.
  std::vector<int> dims = s.grid_dims;
  if (dims.empty())
    for (int i = 0; i < n; ++i) dims.push_back(i);
  for (int d : dims)
    if (d < 0 || d >= n) throw std::invalid_argument("certify: grid dimension " + std::to_string(d) + " out of range");
  if (s.grid_budget > 0 && !dims.empty()) {
    int g = 2;
    while (std::pow(static_cast<double>(g + 1), static_cast<double>(dims.size())) <= static_cast<double>(s.grid_budget)) ++g;
    long total = 1;
    for (std::size_t i = 0; i < dims.size(); ++i) total *= g;
    for (long idx = 0; idx < total; ++idx) {
      Eigen::VectorXd x = centre;
      long rem = idx;
      for (int d : dims) {
        const long k = rem % g;
        rem /= g;
        x(d) = lower(d) + (upper(d) - lower(d)) * static_cast<double>(k) / static_cast<double>(g - 1);
      }
      pts.push_back(x);
    }
  }
  // Halton points (skipping the first few, which cluster at the origin of [0,1)^n).
  for (long i = 0; i < s.quasi_random_points; ++i) {
    if ((i & 65535) == 65535) throw_if_interrupted("certify");  // the calling thread: may throw
    pts.push_back(lower + (upper - lower).cwiseProduct(halton_point(i + 20, n)));
  }
  if (s.vertices) {
    for (long v = 0; v < (1L << n); ++v) {
      Eigen::VectorXd x(n);
      for (int d = 0; d < n; ++d) x(d) = ((v >> d) & 1) ? upper(d) : lower(d);
      pts.push_back(x);
    }
  }
  return pts;
}

namespace {
/// Runs work(t) for t = 0..n-1, t = 0 on the calling thread. Exception-safe where raw std::threads
/// are not: a thread that cannot be started, or an exception inside work, sets `stop` (the workers
/// poll it), every started thread is joined (a joinable std::thread destroyed would terminate the
/// process), and the first exception is rethrown on the calling thread.
template <class Work>
void run_on_threads(int n, Work&& work, std::atomic<bool>& stop) {
  std::exception_ptr first;
  std::mutex m;
  auto guarded = [&](int t) {
    try {
      work(t);
    } catch (...) {
      stop.store(true);
      std::lock_guard<std::mutex> lock(m);
      if (!first) first = std::current_exception();
    }
  };
  std::vector<std::thread> threads;
  try {
    for (int t = 1; t < n; ++t) threads.emplace_back(guarded, t);
  } catch (const std::system_error& e) {
    stop.store(true);
    for (auto& th : threads) th.join();
    throw std::runtime_error("certify: could not start " + std::to_string(n) + " threads (" + e.what() +
                             "); use fewer threads");
  }
  guarded(0);
  for (auto& th : threads) th.join();
  if (first) std::rethrow_exception(first);
}
}  // namespace

CertificateResult certify_region(const PointEvaluator& eval, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                                 double eps, double w_lower, double w_upper, const CertifySettings& s) {
  if (!(eps >= 0.0)) throw std::invalid_argument("certify: eps = " + std::to_string(eps) + ", expected >= 0");
  const std::vector<Eigen::VectorXd> pts = dense_points(lower, upper, s);
  const int nthreads = std::max(1, s.threads);
  std::vector<Partial> parts(static_cast<std::size_t>(nthreads));
  const std::size_t total = pts.size();
  std::atomic<bool> interrupted{false};  // ccmkit/systems/interrupt.hpp: polled every 256 points
  auto work = [&](int t) {
    Partial& p = parts[static_cast<std::size_t>(t)];
    p.wc.k = p.wb.k = static_cast<std::size_t>(std::max(0, s.keep_worst));
    for (std::size_t i = static_cast<std::size_t>(t); i < total; i += static_cast<std::size_t>(nthreads)) {
      if ((p.count & 255) == 0 && (interrupted.load(std::memory_order_relaxed) || interrupt_requested())) {
        interrupted.store(true, std::memory_order_relaxed);
        break;
      }
      const PointConditions c = eval(pts[i]);
      // NaN-safe: a non-finite evaluation counts as a violation.
      const Margins mm = point_margins(c, eps, w_lower, w_upper, s.killing_tolerance);
      const double mc = mm.cond, ml = mm.lower, mu = mm.upper, mk = mm.killing, m = mm.total;
      if (!(c.killing_max_abs < 0.0))
        p.kill = std::max(p.kill, std::isfinite(c.killing_max_abs) ? c.killing_max_abs : 1e300);
      if (m < p.worst) {
        p.worst = m;
        p.worst_point = pts[i];
      }
      p.cond = std::min(p.cond, mc);
      p.lo = std::min(p.lo, ml);
      p.hi = std::min(p.hi, mu);
      p.wmin = std::min(p.wmin, c.w_min_eig);
      p.wmax = std::max(p.wmax, c.w_max_eig);
      p.wc.offer(std::min(mc, mk), pts[i]);
      p.wb.offer(std::min(ml, mu), pts[i]);
      ++p.count;
      if (s.progress && t == 0 && (p.count % 20000) == 0)
        std::cerr << "  certify: " << p.count * nthreads << " / " << total << " points\r" << std::flush;
    }
  };
  run_on_threads(nthreads, work, interrupted);
  if (interrupted.load()) throw Interrupted("certify");
  if (s.progress) std::cerr << "  certify: " << total << " / " << total << " points\n";

  CertificateResult r;
  r.worst_margin = std::numeric_limits<double>::infinity();
  r.worst_condition_margin = r.worst_lower_margin = r.worst_upper_margin = std::numeric_limits<double>::infinity();
  r.w_min = std::numeric_limits<double>::infinity();
  r.w_max = -std::numeric_limits<double>::infinity();
  for (auto& p : parts) {
    r.points_checked += p.count;
    if (p.count > 0 && p.worst < r.worst_margin) {
      r.worst_margin = p.worst;
      r.worst_point = p.worst_point;
    }
    r.worst_condition_margin = std::min(r.worst_condition_margin, p.cond);
    r.worst_lower_margin = std::min(r.worst_lower_margin, p.lo);
    r.worst_upper_margin = std::min(r.worst_upper_margin, p.hi);
    r.w_min = std::min(r.w_min, p.wmin);
    r.w_max = std::max(r.w_max, p.wmax);
    r.worst_killing_violation = std::max(r.worst_killing_violation, p.kill);
    r.worst_condition.insert(r.worst_condition.end(), p.wc.heap.begin(), p.wc.heap.end());
    r.worst_bounds.insert(r.worst_bounds.end(), p.wb.heap.begin(), p.wb.heap.end());
  }
  auto asc = [](const ScoredPoint& a, const ScoredPoint& b) { return a.margin < b.margin; };
  std::sort(r.worst_condition.begin(), r.worst_condition.end(), asc);
  std::sort(r.worst_bounds.begin(), r.worst_bounds.end(), asc);
  const auto k = static_cast<std::size_t>(std::max(0, s.keep_worst));
  if (r.worst_condition.size() > k) r.worst_condition.resize(k);
  if (r.worst_bounds.size() > k) r.worst_bounds.resize(k);

  if (s.local_search_starts > 0) {
    // Starts: the worst condition and bound points, alternately, without duplicates.
    std::vector<Eigen::VectorXd> starts;
    for (std::size_t i = 0; static_cast<int>(starts.size()) < s.local_search_starts &&
                            (i < r.worst_condition.size() || i < r.worst_bounds.size());
         ++i)
      for (const auto* list : {&r.worst_condition, &r.worst_bounds})
        if (i < list->size() && static_cast<int>(starts.size()) < s.local_search_starts) {
          const Eigen::VectorXd& x = (*list)[i].x;
          bool dup = false;
          for (const auto& y : starts) dup = dup || (x - y).cwiseAbs().maxCoeff() == 0.0;
          if (!dup) starts.push_back(x);
        }
    const unsigned n = static_cast<unsigned>(lower.size());
    std::vector<LocalSearchData> results(starts.size());
    std::mutex next_mutex;
    std::size_t next = 0;
    auto local_work = [&] {
      for (;;) {
        std::size_t i;
        {
          std::lock_guard<std::mutex> lock(next_mutex);
          if (next >= starts.size()) return;
          i = next++;
        }
        LocalSearchData& d = results[i];
        d.eval = &eval;
        d.eps = eps;
        d.w_lower = w_lower;
        d.w_upper = w_upper;
        d.killing_tolerance = s.killing_tolerance;
        nlopt_opt opt = nlopt_create(NLOPT_LN_BOBYQA, n);
        nlopt_set_lower_bounds(opt, lower.data());
        nlopt_set_upper_bounds(opt, upper.data());
        nlopt_set_min_objective(opt, local_objective, &d);
        nlopt_set_maxeval(opt, std::max(10, s.local_search_evaluations));
        const Eigen::VectorXd step = 0.05 * (upper - lower);
        nlopt_set_initial_step(opt, step.data());
        std::vector<double> x(starts[i].data(), starts[i].data() + n);
        double f = 0.0;
        nlopt_optimize(opt, x.data(), &f);  // any return code: the best point evaluated is what counts
        nlopt_destroy(opt);
      }
    };
    std::atomic<bool> unused_stop{false};
    run_on_threads(nthreads, [&](int) { local_work(); }, unused_stop);
    for (const auto& d : results) {
      r.local_evaluations += d.evaluations;
      if (d.best < r.local_worst_margin) {
        r.local_worst_margin = d.best;
        r.local_worst_point = d.best_x;
      }
    }
    // Violations found by the local search join the worst lists (the exchange loop adds them as samples).
    bool added = false;
    for (const auto& d : results)
      if (d.best < 0.0 && d.best_x.size() == lower.size()) {
        r.worst_condition.push_back({d.best, d.best_x});
        r.worst_bounds.push_back({d.best, d.best_x});
        added = true;
      }
    if (added) {
      std::sort(r.worst_condition.begin(), r.worst_condition.end(), asc);
      std::sort(r.worst_bounds.begin(), r.worst_bounds.end(), asc);
    }
    if (r.local_worst_margin < r.worst_margin) {
      r.worst_margin = r.local_worst_margin;
      r.worst_point = r.local_worst_point;
    }
  }
  return r;
}

}  // namespace ccmkit::offline
