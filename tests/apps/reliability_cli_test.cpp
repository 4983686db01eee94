// docs/reliability.md, "Messages and exit codes, second round", through the program: each hostile
// or odd input of that review refused cleanly (exit 1 for bad data, 2 for bad usage, one line
// naming the file/option/key) or handled correctly. One table of cases; each case is its own test
// (docs/reliability.md, "How it is tested").
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "test_support.hpp"

namespace {

namespace at = axisid::testing;
namespace fs = std::filesystem;

const char* const kModel = R"({"structure": {"electronic": "second_order",
  "nonlinearity": "deadzone_hysteresis", "mechanics": "first_order"},
 "parameters": {"K": 0.9955, "w0": 730.97, "xi": 0.4258, "tau_z": 0.0,
                "h": 75.0, "d": 115.0, "k": 0.5969, "T": 0.539},
 "controller": {"type": "velocity_pi", "Ts": 0.001, "kp": 2.0, "ki": 20.0, "u_max": 1500.0},
 "units": {"u": "mA", "i": "mA", "w": "rad/s", "q": "rad"}}
)";

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (auto p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) {
    s.replace(p, from.size(), to);
  }
  return s;
}

/// A 1 kHz log of n samples: u and w_ref square waves, w and q zero.
std::string log_csv(int n, double Ts = 0.001) {
  std::string s = "# sample_time: " + std::to_string(Ts) + "\nt,u,w_ref,w,q\n";
  for (int k = 0; k < n; ++k) {
    const bool high = (k / 50) % 2 == 0;
    s += std::to_string(k * Ts) + (high ? ",300,2" : ",-300,-2") + ",0,0\n";
  }
  return s;
}

std::string shell_quote(const std::string& s) { return "'" + replace_all(s, "'", "'\\''") + "'"; }

