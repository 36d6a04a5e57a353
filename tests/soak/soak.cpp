// Soak run (docs/reliability.md): every CPU controller x feedback runs a long closed loop on the
// circle task of the comparison program at its harder disturbance setting (control noise whose
// variance is 200 x Sigma, velocity kicks of std 1 m/s every 50 steps, the robust cost), and checks
//   - no exception and no non-finite control, state or report in any step,
//   - no growth in memory after warm-up: the live heap (bytes allocated and not freed, from the
//     allocator itself) must not grow by more than a few KiB, and the resident set size (sampled
//     every 500 steps from /proc) is reported with a coarser bound (see below),
//   - a bounded ratio of the 99th-percentile to the median step time.
// Meant to be built with ASan + UBSan (CCMKIT_SANITIZE=ON); not a ctest entry (10^4 steps per
// combination take minutes under the sanitizers). Usage:
//   ccmkit_soak [--steps N] [--warmup-steps W] [--samples N] [--horizon T] [--only SUBSTRING]
//               [--max-heap-growth-kib H] [--max-rss-growth-kib K] [--max-p99-ratio R] [--report FILE]
// Growth is measured from step W (default: the first fifth of the steps, at most 1000) on.
// Why two measures: the live heap is exact (a leak or a container that keeps growing shows up byte
// for byte), whereas the RSS also moves with the allocator's caching of freed memory (ASan's
// allocator in particular keeps growing its per-size-class regions for a while: +1.7 MiB over 9000
// MPPI steps under ASan with a flat live heap, 0.23 MiB without ASan). Defaults: heap growth <= 16
// KiB, RSS growth <= 4 MiB (a gross check that nothing outside the heap grows, e.g. thread stacks).
// Exit 0 when every combination passes, 1 otherwise.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <malloc.h>
#include <unistd.h>

// ASan replaces malloc, so glibc's statistics go blind under it; ask ASan's allocator instead.
#if defined(__SANITIZE_ADDRESS__)
#define CCMKIT_SOAK_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define CCMKIT_SOAK_ASAN 1
#endif
#endif
#ifdef CCMKIT_SOAK_ASAN
// Exported by the ASan runtime of GCC and clang (declared in clang's allocator interface header of
// the sanitizers, which GCC does not install): bytes currently allocated and not freed.
extern "C" std::size_t __sanitizer_get_current_allocated_bytes();
#endif

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/published_metrics.hpp"
#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/systems/atomic_file.hpp"
#include "ccmkit/systems/double_integrator.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {

using DI = DoubleIntegrator<double>;
using Model = DiscretizedSystem<DI, ForwardEuler>;
using State = Vec<double, 4>;
using Control = Vec<double, 2>;
using Ilqg = IlqgTrackingFeedback<Model>;
using Ccm = ccm::CcmFeedback<DI, 1>;
using None = FixedFeedback<NoFeedback<Model>>;
using CcmP = FixedFeedback<Ccm>;

long rss_kib() {
  std::ifstream f("/proc/self/statm");
  long pages_total = 0, pages_resident = 0;
  f >> pages_total >> pages_resident;
  return pages_resident * (::sysconf(_SC_PAGESIZE) / 1024);
}

// Bytes allocated on the heap and not yet freed (all threads, all arenas, mmapped blocks included).
long live_heap_bytes() {
#ifdef CCMKIT_SOAK_ASAN
  return static_cast<long>(__sanitizer_get_current_allocated_bytes());
#else
  const struct mallinfo2 mi = ::mallinfo2();
  return static_cast<long>(mi.uordblks + mi.hblkhd);
#endif
}

Settings<double, 2> soak_settings(int samples, int horizon) {
  Settings<double, 2> s;
  s.samples = samples;
  s.horizon = horizon;
  s.candidates = 9;
  s.candidate_samples = 8;
  s.lambda = 5.0;
  s.sigma = 0.5 * Mat<double, 2, 2>::Identity();
  s.beta = 0.1;
  s.alpha = 1000.0;
  s.control_lower = Control::Constant(-5);
  s.control_upper = Control::Constant(5);
  s.seed = 18;
  return s;
}

template <class R>
bool report_finite(const R& r) {
  return r.u_applied.allFinite() && r.x_nominal.allFinite() && std::isfinite(r.free_energy_real) &&
         std::isfinite(r.free_energy_nominal) && std::isfinite(r.effective_samples) && std::isfinite(r.step_distance);
}

