#pragma once
// Output helpers shared by the comparison programs: CSV tables, PNG line plots through gnuplot, and
// a markdown report. Host only.

#include <filesystem>
#include <string>
#include <variant>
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

/// A results table with typed columns (a program's table of per-seed or per-cell results): integers,
/// reals and text, checked on every row; written as CSV with the reals exact (%.17g, strtod gives
/// the same double back) and text quoted where it holds a comma, a quote or a line break.
class ResultsTable {
 public:
  enum class Type { kInteger, kReal, kText };
  struct Column {
    std::string name;
    Type type = Type::kReal;
  };
  using Value = std::variant<long long, double, std::string>;  // in the order of Type

  explicit ResultsTable(std::vector<Column> columns);
  /// std::invalid_argument naming the column when a value's type or the row's size is wrong.
  void add_row(std::vector<Value> values);
  std::size_t rows() const { return rows_.size(); }
  const std::vector<Column>& columns() const { return columns_; }
  /// Typed access by row and column name (std::invalid_argument for an unknown name or wrong type).
  long long integer(std::size_t row, const std::string& column) const;
  double real(std::size_t row, const std::string& column) const;
  const std::string& text(std::size_t row, const std::string& column) const;
  std::string csv() const;
  void write(const std::filesystem::path& file) const;

 private:
  std::size_t index_of(const std::string& column, Type type) const;
  std::vector<Column> columns_;
  std::vector<std::vector<Value>> rows_;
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
