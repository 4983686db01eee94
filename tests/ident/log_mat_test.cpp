// MATLAB 7.3 (HDF5) logs: what libhdf5 would allocate is checked before libmatio reads
// (docs/reliability.md, "Budgets"). The files are written here with libhdf5: a 512-byte user block
// holding the MAT header, then the HDF5 file, as MATLAB writes them.
#include <gtest/gtest.h>

#include <hdf5.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "axisid/axis/errors.hpp"
#include "axisid/ident/log_io.hpp"
#include "test_support.hpp"

namespace {

namespace fs = std::filesystem;

void set_class(hid_t obj, const char* cls) {
  const hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, std::char_traits<char>::length(cls));
  const hid_t space = H5Screate(H5S_SCALAR);
  const hid_t attr = H5Acreate2(obj, "MATLAB_class", type, space, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(attr, type, cls);
  H5Aclose(attr);
  H5Sclose(space);
  H5Tclose(type);
}

/// Writes a v7.3 file: each variable a 1 x n double row; `n_declared` > values.size() leaves
/// chunks unwritten.
void write_v73(const fs::path& p,
               const std::vector<std::pair<std::string, std::vector<double>>>& vars,
               hsize_t n_declared = 0) {
  const hid_t fcpl = H5Pcreate(H5P_FILE_CREATE);
  H5Pset_userblock(fcpl, 512);
  const hid_t f = H5Fcreate(p.c_str(), H5F_ACC_TRUNC, fcpl, H5P_DEFAULT);
  for (const auto& [name, values] : vars) {
    const hsize_t n = n_declared ? n_declared : values.size();
    const hsize_t dims[2] = {n, 1};
    const hid_t space = H5Screate_simple(2, dims, nullptr);
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    const hsize_t chunk[2] = {n_declared ? 1000000 : n, 1};
    H5Pset_chunk(dcpl, 2, chunk);
    const hid_t d =
        H5Dcreate2(f, name.c_str(), H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    set_class(d, "double");
    if (!n_declared) H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data());
    H5Dclose(d);
    H5Pclose(dcpl);
    H5Sclose(space);
  }
  H5Fclose(f);
  H5Pclose(fcpl);
  // The MAT header in the user block: text, then version 0x0200 and "IM" at bytes 124..127.
  std::string header(128, ' ');
  header.replace(0, 30, "MATLAB 7.3 MAT-file, test.    ");
  header[124] = 0;
  header[125] = 2;
  header[126] = 'I';
  header[127] = 'M';
  std::fstream out(p, std::ios::in | std::ios::out | std::ios::binary);
  out.write(header.data(), 128);
}

class MatV73 : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = axisid::testing::temp_dir(
        std::string("mat73-") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(MatV73, UnwrittenChunksAreRefusedBeforeLibhdf5FillsThem) {
  const fs::path p = dir_ / "unwritten.mat";
  write_v73(p, {{"u", {}}}, 300000000);  // 2.4 GB declared, nothing stored
  EXPECT_LT(fs::file_size(p), 100000u);
  try {
    (void)axisid::ident::read_log(p);
    FAIL() << "read";
  } catch (const axisid::InputError& e) {
    EXPECT_EQ(e.source(), p.string());
    EXPECT_EQ(e.location(), "variable 'u'");
    EXPECT_NE(e.problem().find("not (fully) written"), std::string::npos) << e.what();
  }
}

TEST_F(MatV73, AWrittenFileIsRead) {
  const fs::path p = dir_ / "ok.mat";
  write_v73(p, {{"t", {0.0, 0.001, 0.002, 0.003}}, {"u", {1, 2, 3, 4}}});
  const auto e = axisid::ident::read_log(p);
  EXPECT_EQ(e.size(), 4);
  EXPECT_EQ(e.channel("u")[2], 3.0);
}

TEST_F(MatV73, NotHdf5BehindTheHeaderIsOneRefusalAndLibhdf5StaysSilent) {
  const fs::path p = dir_ / "corrupt.mat";
  std::string bytes(128, ' ');
  bytes[124] = 0;
  bytes[125] = 2;
  bytes[126] = 'I';
  bytes[127] = 'M';
  bytes += std::string(4096, 'Z');
  axisid::testing::write_text(p, bytes);
  // libhdf5's default handler prints to stderr; capture it around the read.
  ::testing::internal::CaptureStderr();
  EXPECT_THROW((void)axisid::ident::read_log(p), axisid::InputError);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(err, "") << "libhdf5 printed: " << err.substr(0, 300);
  // ... and the handler is back afterwards (silenced only for the read).
  H5E_auto2_t func = nullptr;
  void* data = nullptr;
  H5Eget_auto2(H5E_DEFAULT, &func, &data);
  EXPECT_NE(func, nullptr);
}

}  // namespace

namespace {

// libmatio's log set-up (set_matio_messages_quiet) also routes libhdf5's errors into it, and
// libhdf5 (built thread-safe) keeps that handler per thread: it must be set on the thread that
// reads, not on the helper thread that starts libhdf5 while the file is inflated (the handler
// stayed libhdf5's default printer on the reading thread when the whole set-up ran there).
// A level-5 file: libmatio's own reading never calls libhdf5 there. The reads checked each
// follow a change of the request (quiet, then libmatio's printer, then quiet: the last two are
// checked), so each applies it, whatever ran before in this process; the thread's handler is
// reset to libhdf5's printer before each.
TEST(ReadLogMatHdf5, QuietMessagesRouteLibhdf5ErrorsOnTheReadingThread) {
  const fs::path p =
      axisid::testing::source_dir() / "tests" / "fuzz" / "corpus" / "log_mat" / "ok_doubles.mat";
  const auto printer = reinterpret_cast<H5E_auto2_t>(&H5Eprint2);
  const bool requests[] = {true, false, true};
  for (int k = 0; k < 3; ++k) {
    const bool quiet = requests[k];
    H5Eset_auto2(H5E_DEFAULT, printer, stderr);
    axisid::ident::set_matio_messages_quiet(quiet);
    ::testing::internal::CaptureStderr();
    (void)axisid::ident::read_log(p);
    (void)::testing::internal::GetCapturedStderr();
    if (k == 0) continue;
    H5E_auto2_t func = nullptr;
    void* data = nullptr;
    H5Eget_auto2(H5E_DEFAULT, &func, &data);
    EXPECT_NE(func, nullptr);
    EXPECT_NE(func, printer) << "quiet " << quiet
                             << ": libhdf5's errors still go to its printer on the reading thread";
  }
}

}  // namespace