struct Outcome {
  std::string name;
  int steps = 0, errors = 0, non_finite = 0, crashed_steps = 0;
  long rss_after_warmup = 0, rss_end = 0, rss_max = 0;
  long heap_after_warmup = 0, heap_end = 0, heap_max = 0;  // bytes
  double median_ms = 0, p99_ms = 0, max_ms = 0, seconds = 0;
  std::string first_error;
};

template <class Controller>
Outcome soak(const std::string& name, Controller& c, const Model& plant, const CircleCost<double>& cost, int steps,
            int warmup) {
  Outcome o;
  o.name = name;
  std::mt19937_64 rng(2026);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double noise_std = std::sqrt(200.0 * 0.5);  // variance 200 x Sigma, Sigma = 0.5 I
  State x;
  x << 2.0, 0.0, 0.0, 2.0;
  std::vector<double> ms;
  ms.reserve(static_cast<std::size_t>(steps));
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < steps; ++k) {
    const auto a = std::chrono::steady_clock::now();
    try {
      const auto r = c.step(x);
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
      if (!report_finite(r)) ++o.non_finite;
      Control u = r.u_applied;
      for (int i = 0; i < 2; ++i) u(i) = std::clamp(u(i) + noise_std * normal(rng), -5.0, 5.0);
      x = plant.step(x, u);
      if (k % 50 == 25) {
        x(2) += 1.0 * normal(rng);
        x(3) += 1.0 * normal(rng);
      }
      if (!x.allFinite()) {
        ++o.non_finite;
        x << 2.0, 0.0, 0.0, 2.0;
      }
      if (cost.crashed(x)) ++o.crashed_steps;
    } catch (const std::exception& e) {
      ++o.errors;
      if (o.first_error.empty()) o.first_error = e.what();
    }
    ++o.steps;
    if (k + 1 == warmup) {
      o.rss_after_warmup = rss_kib();
      o.heap_after_warmup = o.heap_max = live_heap_bytes();
    }
    if ((k + 1) % 500 == 0) {
      o.rss_max = std::max(o.rss_max, rss_kib());
      if (k + 1 > warmup) o.heap_max = std::max(o.heap_max, live_heap_bytes());
    }
  }
  o.heap_end = live_heap_bytes();
  o.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  o.rss_end = rss_kib();
  std::vector<double> sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  if (!sorted.empty()) {
    o.median_ms = sorted[sorted.size() / 2];
    o.p99_ms = sorted[std::min(sorted.size() - 1, static_cast<std::size_t>(0.99 * static_cast<double>(sorted.size())))];
    o.max_ms = sorted.back();
  }
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  int steps = 10000, samples = 64, horizon = 20, warmup = -1;
  std::string only;
  long max_growth_kib = 4096, max_heap_growth_kib = 16;
  double max_ratio = 5.0;
  std::string report;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "ccmkit_soak: " << a << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--steps") steps = std::atoi(next().c_str());
    else if (a == "--warmup-steps") warmup = std::atoi(next().c_str());
    else if (a == "--samples") samples = std::atoi(next().c_str());
    else if (a == "--horizon") horizon = std::atoi(next().c_str());
    else if (a == "--only") only = next();
    else if (a == "--max-rss-growth-kib") max_growth_kib = std::atol(next().c_str());
    else if (a == "--max-heap-growth-kib") max_heap_growth_kib = std::atol(next().c_str());
    else if (a == "--max-p99-ratio") max_ratio = std::atof(next().c_str());
    else if (a == "--report") report = next();
    else {
      std::cerr << "ccmkit_soak: unknown argument '" << a << "'\n";
      return 2;
    }
  }
  if (steps < 10) {
    std::cerr << "ccmkit_soak: --steps must be >= 10\n";
    return 2;
  }
  if (warmup < 0) warmup = std::min(1000, steps / 5);
  if (warmup < 1 || warmup >= steps) {
    std::cerr << "ccmkit_soak: --warmup-steps must be in [1, steps), got " << warmup << "\n";
    return 2;
  }
  Model m;
  m.dt = 0.02;
  CircleCost<double> cost;
  cost.robust = true;
  const auto s = soak_settings(samples, horizon);
  auto ilqg = [&] {
    Ilqg p;
    p.model = m;
    p.Q = Vec<double, 4>(20.0, 20.0, 2.0, 2.0).asDiagonal();
    p.R = 0.2 * Mat<double, 2, 2>::Identity();
    p.Qf = p.Q;
    return p;
  };
  const Ccm ccm_fb(DI{}, ccm::published_double_integrator_metric(0.8));

  std::vector<Outcome> out;
  std::vector<std::function<Outcome()>> runs = {
      [&] { Mppi<Model, CircleCost<double>> c(m, cost, s); return soak("MPPI", c, m, cost, steps, warmup); },
      [&] { TubeMppi<Model, CircleCost<double>, None> c(m, cost, s); return soak("Tube-MPPI / none", c, m, cost, steps, warmup); },
      [&] { TubeMppi<Model, CircleCost<double>, Ilqg> c(m, cost, s, ilqg()); return soak("Tube-MPPI / iLQG", c, m, cost, steps, warmup); },
      [&] { TubeMppi<Model, CircleCost<double>, CcmP> c(m, cost, s, CcmP{ccm_fb}); return soak("Tube-MPPI / CCM", c, m, cost, steps, warmup); },
      [&] { Rmppi<Model, CircleCost<double>, None> c(m, cost, s); return soak("RMPPI / none", c, m, cost, steps, warmup); },
      [&] { Rmppi<Model, CircleCost<double>, Ilqg> c(m, cost, s, ilqg()); return soak("RMPPI / iLQG", c, m, cost, steps, warmup); },
      [&] { Rmppi<Model, CircleCost<double>, CcmP> c(m, cost, s, CcmP{ccm_fb}); return soak("RMPPI / CCM", c, m, cost, steps, warmup); },
  };
  bool ok = true;
  std::ostringstream md;
  md << "| controller / feedback | steps | errors | non-finite | crashed steps | live heap after warm-up (KiB) | "
        "heap growth (bytes) | RSS after warm-up (KiB) | RSS growth (KiB) | median step (ms) | p99 (ms) | p99 / median "
        "| max (ms) | wall (s) | pass |\n"
     << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  const char* names[] = {"MPPI", "Tube-MPPI / none", "Tube-MPPI / iLQG", "Tube-MPPI / CCM",
                         "RMPPI / none", "RMPPI / iLQG", "RMPPI / CCM"};
  for (std::size_t i = 0; i < runs.size(); ++i) {
    if (!only.empty() && std::string(names[i]).find(only) == std::string::npos) continue;
    const Outcome o = runs[i]();
    const long growth = std::max(o.rss_end, o.rss_max) - o.rss_after_warmup;
    const double ratio = o.median_ms > 0 ? o.p99_ms / o.median_ms : 0;
    const long heap_growth = std::max(o.heap_end, o.heap_max) - o.heap_after_warmup;
    const bool pass = o.errors == 0 && o.non_finite == 0 && heap_growth <= 1024 * max_heap_growth_kib &&
                      growth <= max_growth_kib && ratio <= max_ratio;
    ok = ok && pass;
    char line[512];
    std::snprintf(line, sizeof line,
                  "| %s | %d | %d | %d | %d | %ld | %ld | %ld | %ld | %.3f | %.3f | %.2f | %.2f | %.1f | %s |\n",
                  o.name.c_str(), o.steps, o.errors, o.non_finite, o.crashed_steps, o.heap_after_warmup / 1024,
                  heap_growth, o.rss_after_warmup, growth, o.median_ms, o.p99_ms, ratio, o.max_ms, o.seconds,
                  pass ? "yes" : "NO");
    md << line;
    std::cout << line << std::flush;
    if (!o.first_error.empty()) std::cout << "  first error: " << o.first_error << "\n";
  }
  md << "\nSettings: " << samples << " samples, horizon " << horizon << ", " << steps
     << " steps per combination, growth measured from step " << warmup << " (live heap from "
#ifdef CCMKIT_SOAK_ASAN
     << "ASan's allocator"
#else
     << "glibc's mallinfo2"
#endif
     << "). Bounds: live-heap growth <= " << max_heap_growth_kib << " KiB, RSS growth <= " << max_growth_kib
     << " KiB, p99 / median <= " << max_ratio << ".\n";
  if (!report.empty()) write_file_atomically(report, md.str());
  std::cout << (ok ? "ccmkit_soak: all combinations passed\n" : "ccmkit_soak: FAILED\n");
  return ok ? 0 : 1;
}
