// gnuplot figures: script and data in a private temporary folder, gnuplot spawned without a shell.
#include "axisid/report/plot.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <utility>
#include <vector>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"

extern char** environ;

namespace axisid::report {

namespace fs = std::filesystem;

namespace {

/// A private temporary folder beside the figure (hidden: ".axisid-plot-XXXXXX"), removed with
/// its content, and on SIGINT/SIGTERM (axisid::register_temporary). Beside the figure, not in
/// $TMPDIR: a run killed outright leaves it next to the outputs, where the user sees it, and a
/// staged report keeps it inside its own hidden staging folder.
class TempFolder {
 public:
  /// Beside `beside` (a figure's stem); in $TMPDIR when it is empty (the gnuplot probe).
  explicit TempFolder(const fs::path& beside) {
    const fs::path dir = beside.empty()             ? fs::temp_directory_path()
                         : beside.has_parent_path() ? beside.parent_path()
                                                    : fs::path(".");
    std::string tmpl = (dir / ".axisid-plot-XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) {
      throw PlotError(std::string("cannot create a temporary folder beside ") + beside.string() +
                      ": " + std::strerror(errno));
    }
    path_ = tmpl;
    axisid::register_temporary(path_);
  }
  ~TempFolder() {
    std::error_code ec;
    fs::remove_all(path_, ec);
    axisid::unregister_temporary(path_);
  }
  TempFolder(const TempFolder&) = delete;
  TempFolder& operator=(const TempFolder&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

/// A gnuplot string expression with the literal text `s`: single-quoted pieces (no escapes
/// inside except '' for a quote) joined by "\n" where `s` has a line break; other control
/// characters become spaces.
std::string quoted(const std::string& s) {
  std::string out = "'";
  for (const char c : s) {
    if (c == '\'') {
      out += "''";
    } else if (c == '\n') {
      out += "'.\"\\n\".'";
    } else if (static_cast<unsigned char>(c) < 0x20) {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out + "'";
}

std::string num(double v) {
  if (!std::isfinite(v)) return "NaN";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

void write_plain(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
  if (!out) throw PlotError("cannot write the temporary file " + p.string());
}

/// Runs `gnuplot script` with stdin from /dev/null and stdout/stderr to `log`; returns the exit
/// status, or -1 with errno set when gnuplot could not be started.
int run_gnuplot(const fs::path& script, const fs::path& log) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  // The program may block SIGINT/SIGTERM in its threads (axisid::install_interrupt_cleanup);
  // gnuplot starts with none blocked, so an interrupt ends it too.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t none;
  sigemptyset(&none);
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK);
  std::string prog = "gnuplot", arg = script.string();
  char* argv[] = {prog.data(), arg.data(), nullptr};
  pid_t pid = 0;
  const int rc = ::posix_spawnp(&pid, "gnuplot", &actions, &attr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) {
    errno = rc;
    return -1;
  }
  axisid::register_child(pid);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) {
      axisid::unregister_child(pid);
      return -1;
    }
  }
  axisid::unregister_child(pid);
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

std::string read_log_text(const fs::path& log) {
  std::ifstream in(log, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string s = ss.str();
  if (s.size() > 600) s = s.substr(0, 600) + "...";
  return s;
}

/// Renders `body` (the gnuplot commands after the terminal and output lines, reading `data.txt`
/// from the temporary folder) to STEM.svg and/or STEM.png (o.formats).
FigureFiles render(const fs::path& stem, const std::string& data, const std::string& body,
                   const FigureOptions& o) {
  if (auto m = o.check(); !m.empty()) throw std::invalid_argument("figure: " + m);
  const bool want_svg = o.formats != FigureFormats::png;
  const bool want_png = o.formats != FigureFormats::svg;
  FigureFiles files;
  if (want_svg) files.svg = stem.string() + ".svg";
  if (want_png) files.png = stem.string() + ".png";
  if (!o.overwrite) {
    for (const auto& p : {files.svg, files.png}) {
      if (!p.empty() && fs::exists(p)) {
        throw InputError(p.string(), "", "output exists; pass --force to overwrite it");
      }
    }
  }
  TempFolder tmp(stem);
  const fs::path data_path = tmp.path() / "data.txt";
  const fs::path svg = tmp.path() / "figure.svg";
  const fs::path png = tmp.path() / "figure.png";
  const fs::path script = tmp.path() / "figure.gp";
  const fs::path log = tmp.path() / "gnuplot.log";
  write_plain(data_path, data);
  const std::string size = std::to_string(o.width_px) + "," + std::to_string(o.height_px);
  std::string labels = "set encoding utf8\nset datafile missing 'NaN'\n";
  labels += "DATA = " + quoted(data_path.string()) + "\n";
  if (!o.title.empty()) labels += "set title " + quoted(o.title) + "\n";
  if (!o.xlabel.empty()) labels += "set xlabel " + quoted(o.xlabel) + "\n";
  if (!o.ylabel.empty()) labels += "set ylabel " + quoted(o.ylabel) + "\n";
  std::string s = labels;
  if (want_svg) {
    s += "set terminal svg size " + size + " noenhanced background rgb 'white' font 'Sans,12'\n";
    s += "set output " + quoted(svg.string()) + "\n" + body + "\nunset output\n";
  }
  if (want_png) {
    s += "if (strstrt(GPVAL_TERMINALS, 'pngcairo') > 0) {\n  set terminal pngcairo size " + size +
         " noenhanced background rgb 'white' font 'Sans,11'\n} else {\n  set terminal "
         "png size " +
         size + " noenhanced background rgb 'white'\n}\n";
    s += "set output " + quoted(png.string()) + "\n" + body + "\nunset output\n";
  }
  write_plain(script, s);
  const int status = run_gnuplot(script, log);
  if (status < 0) {
    if (errno == ENOENT) {
      throw PlotError(
          "gnuplot not found on PATH: install gnuplot (Debian: gnuplot-nox) to "
          "write figures");
    }
    throw PlotError(std::string("cannot run gnuplot: ") + std::strerror(errno));
  }
  if (status != 0) {
    throw PlotError("gnuplot failed (exit " + std::to_string(status) + ") on " + stem.string() +
                    ": " + read_log_text(log));
  }
  std::vector<std::pair<fs::path, fs::path>> outputs;  // (gnuplot's file, destination)
  if (want_svg) outputs.emplace_back(svg, files.svg);
  if (want_png) outputs.emplace_back(png, files.png);
  for (const auto& [made, dest] : outputs) {
    std::error_code ec;
    if (!fs::exists(made, ec) || fs::file_size(made, ec) == 0) {
      throw PlotError("gnuplot wrote no " + made.extension().string() + " file for " +
                      stem.string() + ": " + read_log_text(log));
    }
  }
  for (const auto& [made, dest] : outputs) {
    axisid::write_file_atomic(dest, axisid::read_file(made), true);
  }
  return files;
}

bool valid_colour(const std::string& c) {
  const auto hex = [](char h) {
    return (h >= '0' && h <= '9') || (h >= 'a' && h <= 'f') || (h >= 'A' && h <= 'F');
  };
  return c.size() == 7 && c[0] == '#' && std::all_of(c.begin() + 1, c.end(), hex);
}

void check_curves(const std::vector<Curve>& curves) {
  if (curves.empty()) throw std::invalid_argument("plot: no curves");
  for (const auto& c : curves) {
    if (!c.colour.empty() && !valid_colour(c.colour)) {
      throw std::invalid_argument("plot: curve '" + c.title + "': colour must be #rrggbb (got '" +
                                  c.colour + "')");
    }
    if (!std::isfinite(c.line_width) || c.line_width < 0) {
      throw std::invalid_argument("plot: curve '" + c.title + "': line width must be >= 0");
    }
    if (c.x.size() != c.y.size()) {
      throw std::invalid_argument("plot: curve '" + c.title + "' has " +
                                  std::to_string(c.x.size()) + " x and " +
                                  std::to_string(c.y.size()) + " y values");
    }
    if (c.x.size() == 0) throw std::invalid_argument("plot: curve '" + c.title + "' is empty");
  }
}

std::string curves_data(const std::vector<Curve>& curves) {
  std::string d;
  for (std::size_t i = 0; i < curves.size(); ++i) {
    if (i > 0) d += "\n\n";
    d += "# " + std::to_string(i) + "\n";
    for (Eigen::Index k = 0; k < curves[i].x.size(); ++k) {
      d += num(curves[i].x[k]) + " " + num(curves[i].y[k]) + "\n";
    }
  }
  return d;
}

/// The gnuplot style of a curve: lines or points, width, colour, dash.
std::string curve_style(const Curve& c, bool points) {
  const double w = c.line_width > 0 ? c.line_width : 1.5;
  std::string s = points ? "with points pt 7 ps " + num(0.2 * w) : "with lines lw " + num(w);
  if (!c.colour.empty()) s += " lc rgb '" + c.colour + "'";
  if (c.dashed && !points) s += " dt 2";
  return s;
}

/// `plot` of curves number first..first+n-1 of the data file.
std::string plot_command(const std::vector<Curve>& curves, std::size_t first, bool all_points) {
  std::string p = "plot ";
  for (std::size_t i = 0; i < curves.size(); ++i) {
    if (i > 0) p += ", \\\n     ";
    p += "DATA index " + std::to_string(first + i) + " using 1:2 " +
         curve_style(curves[i], all_points || curves[i].points) + " title " +
         quoted(curves[i].title);
  }
  return p;
}

std::string curves_plot(const std::vector<Curve>& curves, bool all_points) {
  return "set grid\nset key outside top center horizontal\n" + plot_command(curves, 0, all_points);
}

}  // namespace

std::string FigureOptions::check() const {
  for (const auto& [name, px] :
       {std::pair{"width_px", width_px}, std::pair{"height_px", height_px}}) {
    if (px < 100 || px > 10000) {
      return std::string(name) + " must lie in 100..10000 pixels (got " + std::to_string(px) + ")";
    }
  }
  return {};
}

std::string HeatmapOptions::check() const {
  if (!valid_colour(nan_colour)) return "nan_colour must be #rrggbb (got '" + nan_colour + "')";
  return {};
}

Curve envelope_curve(std::string title, const Eigen::VectorXd& x, const Eigen::VectorXd& y,
                     Eigen::Index max_points) {
  Curve c;
  c.title = std::move(title);
  const Eigen::Index n = x.size();
  if (n <= max_points) {
    c.x = x;
    c.y = y;
    return c;
  }
  const Eigen::Index buckets = std::max<Eigen::Index>(1, max_points / 2);
  std::vector<double> xs, ys;
  xs.reserve(2 * buckets + 2);
  ys.reserve(2 * buckets + 2);
  for (Eigen::Index b = 0; b < buckets; ++b) {
    const Eigen::Index lo = b * n / buckets, hi = (b + 1) * n / buckets;
    if (hi <= lo) continue;
    Eigen::Index imin = lo, imax = lo;
    for (Eigen::Index k = lo; k < hi; ++k) {
      if (y(k) < y(imin)) imin = k;
      if (y(k) > y(imax)) imax = k;
    }
    const Eigen::Index a = std::min(imin, imax), z = std::max(imin, imax);
    xs.push_back(x(a));
    ys.push_back(y(a));
    if (z != a) {
      xs.push_back(x(z));
      ys.push_back(y(z));
    }
  }
  c.x = Eigen::Map<Eigen::VectorXd>(xs.data(), static_cast<Eigen::Index>(xs.size()));
  c.y = Eigen::Map<Eigen::VectorXd>(ys.data(), static_cast<Eigen::Index>(ys.size()));
  return c;
}

bool gnuplot_available() {
  try {
    TempFolder tmp{fs::path()};
    const fs::path script = tmp.path() / "probe.gp";
    write_plain(script, "exit\n");
    return run_gnuplot(script, tmp.path() / "probe.log") == 0;
  } catch (const std::exception&) {
    return false;
  }
}

FigureFiles plot_time_series(const fs::path& stem, const std::vector<Curve>& curves,
                             const FigureOptions& options) {
  check_curves(curves);
  return render(stem, curves_data(curves), curves_plot(curves, false), options);
}

FigureFiles plot_with_residuals(const fs::path& stem, const std::vector<Curve>& curves,
                                const std::vector<Curve>& residuals, const FigureOptions& options,
                                const std::string& residual_ylabel) {
  check_curves(curves);
  check_curves(residuals);
  std::vector<Curve> all = curves;
  all.insert(all.end(), residuals.begin(), residuals.end());
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin;
  for (const auto& c : all) {
    for (Eigen::Index k = 0; k < c.x.size(); ++k) {
      if (std::isfinite(c.x[k])) {
        xmin = std::min(xmin, c.x[k]);
        xmax = std::max(xmax, c.x[k]);
      }
    }
  }
  // The title and the key sit above the upper panel; the x label only under the lower one.
  // Both panels share the left and right margins so that their time axes line up.
  // Every setting the lower panel changes is set again here: the script draws the same body
  // once per format (SVG, then PNG).
  std::string body =
      "set grid\nset lmargin 12\nset rmargin 3\nunset xlabel\n"
      "set tmargin\nset key outside top center horizontal noopaque\n";
  body += options.title.empty() ? "unset title\n" : "set title " + quoted(options.title) + "\n";
  body += options.ylabel.empty() ? "unset ylabel\n" : "set ylabel " + quoted(options.ylabel) + "\n";
  if (xmax > xmin) body += "set xrange [" + num(xmin) + ":" + num(xmax) + "]\n";
  body +=
      "set multiplot\nset size 1,0.66\nset origin 0,0.34\nset bmargin 1\n"
      "set format x ''\n";
  body += plot_command(curves, 0, false) + "\n";
  body +=
      "unset title\nset size 1,0.34\nset origin 0,0\nset tmargin 0.5\nset bmargin 3.5\n"
      "set format x '% h'\nset key inside top right horizontal opaque\n";
  body += "set xlabel " + quoted(options.xlabel) + "\nset ylabel " + quoted(residual_ylabel) + "\n";
  body += plot_command(residuals, curves.size(), false) +
          ", \\\n     0 with lines lc rgb '#606060' lw 0.8 notitle\nunset multiplot";
  FigureOptions o = options;
  o.xlabel.clear();  // set inside the body, on the lower panel only
  return render(stem, curves_data(all), body, o);
}

FigureFiles plot_xy(const fs::path& stem, const std::vector<Curve>& curves,
                    const FigureOptions& options) {
  check_curves(curves);
  return render(stem, curves_data(curves), curves_plot(curves, true), options);
}

FigureFiles plot_correlation(const fs::path& stem, const Eigen::VectorXi& lags,
                             const Eigen::VectorXd& values, double bound,
                             const FigureOptions& options) {
  if (lags.size() == 0 || lags.size() != values.size()) {
    throw std::invalid_argument("plot_correlation: empty or inconsistent correlation");
  }
  std::string d;
  for (Eigen::Index k = 0; k < lags.size(); ++k) {
    d += std::to_string(lags[k]) + " " + num(values[k]) + "\n";
  }
  const std::string b = num(bound);
  char shown[32];  // the legend: three significant digits
  std::snprintf(shown, sizeof shown, "%.3g", bound);
  const std::string body =
      "set grid\nset key outside top center horizontal\nset xrange [" +
      std::to_string(lags[0] - 1) + ":" + std::to_string(lags[lags.size() - 1] + 1) +
      "]\nplot DATA using 1:2 with impulses lw 2 title 'correlation', \\\n     " + b +
      " with lines dt 2 lc rgb 'red' title " + quoted(std::string("99 % bound +-") + shown) +
      ", \\\n     -" + b + " with lines dt 2 lc rgb 'red' notitle";
  return render(stem, d, body, options);
}

FigureFiles plot_heatmap(const fs::path& stem, const Eigen::VectorXd& x, const Eigen::VectorXd& y,
                         const Eigen::MatrixXd& z, const FigureOptions& options,
                         const HeatmapOptions& h) {
  if (x.size() < 2 || y.size() < 2 || z.rows() != x.size() || z.cols() != y.size()) {
    throw std::invalid_argument("plot_heatmap: need x (n >= 2), y (m >= 2) and an n x m z; got " +
                                std::to_string(x.size()) + ", " + std::to_string(y.size()) +
                                " and " + std::to_string(z.rows()) + " x " +
                                std::to_string(z.cols()));
  }
  if (!x.allFinite() || !y.allFinite()) {
    throw std::invalid_argument("plot_heatmap: x and y must be finite");
  }
  if (auto m = h.check(); !m.empty()) throw std::invalid_argument("plot_heatmap: " + m);
  double zmin = std::numeric_limits<double>::infinity(), zmax = -zmin;
  bool any_nan = false;
  for (Eigen::Index i = 0; i < z.rows(); ++i) {
    for (Eigen::Index j = 0; j < z.cols(); ++j) {
      const double v = z(i, j);
      if (std::isnan(v)) {
        any_nan = true;
      } else if (std::isinf(v)) {
        throw std::invalid_argument("plot_heatmap: z holds an infinity");
      } else {
        zmin = std::min(zmin, v);
        zmax = std::max(zmax, v);
      }
    }
  }
  const bool any_finite = zmin <= zmax;
  // gnuplot's `with image` needs every cell: a NaN cell carries a finite stand-in in column 3
  // and the flag 1 in column 4, and an opaque layer (rgbalpha) paints the flagged cells.
  const double filler = any_finite ? zmin : 0.0;
  std::string d;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    for (Eigen::Index j = 0; j < y.size(); ++j) {
      const bool nan = std::isnan(z(i, j));
      d +=
          num(x[i]) + " " + num(y[j]) + " " + num(nan ? filler : z(i, j)) + (nan ? " 1\n" : " 0\n");
    }
    d += "\n";
  }
  std::string body = "set view map\nset palette rgbformulae 33,13,10\n";
  if (!h.zlabel.empty()) body += "set cblabel " + quoted(h.zlabel) + "\n";
  if (h.equal_axes) body += "set size ratio -1\n";
  if (any_finite && zmax > zmin) body += "set cbrange [" + num(zmin) + ":" + num(zmax) + "]\n";
  const std::string ylo = num(y.minCoeff()), yhi = num(y.maxCoeff());
  body += "set xrange [" + num(x.minCoeff()) + ":" + num(x.maxCoeff()) + "]\nset yrange [" +
          (h.reverse_y ? yhi + ":" + ylo : ylo + ":" + yhi) + "]\n";
  body += "plot DATA using 1:2:3 with image notitle";
  if (any_nan) {
    const auto channel = [&](int k) {
      return std::to_string(std::stoi(h.nan_colour.substr(1 + 2 * k, 2), nullptr, 16));
    };
    body += ", \\\n     DATA using 1:2:(" + channel(0) + "):(" + channel(1) + "):(" + channel(2) +
            "):($4 * 255) with rgbalpha notitle";
  }
  // Marks (joint limits) as dashed black lines over the map (arrows in front of the image), and
  // one key entry for all of them.
  const double xlo = x.minCoeff(), xhi = x.maxCoeff(), ylo_v = y.minCoeff(), yhi_v = y.maxCoeff();
  std::string arrows;
  const std::string style = " nohead front dt 2 lw 2.5 lc rgb 'black'\n";
  for (const double v : h.x_marks) {
    if (std::isfinite(v) && v >= xlo && v <= xhi) {
      arrows += "set arrow from " + num(v) + "," + ylo + " to " + num(v) + "," + yhi + style;
    }
  }
  for (const double v : h.y_marks) {
    if (std::isfinite(v) && v >= ylo_v && v <= yhi_v) {
      arrows +=
          "set arrow from " + num(xlo) + "," + num(v) + " to " + num(xhi) + "," + num(v) + style;
    }
  }
  if (!arrows.empty()) {
    body = arrows + "set key outside bottom center horizontal\n" + body +
           ", \\\n     NaN with lines dt 2 lw 2.5 lc rgb 'black' title " + quoted(h.marks_title);
  }
  return render(stem, d, body, options);
}

FigureFiles plot_heatmap(const fs::path& stem, const Eigen::VectorXd& x, const Eigen::VectorXd& y,
                         const Eigen::MatrixXd& z, const FigureOptions& options,
                         const std::string& zlabel) {
  HeatmapOptions h;
  h.zlabel = zlabel;
  return plot_heatmap(stem, x, y, z, options, h);
}

}  // namespace axisid::report
