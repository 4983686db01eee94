// Tests of libident/src/log_io.cpp, log_csv.cpp, log_mat.cpp: CSV and .mat logs, the column map,
// round trips, and the table of bad inputs (tests/ident/bad_inputs/).
#include "axisid/ident/log_io.hpp"

#include <gtest/gtest.h>
#include <matio.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include "axisid/axis/errors.hpp"
#include "test_support.hpp"

namespace {

using axisid::InputError;
using namespace axisid::ident;
namespace at = axisid::testing;

std::filesystem::path bad_inputs_dir() {
  return at::source_dir() / "tests" / "ident" / "bad_inputs";
}

/// The message of the InputError thrown by `f`, or a failure.
template <typename F>
std::string input_error_of(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got another exception: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected InputError, nothing was thrown";
  return {};
}

/// True when `msg` names line `line` exactly (not line 12 for line 1).
bool names_line(const std::string& msg, int line) {
  const std::string key = "line " + std::to_string(line);
  for (auto p = msg.find(key); p != std::string::npos; p = msg.find(key, p + 1)) {
    const auto after = p + key.size();
    if (after == msg.size() || !std::isdigit(static_cast<unsigned char>(msg[after]))) return true;
  }
  return false;
}

Experiment small_experiment() {
  Eigen::VectorXd t(4);
  t << 0.0, 0.001, 0.002, 0.003;
  Experiment e("small", "<memory>", t, 0.001);
  Eigen::VectorXd u(4), w(4);
  u << 1.0 / 3.0, -2.5e-300, 1e11, 0.1;
  w << std::nextafter(1.0, 2.0), -0.0, 123456789.123456789, -7.0;
  e.add_channel({"u", "V", u});
  e.add_channel({"w", "m/s", w});
  e.set_metadata("kp", "160.18000000000001");
  e.set_metadata("controller", "cascade_p_pd with a: colon");
  return e;
}

void expect_same(const Experiment& a, const Experiment& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.Ts(), b.Ts());
  for (Eigen::Index k = 0; k < a.size(); ++k) ASSERT_EQ(a.t()[k], b.t()[k]) << k;
  ASSERT_EQ(a.channel_names(), b.channel_names());
  for (const auto& c : a.channels()) {
    EXPECT_EQ(c.unit, b.unit(c.name)) << c.name;
    const auto& v = b.channel(c.name);
    for (Eigen::Index k = 0; k < a.size(); ++k) {
      ASSERT_EQ(std::signbit(c.values[k]), std::signbit(v[k])) << c.name << " " << k;
      ASSERT_EQ(c.values[k], v[k]) << c.name << " " << k;
    }
  }
  EXPECT_EQ(a.metadata(), b.metadata());
}

TEST(ParseColumnMap, AcceptsSeparateAndCommaJoinedItems) {
  const auto m = parse_column_map({"u=vir,q = qm", "q_ref=qg"});
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0], (ColumnMapping{"u", "vir"}));
  EXPECT_EQ(m[1], (ColumnMapping{"q", "qm"}));
  EXPECT_EQ(m[2], (ColumnMapping{"q_ref", "qg"}));
  EXPECT_TRUE(parse_column_map({}).empty());
}

TEST(ParseColumnMap, RefusesMalformedItems) {
  for (const std::string bad :
       {"u", "=vir", "u=", "u=vir=x", "u=vir,u=qm", "u=vir,i=vir", "u v=vir", "u=vir,"}) {
    EXPECT_THROW(parse_column_map({bad}), std::invalid_argument) << bad;
  }
}

TEST(ReadLogCsv, ReadsUnitsMetadataAndSampleTime) {
  const auto e = parse_log_csv(
      "# units: t s, u mA, w rad/s\n# sample_time: 0.001\n# controller: velocity_pi\n"
      "t,u,w,q\n0,1,2,3\n0.001,4,5,6\n0.002,7,8,9\n",
      "x.csv");
  EXPECT_EQ(e.size(), 3);
  EXPECT_EQ(e.Ts(), 0.001);
  EXPECT_EQ(e.unit("u"), "mA");
  EXPECT_EQ(e.unit("w"), "rad/s");
  EXPECT_EQ(e.unit("q"), "");
  EXPECT_EQ(e.channel("w")[2], 8.0);
  ASSERT_NE(e.find_metadata("controller"), nullptr);
  EXPECT_EQ(*e.find_metadata("controller"), "velocity_pi");
  EXPECT_EQ(e.find_metadata("units"), nullptr);
  EXPECT_EQ(e.source(), "x.csv");
}

TEST(ReadLogCsv, DerivesTheSampleTimeFromTheTimeVector) {
  const auto e = parse_log_csv("t,u\n0,1\n0.002,1\n0.004,1\n0.006,1\n", "x.csv");
  EXPECT_NEAR(e.Ts(), 0.002, 1e-15);
}

