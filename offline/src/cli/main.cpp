// `ccmkit`: command line for offline CCM synthesis, verification and geodesics.
//   ccmkit synthesize --system manchester3 --output m.json [options]
//   ccmkit verify m.json [--points N]
//   ccmkit geodesic m.json --from x0,... --to x1,... [--json out.json]
// Exit codes: see exit_codes.hpp (0 ok, 2 bad input, 3 infeasible, 4 verify failed, 5 no convergence,
// 6 output not writable, 1 internal, 130 interrupted by SIGINT/SIGTERM: files written so far are
// complete, every output is written atomically).
// The commands live in cli.cpp (run_cli), which tests and the fuzzer call in-process.

#include <iostream>
#include <new>
#include <string>
#include <vector>

#include "ccmkit/systems/interrupt.hpp"
#include "cli.hpp"
#include "exit_codes.hpp"

int main(int argc, char** argv) {
  ccmkit::install_signal_interrupt();  // Ctrl-C: the running command stops at its next poll (run_cli)
  try {
    const std::vector<std::string> args(argv + 1, argv + argc);
    return ccmkit::offline::cli::run_cli(args, std::cout, std::cerr);
  } catch (const std::bad_alloc&) {
    std::cerr << "ccmkit: error: out of memory\n";
    return ccmkit::offline::cli::kExitInternal;
  }
}
