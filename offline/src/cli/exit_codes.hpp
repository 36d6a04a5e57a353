#pragma once
// Exit codes of the `ccmkit` command line (documented in offline/metrics/README.md and --help).
namespace ccmkit::offline::cli {
inline constexpr int kExitOk = 0;
inline constexpr int kExitInternal = 1;    // unexpected error (a bug, or out of memory)
inline constexpr int kExitBadInput = 2;    // bad command line, unknown system, bad settings, unreadable/malformed/invalid file
inline constexpr int kExitInfeasible = 3;  // synthesize: no metric certified (requested lambda/range infeasible or budget spent)
inline constexpr int kExitNotCertified = 4;  // verify: the file is valid but fails the dense check
inline constexpr int kExitNoConvergence = 5;  // geodesic: the solver did not converge
inline constexpr int kExitOutputError = 6;  // an output file cannot be written (missing/read-only directory, full disk)
inline constexpr int kExitInterrupted = 130;  // SIGINT / SIGTERM (128 + SIGINT): stopped at a poll; files written so far are complete
}  // namespace ccmkit::offline::cli