TEST(ReadLogCsv, JitterToleranceIsRelativeToTheSampleTime) {
  // Intervals 1 ms +- 0.05 %: accepted at the default 0.1 %, refused at 0.01 %.
  const std::string text = "# sample_time: 0.001\nt,u\n0,1\n0.0010005,1\n0.002,1\n0.003,1\n";
  EXPECT_NO_THROW(parse_log_csv(text, "j.csv"));
  LogReadOptions strict;
  strict.max_relative_jitter = 1e-4;
  const auto msg = input_error_of([&] { parse_log_csv(text, "j.csv", strict); });
  EXPECT_NE(msg.find("irregular sampling"), std::string::npos) << msg;
  EXPECT_TRUE(names_line(msg, 4)) << msg;
  LogReadOptions irregular = strict;
  irregular.allow_irregular_sampling = true;
  EXPECT_NO_THROW(parse_log_csv(text, "j.csv", irregular));
  // Time must increase even when irregular sampling is allowed.
  EXPECT_THROW(parse_log_csv("t,u\n0,1\n0.001,1\n0.001,1\n", "d.csv", irregular), InputError);
}

TEST(ReadLogCsv, RefusesInvalidOptions) {
  LogReadOptions o;
  o.max_relative_jitter = 0.0;
  EXPECT_THROW(parse_log_csv("t,u\n0,1\n1,1\n", "x.csv", o), std::invalid_argument);
}

TEST(ReadLogCsv, RoundTripsExactlyThroughFormat) {
  const auto e = small_experiment();
  const std::string text = format_log_csv(e);
  const auto back = parse_log_csv(text, "rt.csv");
  expect_same(e, back);
  EXPECT_EQ(format_log_csv(back), text);
}

TEST(ReadLogCsv, WritesAtomicallyAndKeepsAnExistingFile) {
  const auto dir = at::temp_dir("log-write");
  const auto e = small_experiment();
  write_log_csv(dir / "a.csv", e, false);
  EXPECT_THROW(write_log_csv(dir / "a.csv", e, false), InputError);
  EXPECT_NO_THROW(write_log_csv(dir / "a.csv", e, true));
  const auto back = read_log(dir / "a.csv");
  EXPECT_EQ(back.name(), "a");
  expect_same(e, back);
  std::filesystem::remove_all(dir);
}

TEST(ReadLogMat, RoundTripsThroughMatio) {
  const auto dir = at::temp_dir("log-mat");
  const auto e = small_experiment();
  write_log_mat(dir / "a.mat", e, false);
  EXPECT_THROW(write_log_mat(dir / "a.mat", e, false), InputError);
  const auto back = read_log(dir / "a.mat");
  expect_same(e, back);
  // The same file under a .csv name is recognised by its MATLAB header.
  std::filesystem::copy_file(dir / "a.mat", dir / "renamed.csv");
  expect_same(e, read_log(dir / "renamed.csv"));
  std::filesystem::remove_all(dir);
}

TEST(ReadLogMat, RefusesBadValuesWithVariableAndElement) {
  const auto dir = at::temp_dir("log-mat-bad");
  auto e = small_experiment();
  Eigen::VectorXd w = e.channel("w");
  w[2] = std::nan("");
  e.set_channel({"w", "m/s", w});
  write_log_mat(dir / "nan.mat", e, false);
  auto msg = input_error_of([&] { read_log(dir / "nan.mat"); });
  EXPECT_NE(msg.find("nan.mat"), std::string::npos) << msg;
  EXPECT_NE(msg.find("variable 'w', element 3"), std::string::npos) << msg;
  EXPECT_NE(msg.find("NaN"), std::string::npos) << msg;

  // Missing mapped variable, missing time.
  write_log_mat(dir / "ok.mat", small_experiment(), false);
  LogReadOptions o;
  o.column_map = parse_column_map({"q=qm"});
  msg = input_error_of([&] { read_log(dir / "ok.mat", o); });
  EXPECT_NE(msg.find("variable 'qm'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not found"), std::string::npos) << msg;
  o.column_map = parse_column_map({"time=t"});
  msg = input_error_of([&] { read_log(dir / "ok.mat", o); });
  EXPECT_NE(msg.find("missing time column"), std::string::npos) << msg;

  // Truncated file and garbage after a MATLAB header: refused, never a crash.
  const std::string bytes = at::read_text(dir / "ok.mat");
  at::write_text(dir / "truncated.mat", bytes.substr(0, bytes.size() - 40));
  EXPECT_THROW(read_log(dir / "truncated.mat"), InputError);
  std::string garbage = bytes.substr(0, 128);
  for (int i = 0; i < 512; ++i) garbage.push_back(static_cast<char>((i * 73 + 11) & 0xFF));
  at::write_text(dir / "garbage.mat", garbage);
  EXPECT_THROW(read_log(dir / "garbage.mat"), InputError);
  at::write_text(dir / "empty.mat", "");
  msg = input_error_of([&] { read_log(dir / "empty.mat"); });
  EXPECT_NE(msg.find("empty"), std::string::npos) << msg;
  at::write_text(dir / "text.mat", "t,u\n0,1\n");
  EXPECT_THROW(read_log(dir / "text.mat"), InputError);
  EXPECT_THROW(read_log(dir / "missing.mat"), InputError);
  std::filesystem::remove_all(dir);
}

