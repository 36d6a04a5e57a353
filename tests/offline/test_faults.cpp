// Fault injection on the `ccmkit` command line, run in-process through run_cli (cli.hpp), with the
// documented outcome and exit code of each (docs/reliability.md, offline/metrics/README.md):
//   - a geodesic that does not converge (one-iteration budget)          -> 5, no output file;
//   - Ipopt out of iterations (--ipopt-max-iterations 1)                -> 3, no metric file;
//   - an unwritable output directory (path under a regular file, /proc) -> 6, before any synthesis;
//   - a full disk (file-size limit in a child process)                  -> 6, the previous file intact;
//   - truncated metric files (every 97th prefix here; every prefix in test_metric_file_faults.cpp) -> 2.
#include <catch2/catch.hpp>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cli.hpp"
#include "exit_codes.hpp"

namespace fs = std::filesystem;
using namespace ccmkit::offline::cli;

namespace {

const std::string kM3 = std::string(CCMKIT_OFFLINE_METRICS_DIR) + "/manchester3.json";

struct Result {
  int code = -1;
  std::string out, err;
};

Result cli(const std::vector<std::string>& args) {
  std::ostringstream out, err;
  Result r;
  r.code = run_cli(args, out, err);
  r.out = out.str();
  r.err = err.str();
  return r;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("ccmkit_faults_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

}  // namespace

TEST_CASE("fault: a geodesic that does not converge gives exit 5 and writes nothing", "[offline][faults]") {
  const fs::path dir = fresh_dir("geo");
  const fs::path json = dir / "geo.json";
  const Result ok = cli({"geodesic", kM3, "--from", "0,0,0", "--to", "3,-2,4", "--degree", "4", "--nodes", "9"});
  REQUIRE(ok.code == kExitOk);
  const Result r = cli({"geodesic", kM3, "--from", "0,0,0", "--to", "3,-2,4", "--degree", "4", "--nodes", "9",
                        "--max-iterations", "1", "--json", "-"});
  CHECK(r.code == kExitNoConvergence);
  CHECK_THAT(r.out, Catch::Contains("\"converged\": false"));
  const Result none = cli({"geodesic", kM3, "--from", "0,0,0", "--to", "3,-2,4", "--max-iterations", "0"});
  CHECK((none.code == kExitNoConvergence || none.code == kExitBadInput));
  fs::remove_all(dir);
}

TEST_CASE("fault: Ipopt out of iterations gives exit 3 and no metric file", "[offline][faults]") {
  const fs::path dir = fresh_dir("ipopt");
  const fs::path out = dir / "m.json";
  const Result r = cli({"synthesize", "--system", "double_integrator", "--lambda", "0.8", "--solver", "ipopt",
                        "--ipopt-max-iterations", "1", "--points", "1000", "-q", "-o", out.string()});
  CHECK(r.code == kExitInfeasible);
  CHECK_THAT(r.err, Catch::Contains("Maximum_Iterations_Exceeded"));
  CHECK_FALSE(fs::exists(out));
  // No temporary file left behind either.
  CHECK(fs::is_empty(dir));
  fs::remove_all(dir);
}

TEST_CASE("fault: infeasible LMIs give exit 3, a message naming lambda and the remedies, and no file",
          "[offline][faults][sdp]") {
  const fs::path dir = fresh_dir("sdp_infeasible");
  const fs::path out = dir / "m.json";
  // Double integrator: the smallest condition number at lambda 3.5 is about 51 (docs/models.md), so a cap of 20 is infeasible.
  const Result r = cli({"synthesize", "--system", "double_integrator", "--lambda", "3.5", "--condition-cap", "20",
                        "--points", "1000", "-q", "-o", out.string()});
  CHECK(r.code == kExitInfeasible);
  CHECK_THAT(r.err, Catch::Contains("infeasible") && Catch::Contains("lambda 3.5") && Catch::Contains("condition-cap"));
  CHECK_FALSE(fs::exists(out));
  CHECK(fs::is_empty(dir));
  // An SDP iteration limit is reported as such, not as infeasibility.
  const Result it = cli({"synthesize", "--system", "manchester3", "--lambda", "0.5", "--ipopt-max-iterations", "2",
                         "--points", "1000", "-q", "-o", out.string()});
  CHECK(it.code == kExitInfeasible);
  CHECK_THAT(it.err, Catch::Contains("iteration"));
  fs::remove_all(dir);
}

TEST_CASE("fault: unwritable output directories give exit 6 before any work", "[offline][faults]") {
  // As root, permission bits do not stop writes, so the unwritable places are a path below a
  // regular file (ENOTDIR) and procfs (no new files).
  const fs::path dir = fresh_dir("unwritable");
  const fs::path plain = dir / "plain_file";
  std::ofstream(plain) << "x";
  for (const std::string& target : {(plain / "m.json").string(), std::string("/proc/ccmkit_m.json"),
                                   (dir / "missing" / "m.json").string()}) {
    INFO(target);
    const Result syn = cli({"synthesize", "--system", "double_integrator", "--lambda", "0.8", "-q", "-o", target});
    CHECK(syn.code == kExitOutputError);
    CHECK_THAT(syn.err, Catch::Contains(target));
    const Result geo = cli({"geodesic", kM3, "--from", "0,0,0", "--to", "1,1,1", "--json", target});
    CHECK(geo.code == kExitOutputError);
  }
  fs::remove_all(dir);
}

TEST_CASE("fault: a full disk (file-size limit) gives exit 6 and keeps the previous file", "[offline][faults]") {
  const fs::path dir = fresh_dir("full");
  const fs::path json = dir / "geo.json";
  std::ofstream(json) << "previous";
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::signal(SIGXFSZ, SIG_IGN);
    rlimit lim{256, 256};  // the JSON is a few KiB: write(2) fails with EFBIG, as ENOSPC on a full disk
    ::setrlimit(RLIMIT_FSIZE, &lim);
    std::ostringstream out, err;
    const int code = run_cli({"geodesic", kM3, "--from", "0,0,0", "--to", "1,1,1", "--json", json.string()}, out, err);
    ::_exit(code);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == kExitOutputError);
  CHECK(slurp(json) == "previous");
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    (void)e;
    ++files;
  }
  CHECK(files == 1);  // the temporary file was removed
  fs::remove_all(dir);
}

