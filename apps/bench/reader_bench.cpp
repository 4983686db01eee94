// axisid-bench-readers: time and peak memory of every input reader against the input's size
// (docs/reliability.md, "Budgets"). Not a timed test: it prints figures, one run of each reader
// and size in its own child process, whose peak resident memory is reset (/proc/self/clear_refs)
// once the input is made, so that the peak counted belongs to that parse alone.
//
//   axisid-bench-readers [--max-mb 100] [--reader NAME]
//
// For each reader the input grows in the dimension that made a reader quadratic before (rows,
// header columns, units items, metadata lines, JSON entries), at 1, 10 and 100 MB (up to
// --max-mb). Printed per line: reader, size, wall and CPU seconds of the parse, the parse's peak
// resident memory in MB (above what the child held before it), and CPU time and memory divided
// by the size, so that linear behaviour shows as constant ratios. On the shared machine the wall
// time includes waiting for a core; the CPU time is the figure to compare.
#include <sys/resource.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/wrist/geometry.hpp"
#include "axisid/wrist/scenario.hpp"

namespace {

namespace fs = std::filesystem;
using Maker = std::function<std::string(std::size_t bytes)>;
using Parser = std::function<void(const std::string& text)>;

struct Reader {
  const char* name;
  Maker make;
  Parser parse;
};

std::string csv_rows(std::size_t bytes) {
  std::string s = "# sample_time: 0.001\n# units: t s, u mA, w rad/s, q rad\nt,u,w,q\n";
  char line[128];
  for (std::size_t k = 0; s.size() < bytes; ++k) {
    const int n =
        std::snprintf(line, sizeof line, "%.6f,%.4f,%.6f,%.8f\n", 1e-3 * double(k),
                      300.0 * ((k / 50) % 2 ? 1 : -1), 0.001 * double(k % 977), 1e-6 * double(k));
    s.append(line, static_cast<std::size_t>(n));
  }
  return s;
}

std::string csv_wide_header(std::size_t bytes) {
  // One header of many columns (12 bytes each) and two rows.
  std::string h = "t", r1 = "0", r2 = "0.001";
  for (std::size_t j = 0; h.size() + r1.size() + r2.size() < bytes; ++j) {
    h += ",c" + std::to_string(j);
    r1 += ",0";
    r2 += ",1";
  }
  return "# sample_time: 0.001\n" + h + "\n" + r1 + "\n" + r2 + "\n";
}

std::string csv_units_line(std::size_t bytes) {
  // A units line naming every column of a wide header.
  std::string units = "t s", h = "t", r1 = "0", r2 = "0.001";
  for (std::size_t j = 0; units.size() + h.size() + r1.size() + r2.size() < bytes; ++j) {
    // Appended piece by piece: GCC 12 warns (-Wrestrict, a false positive) on "literal" + string.
    std::string c = "c";
    c += std::to_string(j);
    units += ", ";
    units += c;
    units += " mA";
    h += ",";
    h += c;
    r1 += ",0";
    r2 += ",1";
  }
  return "# sample_time: 0.001\n# units: " + units + "\n" + h + "\n" + r1 + "\n" + r2 + "\n";
}

std::string csv_metadata(std::size_t bytes) {
  std::string s = "# sample_time: 0.001\n";
  for (std::size_t j = 0; s.size() < bytes; ++j) s += "# key" + std::to_string(j) + ": value\n";
  return s + "t,u\n0,1\n0.001,2\n";
}

std::string mat_rows(std::size_t bytes) {
  // A level-5 .mat log of 3 channels; 32 bytes per sample of doubles.
  const auto n = static_cast<Eigen::Index>(bytes / 32);
  Eigen::VectorXd t(n);
  for (Eigen::Index k = 0; k < n; ++k) t[k] = 1e-3 * double(k);
  axisid::ident::Experiment e("bench", "bench", t, 1e-3);
  e.add_channel({"u", "mA", Eigen::VectorXd::Constant(n, 3.0)});
  e.add_channel({"w", "rad/s", t * 0.5});
  e.add_channel({"q", "rad", t * 0.25});
  const fs::path p =
      fs::temp_directory_path() / ("axisid-bench-" + std::to_string(::getpid()) + ".mat");
  axisid::ident::write_log_mat(p, e, true);
  std::string bytes_read = axisid::read_file(p);
  fs::remove(p);
  return bytes_read;
}

std::string model_json(std::size_t bytes) {
  // A fitted model whose provenance lists many logs (the part of a model file that grows).
  std::string s =
      R"({"structure": {"electronic": "second_order", "nonlinearity": "deadzone_hysteresis",
 "mechanics": "first_order"},
 "parameters": {"K": 0.9955, "w0": 730.97, "xi": 0.4258, "tau_z": 0.0, "h": 75.0, "d": 115.0,
                "k": 0.5969, "T": 0.539},
 "provenance": {"tool": "axisid", "logs": [)";
  for (std::size_t j = 0; s.size() < bytes; ++j) {
    if (j) s += ",";
    s += "{\"path\": \"log";
    s += std::to_string(j);
    s +=
        ".csv\", \"sha256\": \"0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef\"}";
  }
  return s + "]}}\n";
}

std::string geometry_json(std::size_t bytes) {
  // The bundled geometry, padded with blanks and line breaks (the only way a valid geometry
  // grows: its keys are a closed set).
  std::string g = axisid::wrist::geometry_to_json(axisid::wrist::WristGeometry{});
  const std::size_t at = g.find('{') + 1;
  std::string pad;
  while (pad.size() + g.size() < bytes) pad += "                                               \n";
  return g.substr(0, at) + pad + g.substr(at);
}

std::string scenario_json(std::size_t bytes) {
  // The bundled surgeon-repositioning scenario with many more arm motions.
  const std::string base =
      axisid::read_file(AXISID_SOURCE_DIR "/datasets/scenarios/surgeon_repositioning.json");
  const std::size_t at = base.find("\"motions\": [") + 12;
  std::string motions;
  for (std::size_t j = 0; motions.size() + base.size() < bytes; ++j) {
    motions += "{\"start\": " + std::to_string(double(j % 3)) +
               ", \"duration\": 0.5, \"axis\": [0, 1, 0], \"angle_deg\": 0.001}, ";
  }
  return base.substr(0, at) + motions + base.substr(at);
}

const std::vector<Reader>& readers() {
  using axisid::ident::parse_log;
  static const std::vector<Reader> r = {
      {"csv_rows", csv_rows, [](const std::string& t) { (void)parse_log(t, "bench.csv"); }},
      {"csv_header_columns", csv_wide_header,
       [](const std::string& t) { (void)parse_log(t, "bench.csv"); }},
      {"csv_units_line", csv_units_line,
       [](const std::string& t) { (void)parse_log(t, "bench.csv"); }},
      {"csv_metadata_lines", csv_metadata,
       [](const std::string& t) { (void)parse_log(t, "bench.csv"); }},
      {"mat_level5_rows", mat_rows, [](const std::string& t) { (void)parse_log(t, "bench.mat"); }},
      {"model_json", model_json,
       [](const std::string& t) { (void)axisid::axis::parse_model_file(t, "bench.json"); }},
      {"geometry_json", geometry_json,
       [](const std::string& t) { (void)axisid::wrist::parse_geometry(t, "bench.json"); }},
      {"scenario_json", scenario_json,
       [](const std::string& t) { (void)axisid::wrist::parse_scenario(t, "bench.json"); }},
  };
  return r;
}

/// A field of /proc/self/status in kB ("VmRSS", "VmHWM").
long status_kb(const char* key) {
  FILE* f = std::fopen("/proc/self/status", "r");
  if (f == nullptr) return -1;
  char line[256];
  long v = -1;
  const std::size_t n = std::strlen(key);
  while (std::fgets(line, sizeof line, f) != nullptr) {
    if (std::strncmp(line, key, n) == 0 && line[n] == ':') v = std::atol(line + n + 1);
  }
  std::fclose(f);
  return v;
}

/// Resets the peak resident size (VmHWM) to the current one (Linux: clear_refs "5").
void reset_peak() {
  if (FILE* f = std::fopen("/proc/self/clear_refs", "w")) {
    std::fputs("5", f);
    std::fclose(f);
  }
}

}  // namespace