// ---- .mat refusals: the fuzz corpus of the .mat reader (tests/fuzz/corpus/log_mat/) ---------
// Each regression_* / regress_* file made libmatio allocate gigabytes, read past a buffer, or
// accept garbage before the layout check of log_mat.cpp (mat5_layout.hpp) covered it; bad_*
// files are refusals. ok_* files must load.

std::filesystem::path mat_corpus_dir() {
  return at::source_dir() / "tests" / "fuzz" / "corpus" / "log_mat";
}

struct MatBadCase {
  const char* file;
  const char* where;    ///< expected location ("variable 'x'"), or "" when none is known
  const char* keyword;  ///< expected words of the problem
};

const MatBadCase kMatBadCases[] = {
    // Fuzz findings and what reading libmatio's source found.
    {"regression_function_handle_alloc_40gb.mat", "variable 'vir'",
     "unsupported type (function handle): a log holds"},
    {"regression_big_endian_function_handle.mat", "variable 'vir'",
     "unsupported type (function handle)"},
    {"regression_compressed_cell_60000_elements.mat", "variable 'c'",
     "unsupported type (cell array)"},
    {"regression_cell_dims_huge.mat", "variable 'c'", "unsupported type (cell array)"},
    {"regression_struct_fieldnames_huge.mat", "variable 's'", "unsupported type (struct)"},
    {"regression_data_element_not_numeric.mat", "variable 'u'",
     "numeric data stored as element type 14"},
    {"regression_char_data_shorter.mat", "variable 'note'",
     "declares 40 values, but its data element at byte 352 holds 3"},
    {"regression_big_endian_not_a_variable.mat", "",
     "element at byte 216 is not a variable (type 2"},
    {"regression_compressed_huge_header.mat", "",
     "compressed element at byte 128 is not a valid zlib stream"},
    {"regression_flags_garbage.mat", "",
     "matrix at byte 128: array flags must be 8 bytes of miUINT32"},
    {"regression_mat4_header_huge.mat", "", "not a MATLAB level-5 or 7.3 .mat file"},
    {"regress_dims_tag_5gb.mat", "",
     "element at byte 152 declares 2768240648 bytes, but only 280 remain"},
    // Its name ends in a control byte: quoted escaped, so the message stays printable.
    {"regress_char_shorter_than_dims.mat", "variable 'controlle\\x01'",
     "unknown element type 29185"},
    // Refusals.
    {"bad_big_endian_dims_huge.mat", "variable 'u'",
     "declares 4294967296 values, but its data element"},
    {"bad_big_endian_zlib_nested.mat", "", "compressed element at byte 216 does not hold a matrix"},
    {"bad_zlib_truncated.mat", "",
     "compressed element at byte 216 ends before its zlib stream does"},
    {"bad_name_not_int8.mat", "", "matrix at byte 216: the variable name must be miINT8 text"},
    {"bad_name_empty.mat", "variable 2", "variable without a name"},
    {"bad_negative_dimension.mat", "", "matrix at byte 216: negative dimension -1"},
    {"bad_duplicate_name.mat", "variable 'kp'", "appears twice in the file"},
    {"bad_complex.mat", "variable 'u'", "complex values are not supported"},
    {"bad_matrix.mat", "variable 'u'", "is a 32x2 matrix"},
    {"bad_nan_and_decreasing_time.mat", "variable 'u', element 8", "NaN"},
    {"bad_struct_and_cell.mat", "variable 's'", "unsupported type (struct)"},
};

class MatBadInput : public ::testing::TestWithParam<MatBadCase> {};

TEST_P(MatBadInput, IsRefusedNamingFileVariableAndProblem) {
  const MatBadCase& c = GetParam();
  const auto path = mat_corpus_dir() / c.file;
  ASSERT_TRUE(std::filesystem::exists(path)) << path;
  const std::string msg = input_error_of([&] { read_log(path); });
  EXPECT_NE(msg.find(c.file), std::string::npos) << msg;
  EXPECT_NE(msg.find(c.where), std::string::npos) << "expected " << c.where << ": " << msg;
  EXPECT_NE(msg.find(c.keyword), std::string::npos) << "expected " << c.keyword << ": " << msg;
}

std::string mat_case_name(const ::testing::TestParamInfo<MatBadCase>& info) {
  std::string n = info.param.file;
  return n.substr(0, n.find('.'));
}

