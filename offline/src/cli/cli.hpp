#pragma once
// The `ccmkit` command line as a function, so that tests and the fuzzer (fuzz/) run its commands
// in-process. run_cli never exits or terminates the process: every outcome is an exit code of
// exit_codes.hpp, with messages on `err` and results on `out` (the dense check's progress, when not
// --quiet, and Ipopt's own log still go to the process's stderr/stdout).

#include <ostream>
#include <string>
#include <vector>

namespace ccmkit::offline::cli {

/// Runs `ccmkit <args...>` (args without the program name). Returns the exit code (exit_codes.hpp):
/// a parse error or a bad file gives kExitBadInput, an unexpected exception kExitInternal.
int run_cli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace ccmkit::offline::cli
