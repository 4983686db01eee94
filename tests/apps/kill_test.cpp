// The kill test (docs/reliability.md, "Outputs" and "How it is tested"): a fit with a report killed
// by SIGKILL at increasing delays, from its first instants to its end. After each kill, each output
// is either the complete previous one or a complete new one: the model file is byte for byte the
// old one or a model file the reader accepts; the report's index.html is the old one or a new one
// whose every figure is there and non-empty. Only hidden temporaries may be left
// (docs/reliability.md, "Outputs").
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <regex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "axisid/axis/model_file.hpp"
#include "test_support.hpp"

namespace {

namespace at = axisid::testing;
namespace fs = std::filesystem;

/// Starts `axisid args...` with stdout/stderr to /dev/null; returns its pid.
pid_t spawn(const std::vector<std::string>& args) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<char*> argv;
    std::string bin = AXISID_BINARY;
    argv.push_back(bin.data());
    std::vector<std::string> copy = args;
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    std::freopen("/dev/null", "w", stdout);
    std::freopen("/dev/null", "w", stderr);
    ::execv(bin.c_str(), argv.data());
    ::_exit(127);
  }
  return pid;
}

/// The figures an index.html refers to (src="..." and href="..." of .png/.svg files).
std::vector<std::string> figures_of(const std::string& html) {
  std::vector<std::string> out;
  const std::regex ref(R"re((?:src|href)="([^"]+\.(?:png|svg))")re");
  for (auto it = std::sregex_iterator(html.begin(), html.end(), ref); it != std::sregex_iterator();
       ++it) {
    out.push_back((*it)[1]);
  }
  return out;
}

TEST(KillTest, EveryOutputIsTheCompleteOldOrTheCompleteNewOne) {
  const fs::path dir = at::temp_dir("kill");
  const fs::path model = dir / "m.json", report = dir / "rep";
  const std::vector<std::string> args = {
      "fit",
      "--template",
      (at::source_dir() / "datasets/templates/theta4.json").string(),
      "--log",
      (at::source_dir() / "datasets/theta4/estimation_velocity.csv").string(),
      "--out",
      model.string(),
      "--report",
      report.string(),
      "--force",
      "--quiet",
      "--no-stages",
      "--max-iterations",
      "5",
      "--global-search",
      "never"};
  // A first complete run: the "previous" outputs, and how long a run takes here.
  const auto t0 = std::chrono::steady_clock::now();
  {
    const pid_t pid = spawn(args);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "first run failed";
  }
  const double full = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(fs::exists(model) && fs::exists(report / "index.html"));

  int kills = 0, completed = 0;
  for (double delay = 0.02; delay < 1.3 * full + 0.2; delay *= 1.7) {
    const std::string old_model = at::read_text(model);
    const std::string old_index = at::read_text(report / "index.html");
    const pid_t pid = spawn(args);
    std::this_thread::sleep_for(std::chrono::duration<double>(delay));
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    (WIFSIGNALED(status) ? kills : completed) += 1;

    // The model: the old bytes, or a complete model file.
    const std::string now_model = at::read_text(model);
    if (now_model != old_model) {
      EXPECT_NO_THROW((void)axisid::axis::parse_model_file(now_model, model.string(), true))
          << "delay " << delay << " s: a partial model file";
      EXPECT_NE(now_model.find("\"provenance\""), std::string::npos) << "delay " << delay;
    }
    // The report: the old page, or a new page with all its figures.
    ASSERT_TRUE(fs::exists(report / "index.html")) << "delay " << delay << " s: no index.html";
    const std::string now_index = at::read_text(report / "index.html");
    EXPECT_NE(now_index.find("</html>"), std::string::npos) << "delay " << delay;
    const auto figs = figures_of(now_index);
    EXPECT_FALSE(figs.empty());
    for (const auto& f : figs) {
      std::error_code ec;
      EXPECT_TRUE(fs::exists(report / f) && fs::file_size(report / f, ec) > 0)
          << "delay " << delay << " s: figure " << f << " of "
          << (now_index == old_index ? "the old" : "a new") << " report missing";
    }
    // Nothing but the outputs and hidden temporaries.
    for (const auto& e : fs::directory_iterator(dir)) {
      const std::string name = e.path().filename().string();
      EXPECT_TRUE(name == "m.json" || name == "rep" || name.rfind(".", 0) == 0)
          << "delay " << delay << " s: " << name;
    }
  }
  EXPECT_GT(kills, 2) << "the run ends before the first kill: the test shows nothing";
  RecordProperty("kills", kills);
  RecordProperty("completed", completed);
  fs::remove_all(dir);
}

}  // namespace
