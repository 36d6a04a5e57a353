#pragma once
// The specification file of a campaign (<out>/spec.txt): every field of a program's resolved
// experiment specification as "<key> <value>" lines, written beside the report by the process that
// writes the outputs, and read back by --report-only, which re-renders the report from this file
// and the stored records without running anything (and without the metric files or a GPU).
//
// A program lists its specification's fields once, in a function template
//   template <class Spec, class Visit> void visit_fields(Spec& spec, Visit&& visit)
// calling visit("key", spec.field) for each; SpecWriter and SpecReader are the two visitors.
// Values: integers, bool (0/1), doubles exact (%.17g), strings (one line), vectors of doubles or
// strings (a count, then the items; strings separated by tabs).

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace ccmkit::notebooks::spec {

inline std::string exact_text(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

/// Writes each visited field as one line.
class SpecWriter {
 public:
  template <class T>
  void operator()(const char* key, const T& value) {
    text_ += key;
    text_ += ' ';
    text_ += encode(value);
    text_ += '\n';
  }
  const std::string& text() const { return text_; }

 private:
  static std::string encode(bool v) { return v ? "1" : "0"; }
  static std::string encode(double v) { return exact_text(v); }
  static std::string encode(const std::string& v) {
    if (v.find_first_of("\t\n") != std::string::npos)
      throw std::invalid_argument("spec: the text '" + v + "' holds a tab or a line break; expected one line");
    return v;
  }
  static std::string encode(const std::vector<double>& v) {
    std::string s = std::to_string(v.size());
    for (double x : v) s += ' ' + exact_text(x);
    return s;
  }
  static std::string encode(const std::vector<std::string>& v) {
    std::string s = std::to_string(v.size());
    for (const auto& x : v) s += '\t' + encode(x);
    return s;
  }
  template <class T>
  static std::string encode(const std::optional<T>& v) {
    return v ? "1 " + encode(*v) : std::string("0");
  }
  template <class T, std::enable_if_t<std::is_integral_v<T>, int> = 0>
  static std::string encode(T v) {
    return std::to_string(v);
  }
  std::string text_;
};

/// Reads each visited field from a spec file's text: std::runtime_error naming the file and key when
/// a key is missing or its value does not parse, or when the file has keys no field takes.
class SpecReader {
 public:
  SpecReader(const std::string& text, std::string source) : source_(std::move(source)) {
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);) {
      if (line.empty()) continue;
      const auto space = line.find(' ');
      if (space == std::string::npos) fail(line, "a line without a value");
      if (!values_.emplace(line.substr(0, space), line.substr(space + 1)).second) fail(line.substr(0, space), "a repeated key");
    }
  }
  static SpecReader from_file(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    if (!in) throw std::runtime_error("spec: cannot read '" + file.string() + "' (a finished campaign's spec.txt)");
    std::ostringstream s;
    s << in.rdbuf();
    return SpecReader(s.str(), file.string());
  }
  template <class T>
  void operator()(const char* key, T& value) {
    const auto it = values_.find(key);
    if (it == values_.end()) fail(key, "no such key");
    decode(key, it->second, value);
    values_.erase(it);
  }
  /// After every field is read: no key left over (a spec of another program or version).
  void finish() const {
    if (!values_.empty()) fail(values_.begin()->first, "a key this program does not know");
  }

 private:
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw std::runtime_error("spec: " + source_ + ": key '" + key + "': " + what);
  }
  double real(const std::string& key, const std::string& text) const {
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size()) fail(key, "'" + text + "' is not a number");
    return v;
  }
  long long integer(const std::string& key, const std::string& text) const {
    char* end = nullptr;
    const long long v = std::strtoll(text.c_str(), &end, 10);
    if (text.empty() || end != text.c_str() + text.size()) fail(key, "'" + text + "' is not an integer");
    return v;
  }
  void decode(const std::string& key, const std::string& t, bool& v) const { v = integer(key, t) != 0; }
  void decode(const std::string& key, const std::string& t, double& v) const { v = real(key, t); }
  void decode(const std::string&, const std::string& t, std::string& v) const { v = t; }
  void decode(const std::string& key, const std::string& t, std::vector<double>& v) const {
    std::istringstream in(t);
    std::string item;
    in >> item;
    const long long n = integer(key, item);
    v.clear();
    for (long long i = 0; i < n; ++i) {
      if (!(in >> item)) fail(key, "fewer items than its count");
      v.push_back(real(key, item));
    }
  }
  void decode(const std::string& key, const std::string& t, std::vector<std::string>& v) const {
    std::vector<std::string> parts;
    std::size_t start = 0;
    for (std::size_t tab; (tab = t.find('\t', start)) != std::string::npos; start = tab + 1) parts.push_back(t.substr(start, tab - start));
    parts.push_back(t.substr(start));
    if (static_cast<long long>(parts.size()) - 1 != integer(key, parts[0])) fail(key, "a count that differs from its items");
    v.assign(parts.begin() + 1, parts.end());
  }
  template <class T>
  void decode(const std::string& key, const std::string& t, std::optional<T>& v) const {
    if (t == "0") {
      v.reset();
      return;
    }
    if (t.rfind("1 ", 0) != 0) fail(key, "'" + t + "' is not an optional value");
    T inner{};
    decode(key, t.substr(2), inner);
    v = inner;
  }
  template <class T, std::enable_if_t<std::is_integral_v<T>, int> = 0>
  void decode(const std::string& key, const std::string& t, T& v) const {
    v = static_cast<T>(integer(key, t));
  }
  std::string source_;
  std::map<std::string, std::string> values_;
};

/// The spec text of `spec` (visit_fields(spec, visitor) lists its fields).
template <class Spec, class VisitFields>
std::string text_of(const Spec& spec, VisitFields&& visit_fields) {
  SpecWriter w;
  visit_fields(spec, w);
  return w.text();
}

}  // namespace ccmkit::notebooks::spec
