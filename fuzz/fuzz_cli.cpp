// libFuzzer harness: the `ccmkit` commands run in-process (offline/src/cli/cli.hpp, run_cli) with
// random arguments and a random metric file. Input layout: argument tokens separated by '\n', then a
// NUL byte, then the content of the file that the token "@FILE" stands for. Contract: run_cli
// returns one of the documented exit codes (0-6) and never throws, exits or crashes.
//
// Bounds that keep one execution short: --points,
// --samples, --max-iterations, --threads and --ipopt-max-iterations are capped; `synthesize` runs
// with its --system value replaced by an unknown name, so its argument parsing and validation run
// but Ipopt never starts (a synthesis takes seconds); `verify` runs only on files the metric reader
// refuses (its dense check on a valid file takes seconds); outputs go to a scratch directory.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "ccmkit/ccm/metric_file.hpp"
#include "cli.hpp"

namespace {

long long to_number(const std::string& s, bool& ok) {
  try {
    std::size_t used = 0;
    const long long v = std::stoll(s, &used);
    ok = used == s.size();
    return v;
  } catch (...) {
    ok = false;
    return 0;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path dir = [] {
    const auto d = std::filesystem::temp_directory_path() / ("ccmkit_fuzz_cli_" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  const std::string input(reinterpret_cast<const char*>(data), size);
  const std::size_t nul = input.find('\0');
  const std::string arg_text = input.substr(0, nul);
  const std::string file_text = nul == std::string::npos ? std::string() : input.substr(nul + 1);
  const std::string file = (dir / "metric.json").string();
  {
    std::ofstream f(file, std::ios::binary | std::ios::trunc);
    f << file_text;
  }
  std::vector<std::string> args;
  std::stringstream ss(arg_text);
  for (std::string tok; std::getline(ss, tok, '\n');) args.push_back(tok == "@FILE" ? file : tok);
  if (args.size() > 40) args.resize(40);
  for (std::size_t i = 0; i + 1 < args.size(); ++i) {
    const std::string& opt = args[i];
    std::string& val = args[i + 1];
    long long cap = -1;
    if (opt == "--points") cap = 64;
    if (opt == "--samples") cap = 64;
    if (opt == "--max-iterations") cap = 40;
    if (opt == "--threads") cap = 1;
    if (opt == "--ipopt-max-iterations") cap = 5;
    if (cap >= 0) {
      bool ok = false;
      const long long v = to_number(val, ok);
      if (ok && v > cap) val = std::to_string(cap);
    }
    if (opt == "--system" && !args.empty() && args[0] == "synthesize") val = "fuzz_no_such_system";
    if (opt == "--json" && val != "-") val = (dir / "out.json").string();
    if (opt == "-o" || opt == "--output") val = (dir / "out_metric.json").string();
  }
  // verify's default is 100000 points and 2 threads: bound it unless the input set them.
  if (!args.empty() && args[0] == "verify") {
    args.insert(args.begin() + 1, {"--points", "32", "--threads", "1"});
    // On a valid metric file verify's dense check (grid and vertices besides the Halton points)
    // takes seconds under the sanitizers: only its error paths run here (the reader it uses is
    // fuzzed by fuzz_metric_file, the check itself is tested in tests/offline).
    bool valid_file = false;
    try {
      (void)ccmkit::ccm::parse_metric_string(file_text);
      valid_file = true;
    } catch (const ccmkit::ccm::MetricFileError&) {
    }
    if (valid_file) return 0;
  }
  std::ostringstream out, err;
  const int code = ccmkit::offline::cli::run_cli(args, out, err);
  if (code < 0 || code > 6) __builtin_trap();
  return 0;
}