INSTANTIATE_TEST_SUITE_P(Corpus, MatBadInput, ::testing::ValuesIn(kMatBadCases), mat_case_name);

TEST(MatBadInputTable, ListsEveryRefusalOfTheCorpusAndTheOthersLoad) {
  std::set<std::string> listed;
  for (const auto& c : kMatBadCases) listed.insert(c.file);
  int ok = 0;
  for (const auto& entry : std::filesystem::directory_iterator(mat_corpus_dir())) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("ok_", 0) == 0) {
      EXPECT_NO_THROW(read_log(entry.path())) << name;
      ++ok;
    } else {
      EXPECT_TRUE(listed.count(name)) << name << " is in the .mat corpus but not in kMatBadCases";
    }
  }
  EXPECT_GE(ok, 6);
}

// libmatio's log function is the host's: libident replaces it only when asked
// (set_matio_messages_quiet), at its next use of libmatio. Mat_Warning probes which function
// is installed.
int g_host_messages = 0;

TEST(ReadLogMat, LeavesLibmatiosLogFunctionToTheHostUnlessAsked) {
  Mat_LogInitFunc("host", [](int, char*) { ++g_host_messages; });
  const auto ok = mat_corpus_dir() / "ok_doubles.mat";
  (void)read_log(ok);
  Mat_Warning("probe");
  EXPECT_EQ(g_host_messages, 1) << "reading a .mat replaced the host's log function";
  set_matio_messages_quiet(true);
  EXPECT_EQ((Mat_Warning("probe"), g_host_messages), 2) << "replaced before libmatio's next use";
  (void)read_log(ok);
  ::testing::internal::CaptureStderr();
  Mat_Warning("probe");
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(g_host_messages, 2) << "the quiet function is not installed";
  // false: libmatio's default printer (stderr) comes back at the next use.
  set_matio_messages_quiet(false);
  (void)read_log(ok);
  ::testing::internal::CaptureStderr();
  Mat_Warning("probe");
  EXPECT_NE(::testing::internal::GetCapturedStderr().find("probe"), std::string::npos);
  EXPECT_EQ(g_host_messages, 2);
}

TEST(ReadLogMat, ReadsBothByteOrdersAndTheStorageTypesOfOtherWriters) {
  // Hand-made level-5 files, one little-endian ("IM") and one big-endian ("MI"): doubles stored
  // as uint8 (as MATLAB does), a logical, a scalar in a small data element, UTF-16 units, a
  // compressed variable.
  for (const char* file : {"ok_odd_types.mat", "ok_big_endian_odd_types.mat"}) {
    const auto e = read_log(mat_corpus_dir() / file);
    ASSERT_EQ(e.size(), 4) << file;
    EXPECT_EQ(e.channel_names(), (std::vector<std::string>{"u", "q", "flag", "w"})) << file;
    EXPECT_EQ(e.unit("u"), "V") << file;
    EXPECT_EQ(e.channel("q")[3], 4.0) << file;
    EXPECT_EQ(e.channel("flag")[1], 1.0) << file;
    EXPECT_EQ(e.channel("w")[0], 5.0) << file;
    ASSERT_NE(e.find_metadata("kp"), nullptr) << file;
    EXPECT_EQ(*e.find_metadata("kp"), "7") << file;
  }
}

/// A MAT header, then `t` (4 doubles), in little-endian order.
std::string mat_header_and_t() {
  std::string b(116, ' ');
  b.replace(0, 27, "MATLAB 5.0 MAT-file, axisid");
  b += std::string(8, ' ');
  b += std::string("\x00\x01IM", 4);
  auto u32 = [&](std::uint32_t v) { b.append(reinterpret_cast<const char*>(&v), 4); };
  u32(14), u32(80);                                     // miMATRIX, 80 bytes
  u32(6), u32(8), u32(6), u32(0);                       // flags: double
  u32(5), u32(8), u32(4), u32(1);                       // dims 4 x 1
  u32((1u << 16) | 1), b += std::string("t\0\0\0", 4);  // name "t" in a small element
  u32(9), u32(32);                                      // 4 doubles
  for (double x : {0.0, 1e-3, 2e-3, 3e-3}) b.append(reinterpret_cast<const char*>(&x), 8);
  return b;
}

