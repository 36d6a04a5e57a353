#pragma once
// Output helpers shared by the comparison programs: CSV tables, PNG line plots through gnuplot, and
// a markdown report. Host only.

#include <filesystem>
#include <string>
#include <vector>

namespace ccmkit::notebooks {

/// A CSV table: a header row, then rows of numbers (written with 10 significant digits).
class CsvTable {
 public:
  explicit CsvTable(std::vector<std::string> columns);
  void add_row(const std::vector<double>& values);  // throws if the size differs from the header
  void write(const std::filesystem::path& file) const;
  const std::vector<std::string>& columns() const { return columns_; }
  std::size_t rows() const { return rows_.size(); }

 private:
  std::vector<std::string> columns_;
  std::vector<std::vector<double>> rows_;
};

/// One curve of a line plot: columns of a CSV file (1-based, gnuplot convention).
struct PlotSeries {
  std::filesystem::path csv;
  int x_column = 1;
  int y_column = 2;
  std::string title;
  std::string style = "lines";  // gnuplot "with" style
};

struct PlotSettings {
  std::string title;
  std::string xlabel;
  std::string ylabel;
  bool log_y = false;
  int width_px = 900;
  int height_px = 560;
};

/// Writes <png>.gp and renders it with gnuplot. Returns false (and leaves the script) when gnuplot
/// is not installed or fails, so a program can say so in its report instead of aborting.
bool plot_png(const std::filesystem::path& png, const std::vector<PlotSeries>& series, const PlotSettings& settings);

/// A markdown report assembled section by section.
class MarkdownReport {
 public:
  explicit MarkdownReport(std::string title);
  void heading(const std::string& text, int level = 2);
  void paragraph(const std::string& text);
  void table(const std::vector<std::string>& header, const std::vector<std::vector<std::string>>& rows);
  void image(const std::string& alt, const std::string& relative_path);
  void write(const std::filesystem::path& file) const;
  const std::string& text() const { return text_; }

 private:
  std::string text_;
};

/// Fixed-precision number formatting for tables.
std::string format_number(double value, int significant = 4);

}  // namespace ccmkit::notebooks