TEST_CASE("fault: truncated metric files give exit 2 from verify and geodesic", "[offline][faults]") {
  const fs::path dir = fresh_dir("truncated");
  const std::string full = slurp(kM3);
  const fs::path p = dir / "t.json";
  for (std::size_t len = 0; len + 2 < full.size(); len += 97) {
    std::ofstream(p, std::ios::binary | std::ios::trunc) << full.substr(0, len);
    INFO("prefix of " << len << " bytes");
    const Result v = cli({"verify", "-q", "--points", "10", p.string()});
    CHECK(v.code == kExitBadInput);
    CHECK_THAT(v.err, Catch::Contains("bad input"));
    const Result g = cli({"geodesic", p.string(), "--from", "0,0,0", "--to", "1,1,1"});
    CHECK(g.code == kExitBadInput);
  }
  fs::remove_all(dir);
}

TEST_CASE("fault: SIGINT stops a long Ipopt solve of `ccmkit synthesize`: exit 130 within seconds, nothing half-written",
          "[offline][faults]") {
  // PVTOL at degree 4 with the Ipopt back end: the first NLP solve alone takes about a minute, so
  // only Ipopt's per-iteration callback (ccm_nlp.cpp) can stop it this soon. The real binary is
  // run (its main installs the signal handler); the signal arrives during the first solve.
  const fs::path dir = fresh_dir("sigint");
  const fs::path metric = dir / "pvtol.json", log = dir / "stderr.txt";
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::FILE* f = std::freopen(log.c_str(), "w", stderr);
    (void)f;
    ::execl(CCMKIT_CLI_PATH, CCMKIT_CLI_PATH, "synthesize", "--system", "pvtol", "--solver", "ipopt", "--degree", "4",
            "--metric-states", "2,3", "-o", metric.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::sleep(3);
  const auto sent = std::chrono::steady_clock::now();
  REQUIRE(::kill(pid, SIGINT) == 0);
  int status = 0;
  pid_t done = 0;
  while ((done = ::waitpid(pid, &status, WNOHANG)) == 0 && std::chrono::steady_clock::now() - sent < std::chrono::seconds(30))
    ::usleep(20000);
  if (done == 0) {  // still running after 30 s: the solve did not poll
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    FAIL("ccmkit synthesize ignored SIGINT for 30 s");
  }
  const double latency = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
  INFO("stderr: " << slurp(log) << "latency " << latency << " s");
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == kExitInterrupted);
  CHECK_THAT(slurp(log), Catch::Contains("interrupted"));
  CHECK(latency < 10.0);
  // Nothing certified yet: no metric file, and no temporary left behind.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.path() != log;
  CHECK(files == 0);
  fs::remove_all(dir);
}