TEST(ReadLogMat, RefusesACompressedVariableThatInflatesBeyondTheLimit) {
  // A 7 MB deflate stream (fixed Huffman codes, written here bit by bit) of a matrix declaring
  // 2^27 + 64 doubles, all zero: more than the 1 GiB all compressed variables of a file may
  // inflate to. Refused once the limit is reached, without keeping the inflated bytes.
  struct Bits {
    std::string out;
    std::uint32_t acc = 0;
    int n = 0;
    void put(std::uint32_t v, int bits) {  // deflate packs values from the low bit
      acc |= v << n;
      for (n += bits; n >= 8; n -= 8, acc >>= 8) out.push_back(static_cast<char>(acc & 0xFF));
    }
    void code(std::uint32_t c, int len) {  // Huffman codes from their high bit
      for (int i = len - 1; i >= 0; --i) put((c >> i) & 1, 1);
    }
    void literal(unsigned char x) { x < 144 ? code(0x30 + x, 8) : code(0x190 + (x - 144), 9); }
  } z;
  const std::uint32_t n = (1u << 27) + 64;
  std::string matrix;
  auto u32 = [&](std::uint32_t v) { matrix.append(reinterpret_cast<const char*>(&v), 4); };
  u32(14), u32(48 + 8 * n);
  u32(6), u32(8), u32(6), u32(0), u32(5), u32(8), u32(n), u32(1);
  u32((3u << 16) | 1), matrix += std::string("big\0", 4);
  u32(9), u32(8 * n);
  z.out = "\x78\x01";
  z.put(1, 1), z.put(1, 2);  // final block, fixed Huffman codes
  for (unsigned char c : matrix) z.literal(c);
  z.literal(0);
  for (std::uint64_t done = 1; done < std::uint64_t{8} * n; done += 258) {
    z.code(0xC5, 8), z.code(0, 5);  // length 258 (code 285), distance 1
  }
  z.code(0, 7), z.put(0, 8);  // end of block (the stream's checksum is never reached)
  std::string file = mat_header_and_t();
  const std::uint32_t tag[2] = {15, static_cast<std::uint32_t>(z.out.size())};
  file.append(reinterpret_cast<const char*>(tag), 8);
  file += z.out;
  const auto dir = at::temp_dir("log-mat-inflate");
  at::write_text(dir / "bomb.mat", file);
  const auto msg = input_error_of([&] { read_log(dir / "bomb.mat"); });
  EXPECT_NE(msg.find("bomb.mat: variable 'big': compressed element at byte 216 inflates beyond the "
                     "1073741824 bytes allowed"),
            std::string::npos)
      << msg;
  std::filesystem::remove_all(dir);
}

// A compressed variable 'u' (4 doubles) after mat_header_and_t()'s 't', its zlib stream made from
// `inflated` (the matrix, with whatever the test puts after it or leaves out).
std::string mat_with_compressed_u(const std::string& inflated) {
  uLongf n = compressBound(static_cast<uLong>(inflated.size()));
  std::string z(n, '\0');
  EXPECT_EQ(compress2(reinterpret_cast<Bytef*>(z.data()), &n,
                      reinterpret_cast<const Bytef*>(inflated.data()),
                      static_cast<uLong>(inflated.size()), 6),
            Z_OK);
  z.resize(n);
  std::string file = mat_header_and_t();
  const std::uint32_t tag[2] = {15, static_cast<std::uint32_t>(z.size())};
  file.append(reinterpret_cast<const char*>(tag), 8);
  return file + z;
}
std::string u_matrix() {
  std::string m;
  auto u32 = [&](std::uint32_t v) { m.append(reinterpret_cast<const char*>(&v), 4); };
  u32(14), u32(80);
  u32(6), u32(8), u32(6), u32(0);
  u32(5), u32(8), u32(4), u32(1);
  u32((1u << 16) | 1), m += std::string("u\0\0\0", 4);
  u32(9), u32(32);
  for (double x : {0.5, -1.25, 2.0, 4.0}) m.append(reinterpret_cast<const char*>(&x), 8);
  return m;
}

TEST(ReadLogMat, ACompressedVariableReadsTheSameWhetherItsStreamEndsWithItsMatrixOrNot) {
  // The matrix alone (inflated in one piece by libdeflate), and the matrix with bytes after it
  // in the same stream (which libdeflate is not given room for: the streaming check reads it).
  const auto dir = at::temp_dir("log-mat-whole");
  for (const auto& [name, inflated] : {std::pair{"exact.mat", u_matrix()},
                                       std::pair{"trailing.mat", u_matrix() + "\x01pad5678"}}) {
    at::write_text(dir / name, mat_with_compressed_u(inflated));
    const auto e = read_log(dir / name);
    ASSERT_TRUE(e.has("u")) << name;
    EXPECT_EQ(e.channel("u"), (Eigen::Vector4d() << 0.5, -1.25, 2.0, 4.0).finished()) << name;
  }
  std::filesystem::remove_all(dir);
}

TEST(ReadLogMat, ACompressedVariableWhoseStreamEndsInsideItsMatrixIsRefused) {
  // The stream is whole (its checksum is right) but holds only part of the matrix its first tag
  // declares: refused as the streaming check words it, whichever inflater tried first.
  const auto dir = at::temp_dir("log-mat-short");
  at::write_text(dir / "short.mat", mat_with_compressed_u(u_matrix().substr(0, 64)));
  const auto msg = input_error_of([&] { read_log(dir / "short.mat"); });
  EXPECT_NE(msg.find("short.mat: "), std::string::npos) << msg;
  EXPECT_NE(msg.find("(inside the compressed element at byte 216)"), std::string::npos) << msg;
  std::filesystem::remove_all(dir);
}

