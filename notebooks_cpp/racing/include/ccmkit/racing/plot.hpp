#pragma once
// A small gnuplot (pngcairo) writer kept inside notebooks_cpp/racing/ until a shared report
// helper (notebooks_cpp/common/report.hpp) exists; then this should be replaced by it.

#include <string>
#include <vector>

namespace ccmkit::racing {

struct PlotSeries {
  std::string title;  // empty: no key entry
  std::vector<double> x, y;
  std::string style = "lines";  // gnuplot "with" clause, e.g. "lines lw 2", "points pt 7 ps 0.5"
};

struct PlotSettings {
  std::string title, xlabel, ylabel;
  bool equal_axes = false;  // "set size ratio -1" (track plots)
  int width = 1000, height = 800;
};

/// Writes `<png>.dat` files and `<png>.gp`, runs gnuplot and returns true when the PNG exists
/// afterwards. Throws std::invalid_argument on series whose x and y lengths differ and
/// std::runtime_error when a file cannot be written; a missing gnuplot returns false.
bool write_png(const std::string& png_path, const std::vector<PlotSeries>& series, const PlotSettings& settings);

}  // namespace ccmkit::racing
