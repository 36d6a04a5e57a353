#include "ccmkit/racing/plot.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "ccmkit/systems/atomic_file.hpp"

namespace ccmkit::racing {
namespace {
std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}
}  // namespace

bool write_png(const std::string& png_path, const std::vector<PlotSeries>& series, const PlotSettings& st) {
  std::string plot_cmd;
  for (std::size_t k = 0; k < series.size(); ++k) {
    const auto& s = series[k];
    if (s.x.size() != s.y.size())
      throw std::invalid_argument("write_png: series '" + s.title + "' has " + std::to_string(s.x.size()) + " x and " +
                                  std::to_string(s.y.size()) + " y values");
    const std::string dat = png_path + "." + std::to_string(k) + ".dat";
    {
      AtomicOutputFile af(dat);
      std::ostream& f = af.stream();
      f.precision(9);
      for (std::size_t i = 0; i < s.x.size(); ++i) f << s.x[i] << ' ' << s.y[i] << '\n';
      af.commit();
    }
    plot_cmd += (k ? ", " : "plot ") + quoted(dat) + " using 1:2 with " + s.style + (s.title.empty() ? std::string(" notitle") : " title " + quoted(s.title));
  }
  const std::string gp = png_path + ".gp";
  {
    AtomicOutputFile af(gp);
    std::ostream& f = af.stream();
    f << "set terminal pngcairo size " << st.width << "," << st.height << " enhanced font 'Sans,11'\n";
    f << "set output " << quoted(png_path) << "\n";
    f << "set title " << quoted(st.title) << "\nset xlabel " << quoted(st.xlabel) << "\nset ylabel " << quoted(st.ylabel) << "\n";
    f << "set grid\nset key outside right top\n";
    if (st.equal_axes) f << "set size ratio -1\n";
    f << (plot_cmd.empty() ? "plot 0 notitle" : plot_cmd) << "\n";
    af.commit();
  }
  std::error_code ec;
  std::filesystem::remove(png_path, ec);
  const std::string cmd = "gnuplot " + quoted(gp) + " > /dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  return rc == 0 && std::filesystem::exists(png_path);
}

}  // namespace ccmkit::racing
