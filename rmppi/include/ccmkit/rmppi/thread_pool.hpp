#pragma once
// A fixed pool of worker threads for the CPU back end: parallel_for splits [0, n) into one
// contiguous chunk per thread (the calling thread takes the first chunk) and returns when all
// are done. threads = 1 runs inline without any worker.
//
// Hand-over: a worker that finished a job spins for up to kSpinMicroseconds on the job counter
// before it sleeps on the condition variable, and so does the calling thread waiting for the
// workers. A controller step is one or a few parallel_for calls a few hundred microseconds to a
// few milliseconds apart; waking a sleeping thread costs tens of microseconds on a VM and left the
// second core idle for a good part of a 2 ms step (docs/benchmarks.md, batched sampler).
//
// Limits and failures: at most kMaxThreads threads (std::invalid_argument beyond). If the system
// cannot start a worker (std::system_error, e.g. under an address-space limit), the constructor
// stops and joins the workers it started and throws std::runtime_error naming how many threads
// were asked for and how many started; nothing leaks and nothing waits forever.
//
// Interruption (ccmkit/systems/interrupt.hpp): while an interrupt hook is installed, each thread
// runs its chunk in pieces of at most kInterruptPiece items and polls the hook between them, and
// the waiting caller polls it every kInterruptPollMilliseconds; parallel_for then throws
// ccmkit::Interrupted. Without a hook the chunks run whole, as before.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace ccmkit::rmppi {

class ThreadPool {
 public:
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  static constexpr int kSpinMicroseconds = 200;
  /// Upper bound on threads (the caller included): far above any core count this code is tuned
  /// for, low enough that a typo (1000, 100000) fails at once instead of exhausting memory.
  static constexpr int kMaxThreads = 256;
  static constexpr int kInterruptPiece = 16;
  static constexpr int kInterruptPollMilliseconds = 20;

  int threads() const { return static_cast<int>(workers_.size()) + 1; }
  /// fn(begin, end) over contiguous chunks of [0, n); rethrows the first exception of a chunk.
  void parallel_for(int n, const std::function<void(int, int)>& fn);

 private:
  void worker_loop(int index);
  void stop_and_join() noexcept;

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_cv_, done_cv_;
  const std::function<void(int, int)>* job_ = nullptr;
  int job_n_ = 0;
  std::atomic<std::uint64_t> generation_{0};  // written under mutex_, read by spinning workers
  std::atomic<int> pending_{0};                // workers still running the current job
  std::atomic<bool> stop_{false};
  std::exception_ptr error_;
};

}  // namespace ccmkit::rmppi