// ---- EMPS, real data (../shared) ----------------------------------------------------------

LogReadOptions emps_map() {
  LogReadOptions o;
  o.column_map = parse_column_map({"u=vir,q=qm,q_ref=qg"});
  return o;
}

TEST(ReadLogEmps, MatFileLoadsWithCanonicalNames) {
  AXISID_SHARED_FILE_OR_SKIP(path, "datasets/emps/DATA_EMPS.mat");
  const auto e = read_log(path, emps_map());
  EXPECT_EQ(e.name(), "DATA_EMPS");
  EXPECT_EQ(e.size(), 24841);
  EXPECT_NEAR(e.Ts(), 1e-3, 1e-7);
  for (const char* c : {"u", "q", "q_ref"}) EXPECT_TRUE(e.has(c)) << c;
  EXPECT_FALSE(e.has("vir"));
  ASSERT_NE(e.find_metadata("kp"), nullptr);
  EXPECT_NEAR(std::stod(*e.find_metadata("kp")), 160.18, 1e-9);
  EXPECT_NEAR(std::stod(*e.find_metadata("kv")), 243.45, 1e-9);
  EXPECT_NEAR(std::stod(*e.find_metadata("gtau")), 35.15, 1e-2);
  // Controller output within its saturation, position within the axis' travel.
  EXPECT_LE(e.channel("u").cwiseAbs().maxCoeff(), 10.0 + 1e-9);
  EXPECT_LT(e.channel("q").cwiseAbs().maxCoeff(), 0.5);
}

TEST(ReadLogEmps, CsvExportEqualsTheMatFileBitForBit) {
  AXISID_SHARED_FILE_OR_SKIP(mat, "datasets/emps/DATA_EMPS_PULSES.mat");
  AXISID_SHARED_FILE_OR_SKIP(csv, "datasets/emps/emps_validation_pulses.csv");
  const auto a = read_log(mat, emps_map());
  const auto b = read_log(csv, emps_map());
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.Ts(), b.Ts());
  EXPECT_TRUE((a.t().array() == b.t().array()).all());
  for (const char* c : {"u", "q", "q_ref", "pulses_N"}) {
    EXPECT_TRUE((a.channel(c).array() == b.channel(c).array()).all()) << c;
  }
  EXPECT_EQ(b.unit("u"), "V");
  EXPECT_EQ(b.unit("q"), "m");
  EXPECT_EQ(*a.find_metadata("kp"), *b.find_metadata("kp"));
  // pulses_N is a 0/5 square wave.
  const auto& p = a.channel("pulses_N");
  EXPECT_TRUE(((p.array() == 0.0) || (p.array() == 5.0)).all());
  EXPECT_EQ(p.maxCoeff(), 5.0);
}

TEST(ReadLogEmps, CsvRoundTripsExactly) {
  AXISID_SHARED_FILE_OR_SKIP(csv, "datasets/emps/emps_estimation.csv");
  const auto e = read_log(csv, emps_map());
  const std::string text = format_log_csv(e);
  const auto back = parse_log_csv(text, "emps-rt.csv");
  expect_same(e, back);
  EXPECT_EQ(format_log_csv(back), text);
}

TEST(ReadLogEmps, ReferenceClockIsRegularWithinTheDefaultTolerance) {
  AXISID_SHARED_FILE_OR_SKIP(csv, "datasets/emps/emps_estimation.csv");
  // The logged t has ~3e-8 s jitter (relative 3e-5): accepted by default, refused at 1e-6.
  LogReadOptions o = emps_map();
  o.max_relative_jitter = 1e-6;
  const auto msg = input_error_of([&] { read_log(csv, o); });
  EXPECT_NE(msg.find("irregular sampling"), std::string::npos) << msg;
  EXPECT_NE(msg.find("column 't'"), std::string::npos) << msg;
}

// ---- The table of bad (and odd but valid) inputs ---------------------------------------

struct BadCase {
  const char* file;
  const char* map;      ///< --map items, comma-joined, or ""
  int line;             ///< expected line (1-based, comment lines counted)
  const char* where;    ///< expected "column 'x'" / "key 'x'" text, or ""
  const char* keyword;  ///< expected words of the problem
};