int main(int argc, char** argv) {
  double max_mb = 100;
  std::string only;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--max-mb") == 0 && i + 1 < argc) {
      max_mb = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--reader") == 0 && i + 1 < argc) {
      only = argv[++i];
    } else {
      std::fprintf(stderr, "usage: axisid-bench-readers [--max-mb N] [--reader NAME]\n");
      return 2;
    }
  }
  std::printf("%-20s %9s %9s %9s %10s %12s %12s  %s\n", "reader", "input MB", "wall s", "CPU s",
              "peak MB", "CPU s/MB", "peak MB/MB", "status");
  for (const auto& rd : readers()) {
    if (!only.empty() && only != rd.name) continue;
    for (double mb : {1.0, 10.0, 100.0}) {
      if (mb > max_mb) break;
      int pipefd[2];
      if (::pipe(pipefd) != 0) return 1;
      const pid_t pid = ::fork();
      if (pid == 0) {
        ::close(pipefd[0]);
        const std::string text = rd.make(static_cast<std::size_t>(mb * (1 << 20)));
        reset_peak();  // the input's own making does not count
        const long before = status_kb("VmRSS");
        timespec c0{}, c1{};
        clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c0);
        const auto t0 = std::chrono::steady_clock::now();
        std::string status = "ok";
        try {
          rd.parse(text);
        } catch (const std::exception& e) {
          status = std::string("refused: ") + e.what();
        }
        const double s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c1);
        const long peak = status_kb("VmHWM");
        const double cpu = double(c1.tv_sec - c0.tv_sec) + 1e-9 * double(c1.tv_nsec - c0.tv_nsec);
        char buf[512];
        const int n = std::snprintf(buf, sizeof buf, "%.17g %.17g %ld %zu %.200s", s, cpu,
                                    peak - before, text.size(), status.c_str());
        (void)!::write(pipefd[1], buf, static_cast<std::size_t>(n));
        ::_exit(0);
      }
      ::close(pipefd[1]);
      char buf[512] = {};
      std::size_t got = 0;
      while (got < sizeof buf - 1) {
        const ssize_t n = ::read(pipefd[0], buf + got, sizeof buf - 1 - got);
        if (n <= 0) break;
        got += static_cast<std::size_t>(n);
      }
      ::close(pipefd[0]);
      int wstatus = 0;
      ::waitpid(pid, &wstatus, 0);
      double s = 0, cpu = 0;
      long parse_kb = 0;
      std::size_t size = 0;
      char status[256] = "crashed";
      if (got > 0)
        std::sscanf(buf, "%lf %lf %ld %zu %255[^\n]", &s, &cpu, &parse_kb, &size, status);
      const double in_mb = double(size) / (1 << 20);
      // The parse's own peak: the peak since the reset minus what the child held (the input).
      const double parse_mb = double(parse_kb) / 1024.0;
      std::printf("%-20s %9.1f %9.3f %9.3f %10.1f %12.4f %12.2f  %s\n", rd.name, in_mb, s, cpu,
                  parse_mb, cpu / in_mb, parse_mb / in_mb, status);
      std::fflush(stdout);
    }
  }
  return 0;
}
