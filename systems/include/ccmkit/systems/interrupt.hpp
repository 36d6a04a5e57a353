#pragma once
// Cooperative interruption of long computations (a controller step over many samples, a dense
// certificate, a synthesis): the library polls interrupt_requested() at bounded intervals and
// throws ccmkit::Interrupted when it returns true. Whoever embeds the library installs the hook;
// the Python bindings install one that runs Python's signal handlers (Ctrl-C) on the main thread
// and turn Interrupted into KeyboardInterrupt. Without a hook, polling costs one atomic load.
//
// The hook is a plain function pointer (no capture, no allocation) so that installing it is
// race-free; it must be callable from any thread, return quickly and not throw. Work interrupted
// this way is abandoned: results computed so far are discarded, objects stay valid (destructible,
// and a controller can be reset()).

#include <atomic>
#include <csignal>
#include <stdexcept>
#include <string>

namespace ccmkit {

/// Thrown by library code that stopped because the interrupt hook asked it to.
class Interrupted : public std::runtime_error {
 public:
  explicit Interrupted(const std::string& where) : std::runtime_error(where + ": interrupted") {}
};

/// Returns true when the current computation should stop.
using InterruptHook = bool (*)();

namespace detail {
inline std::atomic<InterruptHook> interrupt_hook{nullptr};
}

/// Installs (or, with nullptr, removes) the process-wide hook.
inline void set_interrupt_hook(InterruptHook hook) noexcept { detail::interrupt_hook.store(hook, std::memory_order_release); }

/// Whether a hook is installed (code may then split long loops into shorter pieces to poll between).
inline bool interrupt_hook_installed() noexcept {
  return detail::interrupt_hook.load(std::memory_order_acquire) != nullptr;
}

/// Asks the hook; false without one.
inline bool interrupt_requested() noexcept {
  const InterruptHook h = detail::interrupt_hook.load(std::memory_order_acquire);
  return h != nullptr && h();
}

/// Throws Interrupted(where) when the hook asks to stop.
inline void throw_if_interrupted(const char* where) {
  if (interrupt_requested()) throw Interrupted(where);
}

namespace detail {
// Set by the signal handler below; sig_atomic_t is what a handler may write (C++ [support.signal]).
inline volatile std::sig_atomic_t interrupt_signal_received = 0;

extern "C" inline void on_interrupt_signal(int sig) {
  if (interrupt_signal_received != 0) {  // the second Ctrl-C: the default action (terminate) at once
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  interrupt_signal_received = 1;
}

inline bool interrupt_signal_hook() { return interrupt_signal_received != 0; }
}  // namespace detail

/// For command-line programs (the `ccmkit` CLI, the comparison programs): the first SIGINT or
/// SIGTERM makes the library's polls throw ccmkit::Interrupted, which the program's main catches to
/// end cleanly (exit status 130), keeping what it wrote (every output file is written atomically);
/// a second signal terminates at once. Libraries never call this: the embedding program decides.
inline void install_signal_interrupt() {
  detail::interrupt_signal_received = 0;
  std::signal(SIGINT, detail::on_interrupt_signal);
  std::signal(SIGTERM, detail::on_interrupt_signal);
  set_interrupt_hook(detail::interrupt_signal_hook);
}

/// Whether install_signal_interrupt's handler has seen a signal.
inline bool interrupt_signal_received() noexcept { return detail::interrupt_signal_received != 0; }

/// Exit status of a program that ended because of SIGINT (128 + SIGINT, the shell's convention).
inline constexpr int kExitInterrupted = 130;

}  // namespace ccmkit
