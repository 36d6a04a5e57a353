// AtomicOutputFile / write_file_atomically: commit replaces the target, destruction without commit
// leaves the previous target, errors name the path, a failed write (file-size limit standing in for a
// full disk) leaves the target alone, and a writer killed with SIGKILL mid-write never leaves a
// truncated target (the target is the old file or absent, never a prefix of the new one).
#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "ccmkit/systems/atomic_file.hpp"

namespace fs = std::filesystem;
using ccmkit::AtomicOutputFile;
using ccmkit::write_file_atomically;

namespace {

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("ccmkit_atomic_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

int count_temporaries(const fs::path& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp.") != std::string::npos) ++n;
  return n;
}

}  // namespace

TEST_CASE("AtomicOutputFile: commit replaces the target, no temporary left", "[systems][atomic_file]") {
  const fs::path dir = fresh_dir("commit");
  const fs::path target = dir / "out.csv";
  write_file_atomically(target, "old\n");
  REQUIRE(slurp(target) == "old\n");
  {
    AtomicOutputFile f(target);
    f.stream() << "a,b\n1,2\n";
    CHECK(slurp(target) == "old\n");  // not visible before commit
    f.commit();
    CHECK_THROWS_AS(f.commit(), std::logic_error);
  }
  CHECK(slurp(target) == "a,b\n1,2\n");
  CHECK(count_temporaries(dir) == 0);
  fs::remove_all(dir);
}

TEST_CASE("AtomicOutputFile: destruction without commit keeps the previous target", "[systems][atomic_file]") {
  const fs::path dir = fresh_dir("abandon");
  const fs::path target = dir / "metric.json";
  write_file_atomically(target, "previous");
  try {
    AtomicOutputFile f(target);
    f.stream() << "half of a new fi";
    throw std::runtime_error("producer failed");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()) == "producer failed");
  }
  CHECK(slurp(target) == "previous");
  CHECK(count_temporaries(dir) == 0);
  {
    AtomicOutputFile f(dir / "never.json");
    f.stream() << "x";
  }
  CHECK_FALSE(fs::exists(dir / "never.json"));
  fs::remove_all(dir);
}

TEST_CASE("AtomicOutputFile: unwritable directories give a message naming the path", "[systems][atomic_file]") {
  // A missing directory, and a "directory" that is a regular file (ENOTDIR: unwritable even for root,
  // for whom permission bits do not stop writes).
  const fs::path dir = fresh_dir("unwritable");
  const fs::path file = dir / "plain_file";
  write_file_atomically(file, "x");
  for (const fs::path& target : {dir / "missing" / "out.csv", file / "out.csv"}) {
    try {
      AtomicOutputFile f(target);
      FAIL("no exception for " << target);
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      CHECK(msg.find(target.string()) != std::string::npos);
      CHECK(msg.find("cannot create a temporary file") != std::string::npos);
    }
  }
  CHECK_THROWS_AS(AtomicOutputFile(fs::path()), std::invalid_argument);
  fs::remove_all(dir);
}

TEST_CASE("AtomicOutputFile: a failed write (file-size limit as a full disk) keeps the target", "[systems][atomic_file]") {
  // In a child process (the limit must not affect the test runner): RLIMIT_FSIZE makes write(2)
  // fail with EFBIG once the file reaches 4 KiB, as a full disk would with ENOSPC.
  const fs::path dir = fresh_dir("full");
  const fs::path target = dir / "big.csv";
  write_file_atomically(target, "old");
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::signal(SIGXFSZ, SIG_IGN);
    rlimit lim{4096, 4096};
    ::setrlimit(RLIMIT_FSIZE, &lim);
    int code = 10;
    try {
      write_file_atomically(target, std::string(1 << 20, 'x'));
      code = 11;  // no error reported: wrong
    } catch (const std::runtime_error& e) {
      code = std::string(e.what()).find(target.string()) != std::string::npos ? 0 : 12;
    }
    ::_exit(code);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  CHECK(slurp(target) == "old");
  CHECK(count_temporaries(dir) == 0);
  fs::remove_all(dir);
}

TEST_CASE("AtomicOutputFile: SIGKILL during the write never leaves a truncated target", "[systems][atomic_file]") {
  const fs::path dir = fresh_dir("kill");
  const fs::path target = dir / "data.csv";
  constexpr int kLines = 200000;
  auto line = [](int i) { return std::to_string(i) + ",0.123456789,0.987654321\n"; };
  std::string complete;
  for (int i = 0; i < kLines; ++i) complete += line(i);

  // Round 0: no previous target (must stay absent); round 1: a previous target (must stay intact).
  for (int round = 0; round < 2; ++round) {
    if (round == 1) write_file_atomically(target, "previous complete file\n");
    const std::string before = round == 1 ? slurp(target) : std::string();
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      AtomicOutputFile f(target);
      for (int i = 0; i < kLines; ++i) {
        f.stream() << line(i);
        if (i % 1000 == 0) {
          f.stream().flush();  // the temporary file really grows on disk
          ::usleep(2000);
        }
      }
      f.commit();
      ::_exit(0);
    }
    // Wait until the temporary file holds some data, then kill the writer.
    bool started = false;
    for (int k = 0; k < 5000 && !started; ++k) {
      for (const auto& e : fs::directory_iterator(dir))
        if (e.path().filename().string().find(".tmp.") != std::string::npos && fs::file_size(e.path()) > 100000)
          started = true;
      if (!started) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    CHECK(started);
    REQUIRE(WIFSIGNALED(status));
    if (round == 0) {
      CHECK_FALSE(fs::exists(target));
    } else {
      CHECK(slurp(target) == before);
    }
    // The killed writer's temporary file is left behind (nothing runs after SIGKILL); it is hidden
    // (leading dot) and never read as a result. Remove it for the next round.
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().filename().string().find(".tmp.") != std::string::npos) fs::remove(e.path());
  }
  // A writer that is not killed produces the whole file.
  {
    AtomicOutputFile f(target);
    for (int i = 0; i < kLines; ++i) f.stream() << line(i);
    f.commit();
  }
  CHECK(slurp(target) == complete);
  fs::remove_all(dir);
}
