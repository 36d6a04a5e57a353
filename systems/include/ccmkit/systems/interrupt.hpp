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

}  // namespace ccmkit