const BadCase kBadCases[] = {
    {"empty.csv", "", 1, "", "empty file"},
    {"comments_only.csv", "", 2, "", "no header"},
    {"header_only.csv", "", 2, "", "header only"},
    {"truncated_last_row.csv", "", 5, "column 'w'", "truncated row"},
    {"too_many_fields.csv", "", 3, "", "4 fields"},
    {"binary_garbage.csv", "", 3, "", "binary data"},
    {"binary_png.csv", "", 2, "", "binary data"},
    {"missing_time_column.csv", "", 2, "column 't'", "missing time column"},
    {"duplicate_column.csv", "", 1, "column 'u'", "duplicate column"},
    {"non_numeric.csv", "", 3, "column 'u'", "non-numeric"},
    {"trailing_garbage_number.csv", "", 3, "column 'u'", "non-numeric"},
    {"nan_value.csv", "", 4, "column 'w'", "NaN"},
    {"inf_value.csv", "", 3, "column 'u'", "NaN or infinite"},
    {"huge_value.csv", "", 4, "column 'u'", "absurdly large"},
    {"overflow_value.csv", "", 3, "column 'w'", "absurdly large"},
    {"duplicate_time.csv", "", 4, "column 't'", "duplicate time"},
    {"decreasing_time.csv", "", 5, "column 't'", "decreasing time"},
    {"irregular_sampling.csv", "", 3, "column 't'", "irregular sampling"},
    {"sample_time_mismatch.csv", "", 4, "column 't'", "irregular sampling"},
    {"bad_sample_time.csv", "", 1, "key 'sample_time'", "not a positive number"},
    {"negative_sample_time.csv", "", 1, "key 'sample_time'", "not a positive number"},
    {"empty_field.csv", "", 3, "column 'u'", "empty field"},
    {"units_item_without_unit.csv", "", 1, "key 'units'", "has no unit"},
    {"units_unknown_column.csv", "", 1, "key 'units'", "not in the header"},
    {"time_unit_not_seconds.csv", "", 1, "key 'units'", "is not 's'"},
    {"duplicate_metadata.csv", "", 2, "key 'kp'", "duplicate metadata key"},
    {"semicolon_separated.csv", "", 1, "", "separated by commas"},
    {"empty_column_name.csv", "", 1, "column 2", "empty column name"},
    {"single_sample_without_sample_time.csv", "", 1, "", "single sample"},
    {"crlf_truncated.csv", "", 5, "column 'w'", "truncated row"},
    {"bom_nan.csv", "", 4, "column 'u'", "NaN"},
    {"mapped_column_not_found.csv", "u=vir", 2, "column 'vir'", "not found (--map u=vir)"},
    {"mapped_collision.csv", "u=vir", 1, "column 'u'", "duplicate column"},
    {"column_name_with_space.csv", "", 1, "column 'my col'", "invalid column name"},
    // docs/reliability.md, "Messages and exit codes, second round": one number rule (an overflow
    // without exponent was read as 0), a single sample with a sample time (exited 2 later, naming
    // no file), a 100 KB name cut in the message
    {"overflow_integer_no_exponent.csv", "", 3, "column 'u'", "absurdly large"},
    {"single_sample_with_sample_time.csv", "", 2, "", "single sample"},
    {"huge_invalid_column_name.csv", "", 1, "column 'aaaaaaaaaa", "invalid column name"},
    {"too_many_columns.csv", "", 1, "", "10001 columns, more than the 10000"},
};

class BadInput : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadInput, IsRefusedNamingFileLineColumnAndProblem) {
  const BadCase& c = GetParam();
  const auto path = bad_inputs_dir() / c.file;
  ASSERT_TRUE(std::filesystem::exists(path)) << path;
  LogReadOptions o;
  if (*c.map) o.column_map = parse_column_map({c.map});
  const std::string msg = input_error_of([&] { read_log(path, o); });
  EXPECT_NE(msg.find(c.file), std::string::npos) << msg;
  EXPECT_TRUE(names_line(msg, c.line)) << "expected line " << c.line << ": " << msg;
  EXPECT_NE(msg.find(c.where), std::string::npos) << "expected " << c.where << ": " << msg;
  EXPECT_NE(msg.find(c.keyword), std::string::npos) << "expected " << c.keyword << ": " << msg;
}

std::string case_name(const ::testing::TestParamInfo<BadCase>& info) {
  std::string n = info.param.file;
  n = n.substr(0, n.find('.'));
  std::replace_if(
      n.begin(), n.end(), [](char ch) { return !std::isalnum(static_cast<unsigned char>(ch)); },
      '_');
  return n;
}

INSTANTIATE_TEST_SUITE_P(Table, BadInput, ::testing::ValuesIn(kBadCases), case_name);

struct OddCase {
  const char* file;
  Eigen::Index samples;
  std::vector<std::string> channels;  ///< in file order
  const char* channel;
  Eigen::Index index;
  double value;
};

const OddCase kOddCases[] = {
    {"ok_bom.csv", 3, {"u", "w"}, "w", 1, 2.5},
    {"ok_crlf.csv", 3, {"u", "w"}, "u", 2, 1.75},
    {"ok_extra_columns_shuffled.csv", 3, {"w", "temperature", "u"}, "temperature", 2, 21.6},
    {"ok_comments_blank_lines_no_final_newline.csv", 3, {"u", "w"}, "w", 2, 3.0},
    {"ok_quoted_header_spaces_plus.csv", 3, {"u", "w"}, "u", 0, 1.0},
    {"ok_underflow_is_zero.csv", 3, {"u", "w"}, "u", 1, 0.0},
};