/// Runs a shell command line; {bin} is the axisid binary and {dir} the test's folder.
at::RunResult sh(const std::string& line, const fs::path& dir) {
  const std::string cmd = replace_all(
      replace_all(line, "{bin}", std::string("'") + AXISID_BINARY + "'"), "{dir}", dir.string());
  const fs::path out = dir / ".stdout", err = dir / ".stderr";
  const std::string full =
      "( " + cmd + " ) >'" + out.string() + "' 2>'" + err.string() + "' </dev/null";
  const int status = std::system(("bash -c " + shell_quote(full)).c_str());
  at::RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = at::read_text(out);
  r.err = at::read_text(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

struct CliCase {
  const char* name;
  const char* command;  ///< shell line ({bin}, {dir})
  int exit_code;
  std::vector<const char*> in_stderr;  ///< each must appear in the one-line message
};

// The files every case may use, written by the fixture: model.json (the paper axis), log.csv
// (200 samples at 1 kHz), log2ms.csv (the same at 2 ms), tmpl.json (the theta4 template),
// one.csv (a single sample with a sample time), and the variants named in the cases.
// clang-format off
const CliCase kCases[] = {
    // 1. the crash
    {"CalibrateInfiniteNoise", "{bin} wrist calibrate --simulate --noise-mm inf --json", 2,
     {"--noise-mm"}},
    {"CalibrateHugeMeasurement", "{bin} wrist calibrate --measurements {dir}/meas_huge.csv", 1,
     {"meas_huge.csv", "line 2", "tip_x", "outside"}},
    // 2. work that does not end
    {"ModelW0Huge", "{bin} simulate --model {dir}/w0huge.json --input {dir}/log.csv --out {dir}/s.csv",
     1, {"w0huge.json", "parameters.w0", "<= 100000"}},
    {"TemplateBoundsReachHugeW0",
     "{bin} fit --template {dir}/bounds_huge.json --log {dir}/log.csv --out {dir}/m.json", 1,
     {"bounds_huge.json", "bounds.w0[1]", "<= 100000"}},
    {"FifoWithoutWriter",
     "mkfifo {dir}/f.json && AXISID_INPUT_TIMEOUT=0.3 {bin} simulate --model {dir}/f.json "
     "--input {dir}/log.csv --out {dir}/s.csv",
     1, {"f.json", "no writer"}},
    // 3. memory without bound
    {"DevZeroAsLog", "{bin} simulate --model {dir}/model.json --input /dev/zero --out {dir}/s.csv",
     1, {"/dev/zero", "not a regular file or a pipe"}},
    {"DevZeroAsModel", "{bin} simulate --model /dev/zero --input {dir}/log.csv --out {dir}/s.csv",
     1, {"/dev/zero", "not a regular file or a pipe"}},
    {"DevZeroAsGeometry", "{bin} wrist fk --geometry /dev/zero --joints 0,0,0", 1,
     {"/dev/zero", "not a regular file or a pipe"}},
    {"DevZeroAsScenario",
     "{bin} wrist simulate --scenario /dev/zero --axes {dir}/model.json,{dir}/model.json,{dir}/model.json",
     1, {"/dev/zero", "not a regular file or a pipe"}},
    {"DevZeroAsMeasurements", "{bin} wrist calibrate --measurements /dev/zero", 1,
     {"/dev/zero", "not a regular file or a pipe"}},
    {"SparseHugeLog",
     "truncate -s 300M {dir}/huge.csv && {bin} simulate --model {dir}/model.json --input "
     "{dir}/huge.csv --out {dir}/s.csv",
     1, {"huge.csv", "too large", "256 MiB"}},
    {"SparseHugeModel",
     "truncate -s 17M {dir}/huge.json && {bin} simulate --model {dir}/huge.json --input "
     "{dir}/log.csv --out {dir}/s.csv",
     1, {"huge.json", "too large", "16 MiB"}},
    {"GenerateBeyondTheBudget",
     "{bin} generate --model {dir}/model.json --kind current_steps --rate 100000 --duration 3600 "
     "--out {dir}/g.csv",
     2, {"--duration x --rate", "memory budget"}},
    {"WorkspaceAtTheMinimumStep", "{bin} wrist workspace --step 0.01 --json", 2,
     {"--step", "memory budget"}},
    {"ErrormapTwoBillionSamples", "{bin} wrist errormap --at 0,0,0 --samples 2000000000 --json", 2,
     {"--samples", "memory budget"}},
    // 4. silent wrong values
    {"FourHundredDigitInteger",
     "{bin} simulate --model {dir}/model.json --input {dir}/digits.csv --out {dir}/s.csv", 1,
     {"digits.csv", "line 3, column 'u'", "absurdly large"}},
    {"ClosedLoopAtTheWrongRate",
     "{bin} simulate --model {dir}/model.json --input {dir}/log2ms.csv --closed-loop --out "
     "{dir}/s.csv",
     1, {"log2ms.csv", "differs from the controller's Ts"}},
    {"FixedWithoutValue",
     "{bin} fit --template {dir}/fixed_novalue.json --log {dir}/log.csv --out {dir}/m.json", 1,
     {"fixed_novalue.json", "fixed[0]", "no value"}},
    {"ErrormapInfiniteTolerance", "{bin} wrist errormap --tolerance-mm inf --json", 2,
     {"--tolerance-mm"}},
    {"ValidateTinyCutoff",
     "{bin} validate --model {dir}/model.json --log {dir}/log.csv --velocity-cutoff 1e-300", 2,
     {"cut-off"}},
    {"GenerateInfiniteNoise",
     "{bin} generate --model {dir}/model.json --noise-i inf --out {dir}/g.csv", 2, {"noise"}},
    {"FitOnTwoSamples",
     "{bin} fit --template {dir}/tmpl.json --log {dir}/two.csv --out {dir}/m.json --quiet", 1,
     {"two.csv", "too few samples", "2 sample(s)", "more residuals than unknowns"}},
    {"FitOnAnAllZeroLog",
     "{bin} fit --template {dir}/tmpl.json --log {dir}/zero.csv --out {dir}/m.json --quiet", 1,
     {"zero.csv", "no excitation", "constant"}},
    {"GenerateHugeInitialState",
     "{bin} generate --model {dir}/x0huge.json --duration 0.2 --out {dir}/g.csv", 1,
     {"not written", "readers would refuse it"}},
    // 6. outputs
    {"OutDeviceWithForce",
     "mkfifo {dir}/dev && {bin} simulate --model {dir}/model.json --input {dir}/log.csv --out "
     "{dir}/dev --force; r=$?; test -p {dir}/dev || echo REPLACED >&2; exit $r",
     1, {"dev", "not a regular file"}},
    {"ValidateOutDeviceWithForce",
     "mkfifo {dir}/dev && {bin} validate --model {dir}/model.json --log {dir}/log.csv --out "
     "{dir}/dev --force; r=$?; test -p {dir}/dev || echo REPLACED >&2; exit $r",
     1, {"dev", "not a regular file"}},
    {"CompareOutDeviceWithForce",
     "mkfifo {dir}/dev && cp {dir}/model.json {dir}/model2.json && {bin} compare --model "
     "{dir}/model.json --model {dir}/model2.json --log {dir}/log.csv --out {dir}/dev --force; "
     "r=$?; test -p {dir}/dev || echo REPLACED >&2; exit $r",
     1, {"dev", "not a regular file"}},
    {"JsonToAFullDisk",
     "{bin} wrist fk --joints 10,20,30 --json > /dev/full", 1, {"<stdout>", "cannot write"}},
    // 7. pipes
    // (a pipe that works is in PipeInputIsReadOnce below)
    // 8. messages and exit codes
    {"OneSampleLog",
     "{bin} simulate --model {dir}/model.json --input {dir}/one.csv --out {dir}/s.csv", 1,
     {"one.csv", "single sample"}},
    {"NegativeSeed", "{bin} generate --model {dir}/model.json --seed -1 --out {dir}/g.csv", 2,
     {"--seed", "whole number"}},
    {"FixGivenTwice",
     "{bin} fit --template {dir}/tmpl.json --log {dir}/log.csv --fix K=1 --fix K=2 --out "
     "{dir}/m.json",
     2, {"--fix", "given twice"}},
    {"FixInvalidValueBlamesTheOption",
     "{bin} fit --template {dir}/tmpl.json --log {dir}/log.csv --fix T=-5 --out {dir}/m.json", 2,
     {"--fix T=-5", "'T' must be > 0"}},
    {"TemplateBoundsCrossZero",
     "{bin} fit --template {dir}/bounds_cross.json --log {dir}/log.csv --out {dir}/m.json", 1,
     {"bounds_cross.json", "bounds.K", "includes 0"}},
    {"TemplateBoundsInvalidEnd",
     "{bin} fit --template {dir}/bounds_neg.json --log {dir}/log.csv --out {dir}/m.json", 1,
     {"bounds_neg.json", "bounds.xi[0]", "'xi' must be > 0"}},
    {"CorruptV73FileIsOneLine",
     "{bin} simulate --model {dir}/model.json --input {dir}/corrupt73.mat --out {dir}/s.csv", 1,
     {"corrupt73.mat"}},
};
// clang-format on

class ReliabilityCli : public ::testing::TestWithParam<CliCase> {
 protected:
  void SetUp() override {
    dir_ = at::temp_dir(std::string("rel-") + GetParam().name);
    at::write_text(dir_ / "model.json", kModel);
    at::write_text(dir_ / "log.csv", log_csv(200));
    at::write_text(dir_ / "log2ms.csv", log_csv(200, 0.002));
    at::write_text(dir_ / "one.csv", "# sample_time: 0.001\nt,u,w_ref\n0,1,1\n");
    at::write_text(dir_ / "two.csv",
                   "# sample_time: 0.001\nt,u,w_ref,w,q\n0,300,2,0,0\n"
                   "0.001,-300,-2,0.01,0\n");
    {
      std::string zero = "# sample_time: 0.001\nt,u,w_ref,w,q\n";
      for (int k = 0; k < 500; ++k) zero += std::to_string(k * 0.001) + ",0,0,0,0\n";
      at::write_text(dir_ / "zero.csv", zero);
    }
    at::write_text(dir_ / "tmpl.json",
                   at::read_text(at::source_dir() / "datasets/templates/theta4.json"));
    at::write_text(dir_ / "w0huge.json", replace_all(kModel, "730.97", "1e12"));
    std::string tmpl = at::read_text(at::source_dir() / "datasets/templates/theta4.json");
    auto with = [&](const std::string& extra) {
      return replace_all(tmpl, "\"parameters\": {}", "\"parameters\": {}, " + extra);
    };
    at::write_text(dir_ / "bounds_huge.json", with("\"bounds\": {\"w0\": [100, 1e12]}"));
    at::write_text(dir_ / "bounds_cross.json", with("\"bounds\": {\"K\": [-1, 1]}"));
    at::write_text(dir_ / "bounds_neg.json", with("\"bounds\": {\"xi\": [-1, 1]}"));
    at::write_text(dir_ / "fixed_novalue.json", with("\"fixed\": [\"K\"]"));
    at::write_text(
        dir_ / "x0huge.json",
        replace_all(kModel, "\"units\"", "\"initial_state\": {\"q\": 1e300}, \"units\""));
    std::string digits = "# sample_time: 0.001\nt,u,w_ref\n0," + std::string(400, '9') + ",0\n";
    digits += "0.001,1,0\n";
    // line 3 is the first data row
    at::write_text(dir_ / "digits.csv", digits);
    at::write_text(dir_ / "meas_huge.csv",
                   "t4_deg,t5_deg,t6_deg,tip_x,tip_y,tip_z,axis_x,axis_y,axis_z\n"
                   "0,0,0,1e308,0,0,0,0,1\n0,0,0,1,0,0,0,0,1\n0,0,0,1,0,0,0,0,1\n");
    // A MATLAB 7.3 header (version 0x0200) over bytes that are not HDF5.
    std::string mat(128, ' ');
    mat.replace(0, 40, "MATLAB 7.3 MAT-file, corrupt for a test.");
    mat[124] = 0;
    mat[125] = 2;
    mat[126] = 'I';
    mat[127] = 'M';
    mat += std::string(2048, '\x5a');
    at::write_text(dir_ / "corrupt73.mat", mat);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_P(ReliabilityCli, RefusedCleanly) {
  const CliCase& c = GetParam();
  const auto r = sh(c.command, dir_);
  EXPECT_EQ(r.exit_code, c.exit_code) << r.err;
  EXPECT_EQ(r.err.find("REPLACED"), std::string::npos) << "the device node was replaced";
  // One line (a usage error may add the "Run with --help" line), as every refusal starts.
  EXPECT_EQ(r.err.rfind("axisid: ", 0), 0u) << r.err;
  const auto lines = std::count(r.err.begin(), r.err.end(), '\n');
  EXPECT_TRUE(lines == 1 || (c.exit_code == 2 && lines == 2 &&
                             r.err.find("\nRun with --help") != std::string::npos))
      << r.err;
  EXPECT_LT(r.err.size(), 1000u) << r.err.substr(0, 300);
  for (const char* s : c.in_stderr)
    EXPECT_NE(r.err.find(s), std::string::npos) << s << "\n" << r.err;
  // No output, no temporary left by a refused run.
  for (const auto& name : listing(dir_)) {
    EXPECT_NE(name.rfind(".", 0), 0u) << "temporary left behind: " << name;
    EXPECT_TRUE(name != "s.csv" && name != "m.json" && name != "g.csv") << name << " written";
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, ReliabilityCli, ::testing::ValuesIn(kCases),
                         [](const auto& info) { return std::string(info.param.name); });

class ReliabilityCliRun : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = at::temp_dir(std::string("relrun-") +
                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    at::write_text(dir_ / "model.json", kModel);
    at::write_text(dir_ / "log.csv", log_csv(200));
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ReliabilityCliRun, PipeInputIsReadOnce) {
  // <(cat log.csv) was refused with "duplicate column '0'": the .mat sniff ate the stream's start.
  const auto r =
      sh("{bin} simulate --model {dir}/model.json --input <(cat {dir}/log.csv) "
         "--out {dir}/s.csv --json",
         dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"samples\": 200"), std::string::npos) << r.out;
  // and the same through stdin
  const auto r2 =
      sh("cat {dir}/log.csv | {bin} simulate --model {dir}/model.json --input "
         "/dev/stdin --out {dir}/s2.csv",
         dir_);
  EXPECT_EQ(r2.exit_code, 0) << r2.err;
  // The same outputs but for the "# input:" line, which names each run's input path.
  const auto without_input = [](std::string text) {
    const auto b = text.find("# input: ");
    if (b != std::string::npos) text.erase(b, text.find('\n', b) + 1 - b);
    return text;
  };
  const std::string s1 = at::read_text(dir_ / "s.csv"), s2 = at::read_text(dir_ / "s2.csv");
  EXPECT_NE(s1.find("# input: /dev/fd/"), std::string::npos);
  EXPECT_NE(s2.find("# input: /dev/stdin"), std::string::npos);
  EXPECT_EQ(without_input(s1), without_input(s2));
}

TEST_F(ReliabilityCliRun, FitProvenanceHashesTheBytesParsed) {
  // A template read from a pipe got the hash of empty input (the file was read a second time).
  const auto r = sh("{bin} fit --template <(cat " + at::source_dir().string() +
                        "/datasets/templates/theta4.json) --log " + at::source_dir().string() +
                        "/datasets/theta4/estimation_velocity.csv --out {dir}/m.json "
                        "--quiet --no-stages --max-iterations 3 --global-search never",
                    dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string model = at::read_text(dir_ / "m.json");
  const std::string empty_hash = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855";
  EXPECT_EQ(model.find(empty_hash), std::string::npos) << "hash of empty input recorded";
  const auto h =
      sh("sha256sum " + at::source_dir().string() + "/datasets/templates/theta4.json", dir_);
  EXPECT_NE(model.find(h.out.substr(0, 64)), std::string::npos) << model;
}

TEST_F(ReliabilityCliRun, FitWritesModelAndReportTogetherOrNeither) {
  // No gnuplot on PATH: the report fails; the model must not be left behind alone.
  const auto r =
      sh("mkdir -p {dir}/bin && "
         "PATH={dir}/bin {bin} fit --template " +
             at::source_dir().string() + "/datasets/templates/theta4.json --log " +
             at::source_dir().string() +
             "/datasets/theta4/estimation_velocity.csv --out {dir}/m.json "
             "--report {dir}/rep --quiet --no-stages --max-iterations 3 "
             "--global-search never",
         dir_);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("gnuplot"), std::string::npos) << r.err;
  EXPECT_EQ(listing(dir_), (std::set<std::string>{"bin", "log.csv", "model.json"}));
}

TEST_F(ReliabilityCliRun, ErrormapWritesFigureAndOutTogetherOrNeither) {
  const auto r =
      sh("mkdir -p {dir}/bin && PATH={dir}/bin {bin} wrist errormap --step 10 "
         "--figure {dir}/map.png --out {dir}/map.csv",
         dir_);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(listing(dir_), (std::set<std::string>{"bin", "log.csv", "model.json"}));
}

TEST_F(ReliabilityCliRun, ValidateAndCompareWriteReportAndOutTogetherOrNeither) {
  // No gnuplot on PATH: the report fails; the per-sample --out must not be left behind alone.
  const auto v =
      sh("mkdir -p {dir}/bin && PATH={dir}/bin {bin} validate --model {dir}/model.json "
         "--log {dir}/log.csv --out {dir}/v.csv --report {dir}/rep",
         dir_);
  EXPECT_EQ(v.exit_code, 1) << v.err;
  EXPECT_NE(v.err.find("gnuplot"), std::string::npos) << v.err;
  EXPECT_EQ(listing(dir_), (std::set<std::string>{"bin", "log.csv", "model.json"}));
  at::write_text(dir_ / "model2.json", kModel);
  const auto c =
      sh("PATH={dir}/bin {bin} compare --model {dir}/model.json --model "
         "{dir}/model2.json --log {dir}/log.csv --out {dir}/c.csv --report {dir}/rep",
         dir_);
  EXPECT_EQ(c.exit_code, 1) << c.err;
  EXPECT_NE(c.err.find("gnuplot"), std::string::npos) << c.err;
  EXPECT_EQ(listing(dir_), (std::set<std::string>{"bin", "log.csv", "model.json", "model2.json"}));
  // Without the report the same run writes --out, and leaves no temporary.
  const auto ok =
      sh("{bin} validate --model {dir}/model.json --log {dir}/log.csv --out "
         "{dir}/v.csv",
         dir_);
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_TRUE(fs::is_regular_file(dir_ / "v.csv"));
  for (const auto& name : listing(dir_)) EXPECT_NE(name.rfind(".", 0), 0u) << name;
}

TEST_F(ReliabilityCliRun, SignalDuringAReportLeavesNothingBehind) {
  // gnuplot replaced by a script that waits, so that the signal surely falls inside the report.
  fs::create_directories(dir_ / "bin");
  fs::create_directories(dir_ / "tmp");
  at::write_text(dir_ / "bin" / "gnuplot", "#!/bin/sh\nexec sleep 30\n");
  fs::permissions(dir_ / "bin" / "gnuplot", fs::perms::owner_all);
  for (const char* sig : {"INT", "TERM"}) {
    // set -m: the background job keeps SIGINT (a non-interactive shell ignores it otherwise).
    const auto r =
        sh(std::string("set -m; export TMPDIR={dir}/tmp PATH={dir}/bin:$PATH; ") +
               "{bin} simulate --model {dir}/model.json --input {dir}/log.csv --out "
               "{dir}/s.csv >/dev/null && "
               "{ {bin} validate --model {dir}/model.json --log {dir}/log.csv "
               "--report {dir}/rep & pid=$!; "
               "for i in $(seq 200); do test -n \"$(find {dir} -name '.axisid-plot-*')\" "
               "&& break; sleep 0.05; done; kill -" +
               sig +
               " $pid; wait $pid; "
               "echo \"rc=$?\"; kill -KILL -- -$pid 2>/dev/null; true; }",
           dir_);
    EXPECT_NE(r.out.find(std::string("rc=") + (sig[0] == 'I' ? "130" : "143")), std::string::npos)
        << sig << ": " << r.out << r.err;
    EXPECT_EQ(listing(dir_),
              (std::set<std::string>{"bin", "log.csv", "model.json", "s.csv", "tmp"}))
        << sig;
    EXPECT_TRUE(fs::is_empty(dir_ / "tmp")) << sig << ": TMPDIR not clean";
    fs::remove(dir_ / "s.csv");
  }
}

TEST_F(ReliabilityCliRun, LongLegalOutputName) {
  const std::string name = std::string(250, 'x') + ".csv";  // 254 bytes
  const auto r =
      sh("{bin} simulate --model {dir}/model.json --input {dir}/log.csv --out {dir}/" + name, dir_);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir_ / name));
}

TEST_F(ReliabilityCliRun, HugeColumnNameGivesAShortMessage) {
  at::write_text(dir_ / "wide.csv", "t,u," + std::string(1 << 20, 'a') + " b\n0,1,2\n0.001,1,2\n");
  const auto r =
      sh("{bin} simulate --model {dir}/model.json --input {dir}/wide.csv --out "
         "{dir}/s.csv",
         dir_);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_LT(r.err.size(), 1000u);
  EXPECT_NE(r.err.find("invalid column name"), std::string::npos) << r.err.substr(0, 300);
}

}  // namespace
