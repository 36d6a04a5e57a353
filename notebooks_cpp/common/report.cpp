#include "report.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "ccmkit/systems/atomic_file.hpp"

namespace ccmkit::notebooks {

CsvTable::CsvTable(std::vector<std::string> columns) : columns_(std::move(columns)) {
  if (columns_.empty()) throw std::invalid_argument("CsvTable: at least one column is required");
}

void CsvTable::add_row(const std::vector<double>& values) {
  if (values.size() != columns_.size())
    throw std::invalid_argument("CsvTable::add_row: got " + std::to_string(values.size()) + " values, expected " +
                                std::to_string(columns_.size()));
  rows_.push_back(values);
}

void CsvTable::write(const std::filesystem::path& file) const {
  // Temporary file + rename: a killed program never leaves a truncated CSV.
  AtomicOutputFile af(file);
  std::ostream& out = af.stream();
  for (std::size_t i = 0; i < columns_.size(); ++i) out << (i ? "," : "") << columns_[i];
  out << '\n' << std::setprecision(10);
  for (const auto& row : rows_) {
    for (std::size_t i = 0; i < row.size(); ++i) out << (i ? "," : "") << row[i];
    out << '\n';
  }
  af.commit();
}

ResultsTable::ResultsTable(std::vector<Column> columns) : columns_(std::move(columns)) {
  if (columns_.empty()) throw std::invalid_argument("ResultsTable: at least one column is required");
}

void ResultsTable::add_row(std::vector<Value> values) {
  if (values.size() != columns_.size())
    throw std::invalid_argument("ResultsTable::add_row: got " + std::to_string(values.size()) + " values, expected " +
                                std::to_string(columns_.size()));
  for (std::size_t i = 0; i < values.size(); ++i)
    if (values[i].index() != static_cast<std::size_t>(columns_[i].type))
      throw std::invalid_argument("ResultsTable::add_row: column '" + columns_[i].name + "' got a value of another type");
  rows_.push_back(std::move(values));
}

std::size_t ResultsTable::index_of(const std::string& column, Type type) const {
  for (std::size_t i = 0; i < columns_.size(); ++i)
    if (columns_[i].name == column) {
      if (columns_[i].type != type) throw std::invalid_argument("ResultsTable: column '" + column + "' has another type");
      return i;
    }
  throw std::invalid_argument("ResultsTable: no column '" + column + "'");
}

long long ResultsTable::integer(std::size_t row, const std::string& column) const {
  return std::get<long long>(rows_.at(row)[index_of(column, Type::kInteger)]);
}
double ResultsTable::real(std::size_t row, const std::string& column) const {
  return std::get<double>(rows_.at(row)[index_of(column, Type::kReal)]);
}
const std::string& ResultsTable::text(std::size_t row, const std::string& column) const {
  return std::get<std::string>(rows_.at(row)[index_of(column, Type::kText)]);
}

std::string ResultsTable::csv() const {
  const auto cell = [](const Value& v) -> std::string {
    if (const auto* i = std::get_if<long long>(&v)) return std::to_string(*i);
    if (const auto* d = std::get_if<double>(&v)) {
      if (!std::isfinite(*d)) return *d != *d ? "nan" : (*d > 0 ? "inf" : "-inf");
      char buf[40];
      std::snprintf(buf, sizeof buf, "%.17g", *d);
      return buf;
    }
    const auto& s = std::get<std::string>(v);
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string q(1, '"');
    for (char c : s) {
      if (c == '"') q += '"';
      q += c;
    }
    q += '"';
    return q;
  };
  std::string out;
  // (appends one by one: GCC 12's -Wrestrict false positive on `const char* + std::string`.)
  for (std::size_t i = 0; i < columns_.size(); ++i) {
    if (i) out += ',';
    out += columns_[i].name;
  }
  out += '\n';
  for (const auto& row : rows_) {
    for (std::size_t i = 0; i < row.size(); ++i) {
      if (i) out += ',';
      out += cell(row[i]);
    }
    out += '\n';
  }
  return out;
}

void ResultsTable::write(const std::filesystem::path& file) const { write_file_atomically(file, csv()); }

namespace {
std::string quoted(const std::string& s) {
  std::string r = "'";
  for (char c : s) r += (c == '\'') ? std::string("''") : std::string(1, c);
  return r + "'";
}
}  // namespace

bool plot_png(const std::filesystem::path& png, const std::vector<PlotSeries>& series, const PlotSettings& settings) {
  if (series.empty()) throw std::invalid_argument("plot_png: no series given for '" + png.string() + "'");
  const std::filesystem::path script = png.string() + ".gp";
  {
    AtomicOutputFile gp_file(script);
    std::ostream& gp = gp_file.stream();
    gp << "set terminal pngcairo size " << settings.width_px << "," << settings.height_px << " noenhanced\n"
       << "set output " << quoted(png.string()) << "\n"
       << "set datafile separator ','\n"
       << "set key below\n"
       << "set grid\n"
       << "set title " << quoted(settings.title) << "\n"
       << "set xlabel " << quoted(settings.xlabel) << "\n"
       << "set ylabel " << quoted(settings.ylabel) << "\n";
    if (settings.log_y) gp << "set logscale y\n";
    gp << "plot ";
    for (std::size_t i = 0; i < series.size(); ++i) {
      const auto& s = series[i];
      gp << (i ? ", \\\n     " : "") << quoted(s.csv.string()) << " every ::1 using " << s.x_column << ":"
         << s.y_column << " with " << s.style << " title " << quoted(s.title);
    }
    gp << "\n";
    gp_file.commit();
  }
  const std::string cmd = "gnuplot " + quoted(script.string()) + " > /dev/null 2>&1";
  return std::system(cmd.c_str()) == 0 && std::filesystem::exists(png);
}

MarkdownReport::MarkdownReport(std::string title) { text_ = "# " + title + "\n\n"; }

void MarkdownReport::heading(const std::string& text, int level) {
  text_ += std::string(static_cast<std::size_t>(std::max(1, level)), '#') + " " + text + "\n\n";
}

void MarkdownReport::paragraph(const std::string& text) { text_ += text + "\n\n"; }

void MarkdownReport::table(const std::vector<std::string>& header, const std::vector<std::vector<std::string>>& rows) {
  auto line = [](const std::vector<std::string>& cells) {
    std::string s = "|";
    for (const auto& c : cells) s += " " + c + " |";
    return s + "\n";
  };
  text_ += line(header);
  text_ += line(std::vector<std::string>(header.size(), "---"));
  for (const auto& r : rows) {
    if (r.size() != header.size())
      throw std::invalid_argument("MarkdownReport::table: a row has " + std::to_string(r.size()) + " cells, expected " +
                                  std::to_string(header.size()));
    text_ += line(r);
  }
  text_ += "\n";
}

void MarkdownReport::image(const std::string& alt, const std::string& relative_path) {
  text_ += "![" + alt + "](" + relative_path + ")\n\n";
}

void MarkdownReport::write(const std::filesystem::path& file) const {
  write_file_atomically(file, text_);
}

std::string format_number(double value, int significant) {
  if (!std::isfinite(value)) return value != value ? "nan" : (value > 0 ? "inf" : "-inf");
  std::ostringstream s;
  s << std::setprecision(significant) << value;
  return s.str();
}

}  // namespace ccmkit::notebooks
