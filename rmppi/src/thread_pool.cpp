#include "ccmkit/rmppi/thread_pool.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <string>

#include "ccmkit/systems/interrupt.hpp"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define CCMKIT_CPU_RELAX() _mm_pause()
#else
#define CCMKIT_CPU_RELAX() ((void)0)
#endif

namespace ccmkit::rmppi {

namespace {
void chunk(int n, int parts, int index, int& begin, int& end) {
  const int base = n / parts, extra = n % parts;
  begin = index * base + (index < extra ? index : extra);
  end = begin + base + (index < extra ? 1 : 0);
}

/// Spins until done() or kSpinMicroseconds have passed; true if done().
template <class Done>
bool spin_until(const Done& done) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::microseconds(ThreadPool::kSpinMicroseconds);
  for (;;) {
    for (int i = 0; i < 64; ++i) {
      if (done()) return true;
      CCMKIT_CPU_RELAX();
    }
    if (std::chrono::steady_clock::now() >= deadline) return done();
  }
}

/// fn over [begin, end): whole without an interrupt hook, else in pieces with a poll before each.
void run_chunk(const std::function<void(int, int)>& fn, int begin, int end) {
  if (begin >= end) return;
  if (!interrupt_hook_installed()) {
    fn(begin, end);
    return;
  }
  for (int b = begin; b < end; b += ThreadPool::kInterruptPiece) {
    throw_if_interrupted("ThreadPool::parallel_for");
    fn(b, std::min(end, b + ThreadPool::kInterruptPiece));
  }
}
}  // namespace

ThreadPool::ThreadPool(int threads) {
  if (threads < 1 || threads > kMaxThreads)
    throw std::invalid_argument("ThreadPool: threads = " + std::to_string(threads) + ", expected 1.." +
                                std::to_string(kMaxThreads));
  workers_.reserve(static_cast<std::size_t>(threads - 1));
  try {
    for (int i = 1; i < threads; ++i) workers_.emplace_back([this, i] { worker_loop(i); });
  } catch (const std::exception& e) {  // std::system_error, or std::bad_alloc for the thread state
    // The workers already started sleep on start_cv_ (or spin): stop them before the members die.
    const std::size_t started = workers_.size();
    stop_and_join();
    throw std::runtime_error("ThreadPool: could not start " + std::to_string(threads) + " threads (" +
                             std::to_string(started + 1) + " started; " + e.what() +
                             "); use fewer threads or raise the process limits");
  }
}

ThreadPool::~ThreadPool() { stop_and_join(); }

void ThreadPool::stop_and_join() noexcept {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true);
  }
  start_cv_.notify_all();
  for (auto& w : workers_)
    if (w.joinable()) w.join();
  workers_.clear();
}

void ThreadPool::worker_loop(int index) {
  std::uint64_t seen = 0;
  for (;;) {
    const std::function<void(int, int)>* job;
    int n;
    spin_until([&] { return stop_.load(std::memory_order_acquire) || generation_.load(std::memory_order_acquire) != seen; });
    {
      std::unique_lock<std::mutex> lock(mutex_);
      start_cv_.wait(lock, [&] { return stop_.load() || generation_.load() != seen; });
      if (stop_.load()) return;
      seen = generation_.load();
      job = job_;
      n = job_n_;
    }
    int begin, end;
    chunk(n, threads(), index, begin, end);
    try {
      run_chunk(*job, begin, end);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!error_) error_ = std::current_exception();
    }
    // The last worker to finish wakes the caller (under the mutex, so the wake-up cannot be lost
    // between the caller's check and its wait).
    std::lock_guard<std::mutex> lock(mutex_);
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) done_cv_.notify_one();
  }
}

void ThreadPool::parallel_for(int n, const std::function<void(int, int)>& fn) {
  if (n <= 0) return;
  if (workers_.empty()) {
    run_chunk(fn, 0, n);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job_ = &fn;
    job_n_ = n;
    pending_.store(static_cast<int>(workers_.size()));
    error_ = nullptr;
    generation_.fetch_add(1, std::memory_order_release);
  }
  start_cv_.notify_all();
  int begin, end;
  chunk(n, threads(), 0, begin, end);
  std::exception_ptr mine;
  try {
    run_chunk(fn, begin, end);
  } catch (...) {
    mine = std::current_exception();
  }
  spin_until([&] { return pending_.load(std::memory_order_acquire) == 0; });
  std::unique_lock<std::mutex> lock(mutex_);
  if (interrupt_hook_installed()) {
    // Poll while waiting: the hook may only see a request on this (the caller's) thread, and the
    // workers stop at their next piece once it has.
    while (!done_cv_.wait_for(lock, std::chrono::milliseconds(kInterruptPollMilliseconds),
                              [&] { return pending_.load() == 0; })) {
      lock.unlock();
      if (!mine && interrupt_requested()) mine = std::make_exception_ptr(Interrupted("ThreadPool::parallel_for"));
      lock.lock();
    }
  } else {
    done_cv_.wait(lock, [&] { return pending_.load() == 0; });
  }
  if (mine) std::rethrow_exception(mine);
  if (error_) std::rethrow_exception(error_);
}

}  // namespace ccmkit::rmppi
