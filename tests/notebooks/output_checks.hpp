#pragma once
// Output checks shared by the comparison programs' tests (smoke tests on the CPU, GPU runs):
// every CSV cell is a finite number, the report exists, each plot script has its PNG.
#include <catch2/catch.hpp>

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

#include "program_summary.hpp"

namespace ccmkit::notebooks::test {

namespace fs = std::filesystem;

inline fs::path fresh_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("ccmkit_smoke_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}

// Every cell after the header row is a finite number or a text label (the typed tables' text
// columns: a cell that does not start like a number; "nan" and "inf" are numbers here, and fail);
// returns the number of data rows.
inline int check_csv_finite(const fs::path& file) {
  std::ifstream in(file);
  REQUIRE(in.good());
  std::string line;
  std::getline(in, line);  // header
  int rows = 0;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) {
      INFO(file.string() << ": '" << cell << "' in row " << rows);
      REQUIRE(!cell.empty());
      const bool text = std::isalpha(static_cast<unsigned char>(cell[0])) && cell != "nan" && cell != "inf";
      if (text) continue;
      const double v = std::stod(cell);
      CHECK(std::isfinite(v));
    }
    ++rows;
  }
  return rows;
}

/// Whether gnuplot runs here (the development machines have it; a GPU machine may not).
inline bool gnuplot_available() { return std::system("gnuplot --version > /dev/null 2>&1") == 0; }

/// The summary is ok, the report exists, there are `expected_csv` CSV files, all finite, and (when
/// pngs) each plot script has its PNG.
inline void check_outputs(const fs::path& dir, const ProgramSummary& s, int expected_csv, bool pngs = true) {
  CHECK(s.ok);
  CHECK(fs::exists(s.report));
  CHECK(fs::file_size(s.report) > 100);
  int csv = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() == ".csv") {
      ++csv;
      CHECK(check_csv_finite(e.path()) > 0);
    }
    // Each plot script has its PNG when gnuplot is installed (it is a dependency of the project).
    if (pngs && e.path().extension() == ".gp") CHECK(fs::exists(e.path().parent_path() / e.path().stem()));
  }
  CHECK(csv == expected_csv);
}

/// The text of a file.
inline std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace ccmkit::notebooks::test