class OddButValidInput : public ::testing::TestWithParam<OddCase> {};

TEST_P(OddButValidInput, Loads) {
  const OddCase& c = GetParam();
  const auto e = read_log(bad_inputs_dir() / c.file);
  EXPECT_EQ(e.size(), c.samples);
  EXPECT_EQ(e.channel_names(), c.channels);
  EXPECT_EQ(e.channel(c.channel)[c.index], c.value);
  EXPECT_NEAR(e.Ts(), 0.001, 1e-15);
  EXPECT_EQ(e.t()[0], 0.0);
}

std::string odd_name(const ::testing::TestParamInfo<OddCase>& info) {
  std::string n = info.param.file;
  n = n.substr(0, n.find('.'));
  return n;
}

INSTANTIATE_TEST_SUITE_P(Table, OddButValidInput, ::testing::ValuesIn(kOddCases), odd_name);

TEST(BadInputTable, ListsEveryFileOfTheFolder) {
  std::set<std::string> listed;
  for (const auto& c : kBadCases) listed.insert(c.file);
  for (const auto& c : kOddCases) listed.insert(c.file);
  for (const auto& entry : std::filesystem::directory_iterator(bad_inputs_dir())) {
    EXPECT_TRUE(listed.count(entry.path().filename().string()))
        << entry.path().filename() << " is in bad_inputs/ but not in the table";
  }
}

TEST(ReadLogCsv, OddCaseUnitsAreKept) {
  const auto e = read_log(bad_inputs_dir() / "ok_extra_columns_shuffled.csv");
  EXPECT_EQ(e.unit("w"), "rad/s");
  EXPECT_EQ(e.unit("temperature"), "degC");
  EXPECT_EQ(e.unit("u"), "");
  const auto crlf = read_log(bad_inputs_dir() / "ok_crlf.csv");
  EXPECT_EQ(*crlf.find_metadata("operator"), "jd");
}

TEST(MakeLog, BuildsWhatTheCsvReaderReadsFromTheSameColumns) {
  const std::string csv =
      "# units: t s, u mA, w rad/s\n# sample_time: 0.01\nt,u,w\n"
      "0,1,0.5\n0.01,2,0.25\n0.02,3,0\n";
  const Experiment file = parse_log_csv(csv, "f.csv");
  Eigen::VectorXd t(3), u(3), w(3);
  t << 0, 0.01, 0.02;
  u << 1, 2, 3;
  w << 0.5, 0.25, 0;
  const Experiment mem = make_log({{"t", "s", t}, {"vir", "mA", u}, {"w", "rad/s", w}}, "arrays",
                                  0.01, {{"operator", "jd"}}, [] {
                                    LogReadOptions o;
                                    o.column_map = {{"u", "vir"}};
                                    return o;
                                  }());
  EXPECT_EQ(mem.channel_names(), file.channel_names());
  EXPECT_EQ(mem.channel("u"), file.channel("u"));
  EXPECT_EQ(mem.t(), file.t());
  EXPECT_EQ(mem.Ts(), file.Ts());
  EXPECT_EQ(mem.unit("w"), "rad/s");
  EXPECT_EQ(mem.name(), "arrays");
  EXPECT_EQ(*mem.find_metadata("operator"), "jd");
}

TEST(MakeLog, RefusesBadColumnsNamingColumnAndIndex) {
  Eigen::VectorXd t(4), u(4);
  t << 0, 1, 2, 3;
  u << 0, 1, NAN, 3;
  EXPECT_EQ(input_error_of([&] {
              make_log({{"t", "", t}, {"u", "", u}}, "mem");
            }),
            "mem: column 'u', index 2: value is NaN or infinite");
  u(2) = 2;
  Eigen::VectorXd back = t;
  back(3) = 1.5;
  try {
    make_log({{"t", "", back}, {"u", "", u}}, "mem");
    ADD_FAILURE() << "decreasing time accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.location(), "column 't', index 3");
  }
  EXPECT_THROW(make_log({{"u", "", u}}, "mem"), InputError);  // no t
  EXPECT_THROW(make_log({{"t", "", t}, {"u", "", u}, {"u", "", u}}, "mem"), InputError);
  EXPECT_THROW(make_log({{"t", "", t}}, "mem", -1.0), InputError);                  // bad Ts
  EXPECT_THROW(make_log({{"t", "", t}}, "mem", {}, {{"units", "x"}}), InputError);  // reserved
  EXPECT_THROW(make_log({{"t", "ms", t}}, "mem"), InputError);                      // time unit
}

}  // namespace
