// The `ccmkit` command line: exit codes and messages for bad input, infeasibility and verify failures.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>

namespace fs = std::filesystem;

namespace {

struct Run {
  int code = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

Run run_cli(const std::string& args) {
  const fs::path dir = fs::temp_directory_path();
  const fs::path out = dir / "ccmkit_cli_test.out", err = dir / "ccmkit_cli_test.err";
  const std::string cmd = std::string("'") + CCMKIT_CLI_PATH + "' " + args + " >'" + out.string() + "' 2>'" +
                          err.string() + "'";
  const int status = std::system(cmd.c_str());
  Run r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

const std::string kM3 = std::string(CCMKIT_OFFLINE_METRICS_DIR) + "/manchester3.json";

fs::path write_temp(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / name;
  std::ofstream(p) << text;
  return p;
}

}  // namespace

TEST_CASE("ccmkit --help for every command exits 0", "[offline][cli]") {
  for (const char* c : {"--help", "synthesize --help", "verify --help"}) {
    INFO(c);
    const Run r = run_cli(c);
    CHECK(r.code == 0);
    CHECK_THAT(r.out, Catch::Contains("Usage"));
  }
}

TEST_CASE("ccmkit verify: committed metric passes, exit 0, prints the worst margin and where", "[offline][cli]") {
  const Run r = run_cli("verify -q --points 20000 '" + kM3 + "'");
  CHECK(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains("worst margin"));
  CHECK_THAT(r.out, Catch::Contains(" at ("));
  CHECK_THAT(r.out, Catch::Contains("PASS"));
}

TEST_CASE("ccmkit: bad input gives exit code 2 and a message naming the problem", "[offline][cli]") {
  SECTION("unknown system") {
    const Run r = run_cli("synthesize --system segway -o /dev/null");
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("unknown system 'segway'"));
  }
  SECTION("degree out of range") {
    const Run r = run_cli("synthesize --system manchester3 --degree 12 -o /dev/null");
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("degree = 12"));
  }
  SECTION("a symmetry the model does not have") {
    const Run r = run_cli("synthesize --system manchester3 --symmetry=-1,1,-1 -o /dev/null");
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("not a symmetry of system 'manchester3'"));
    const Run w = run_cli("synthesize --system pvtol --symmetry=2,1,1,1,1,1 -o /dev/null");
    CHECK(w.code == 2);
    CHECK_THAT(w.err, Catch::Contains("expected +1 or -1"));
  }
  SECTION("unknown option") {
    const Run r = run_cli("synthesize --system manchester3 --frobnicate -o /dev/null");
    CHECK(r.code == 2);
  }
  SECTION("missing file") {
    const Run r = run_cli("verify /nonexistent/metric.json");
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("bad input"));
  }
  SECTION("malformed file") {
    const fs::path p = write_temp("ccmkit_bad.json", "{ this is not json ]");
    const Run r = run_cli("verify '" + p.string() + "'");
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("bad input"));
    fs::remove(p);
  }
  SECTION("truncated file") {
    const std::string full = slurp(kM3);
    const fs::path p = write_temp("ccmkit_truncated.json", full.substr(0, full.size() / 2));
    const Run r = run_cli("verify '" + p.string() + "'");
    CHECK(r.code == 2);
    fs::remove(p);
  }
  SECTION("file for another system") {
    const Run r = run_cli("verify --system pvtol '" + kM3 + "'");
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("system"));
  }
}

TEST_CASE("ccmkit synthesize: infeasible lambda gives exit code 3", "[offline][cli]") {
  const Run r = run_cli(
      "synthesize --system manchester3 --lambda 50 --condition-cap 20 --max-rounds 1 --initial-grid 3 --bound-grid 3 "
      "--points 1000 -q -o /dev/null");
  CHECK(r.code == 3);
  CHECK_THAT(r.err, Catch::Contains("no certified metric"));
}

TEST_CASE("ccmkit verify: a valid file that fails the dense check gives exit code 4", "[offline][cli]") {
  // Same metric with a larger claimed rate: still a valid file, no longer a certificate.
  std::string text = slurp(kM3);
  const auto pos = text.find("\"lambda\": 0.5");
  REQUIRE(pos != std::string::npos);
  text.replace(pos, std::string("\"lambda\": 0.5").size(), "\"lambda\": 5.0");
  const fs::path p = write_temp("ccmkit_overclaimed.json", text);
  const Run r = run_cli("verify -q --points 5000 '" + p.string() + "'");
  CHECK(r.code == 4);
  CHECK_THAT(r.out, Catch::Contains("FAIL"));
  fs::remove(p);
}
