// Tests of libaxis/src/axis/file_io.cpp: the shared input reader and output writer
// (docs/reliability.md): tables of inputs of every kind and of output situations, each asserting
// the outcome and the message; atomic writes; SHA-256 against the standard's vectors. The number
// rule: number_test.cpp.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <string>
#include <thread>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "test_support.hpp"

namespace {

namespace fs = std::filesystem;
namespace at = axisid::testing;

std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

class InputOutput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = at::temp_dir(std::string("io-") +
                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  void TearDown() override {
    ::unsetenv("AXISID_INPUT_TIMEOUT");
    fs::remove_all(dir_);
  }
  fs::path dir_;
};

// ---- the input reader ----

TEST_F(InputOutput, RegularFileIsReadWhole) {
  at::write_text(dir_ / "a.txt", "hello\nworld\n");
  EXPECT_EQ(axisid::read_input(dir_ / "a.txt", 1 << 20), "hello\nworld\n");
}

TEST_F(InputOutput, InputsOfTheWrongKindAreRefusedNamingTheFile) {
  struct Case {
    fs::path path;
    const char* problem;
  } cases[] = {
      {"/dev/zero", "not a regular file or a pipe"},  // was read until bad_alloc (4 GB)
      {"/dev/null", "not a regular file or a pipe"},
      {"/dev/urandom", "not a regular file or a pipe"},
      {dir_, "is a folder"},
      {dir_ / "missing.json", "cannot open file"},
  };
  for (const auto& c : cases) {
    try {
      (void)axisid::read_input(c.path, 1 << 20);
      ADD_FAILURE() << c.path << " was read";
    } catch (const axisid::InputError& e) {
      EXPECT_EQ(e.source(), c.path.string());
      EXPECT_NE(e.problem().find(c.problem), std::string::npos) << e.what();
    }
  }
}

TEST_F(InputOutput, FileOverTheLimitIsRefusedBeforeReadingWithTheLimitNamed) {
  const fs::path f = dir_ / "big.csv";
  {
    const int fd = ::open(f.c_str(), O_CREAT | O_WRONLY, 0600);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::ftruncate(fd, (300ll << 20)), 0);  // sparse: no disk used
    ::close(fd);
  }
  try {
    (void)axisid::read_input(f, axisid::limits::log_bytes);
    FAIL() << "read 300 MB";
  } catch (const axisid::InputError& e) {
    EXPECT_EQ(e.source(), f.string());
    EXPECT_NE(e.problem().find("too large"), std::string::npos) << e.what();
    EXPECT_NE(e.problem().find("256 MiB"), std::string::npos) << e.what();
  }
}

TEST_F(InputOutput, PipeIsReadOnceAndBounded) {
  ::signal(SIGPIPE, SIG_IGN);  // the endless writer below ends on EPIPE
  int p[2];
  ASSERT_EQ(::pipe(p), 0);
  std::thread writer([fd = p[1]] {
    const std::string chunk(1000, 'x');
    for (int k = 0; k < 100; ++k) (void)!::write(fd, chunk.data(), chunk.size());
    ::close(fd);
  });
  const std::string got = axisid::read_input("/proc/self/fd/" + std::to_string(p[0]), 1 << 20);
  writer.join();
  ::close(p[0]);
  EXPECT_EQ(got.size(), 100000u);

  // The same stream over a limit: refused once the limit is passed, not read to its end.
  ASSERT_EQ(::pipe(p), 0);
  std::thread endless([fd = p[1]] {
    const std::string chunk(1 << 16, 'y');
    while (::write(fd, chunk.data(), chunk.size()) > 0) {
    }
    ::close(fd);
  });
  try {
    (void)axisid::read_input("/proc/self/fd/" + std::to_string(p[0]), 1 << 20);
    ADD_FAILURE() << "an endless pipe was read";
  } catch (const axisid::InputError& e) {
    EXPECT_NE(e.problem().find("larger than"), std::string::npos) << e.what();
  }
  ::close(p[0]);  // the writer gets EPIPE and stops
  endless.join();
}

TEST_F(InputOutput, FifoWithoutWriterIsRefusedAfterTheIdleTimeout) {
  const fs::path f = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(f.c_str(), 0600), 0);
  ::setenv("AXISID_INPUT_TIMEOUT", "0.2", 1);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    (void)axisid::read_input(f, 1 << 20);
    FAIL() << "read a FIFO without writer";
  } catch (const axisid::InputError& e) {
    EXPECT_EQ(e.source(), f.string());
    EXPECT_NE(e.problem().find("no writer"), std::string::npos) << e.what();
  }
  // Not a timing assertion on speed: only that it returned at all, long before "forever".
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 60.0);
}

TEST_F(InputOutput, FifoWithAWriterIsRead) {
  const fs::path f = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(f.c_str(), 0600), 0);
  std::thread writer([f] {
    const int fd = ::open(f.c_str(), O_WRONLY);  // blocks until the reader opens
    (void)!::write(fd, "t,u\n", 4);
    ::close(fd);
  });
  EXPECT_EQ(axisid::read_input(f, 1 << 20), "t,u\n");
  writer.join();
}

TEST_F(InputOutput, BadTimeoutSettingIsAUsageError) {
  ::setenv("AXISID_INPUT_TIMEOUT", "forever", 1);
  EXPECT_THROW((void)axisid::input_idle_timeout_seconds(), std::invalid_argument);
}

// ---- the output writer ----

TEST_F(InputOutput, NonRegularTargetsAreRefusedWithAndWithoutForce) {
  const fs::path fifo = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  fs::create_directory(dir_ / "folder");
  for (const fs::path& target : {fifo, dir_ / "folder", fs::path("/dev/null")}) {
    for (const bool force : {false, true}) {
      try {
        axisid::write_file_atomic(target, "x", force);
        ADD_FAILURE() << target << " replaced (force " << force << ")";
      } catch (const axisid::InputError& e) {
        EXPECT_NE(e.problem().find("not a regular file"), std::string::npos) << e.what();
        EXPECT_EQ(e.problem().find("--force"), std::string::npos)
            << "suggests --force for a device: " << e.what();
      }
    }
  }
  EXPECT_TRUE(fs::is_fifo(fifo));
  EXPECT_TRUE(fs::is_character_file("/dev/null"));
}

TEST_F(InputOutput, ExclusiveCreateLosesToARunThatCreatedTheTargetMeanwhile) {
  const fs::path out = dir_ / "model.json";
  axisid::OutputSet set(/*overwrite=*/false);
  set.add_file(out, "mine");
  at::write_text(out, "theirs");  // another run committed first
  try {
    set.commit();
    FAIL() << "replaced the other run's output";
  } catch (const axisid::InputError& e) {
    EXPECT_NE(e.problem().find("exists"), std::string::npos) << e.what();
  }
  EXPECT_EQ(at::read_text(out), "theirs");
}

TEST_F(InputOutput, OutputsAreCommittedTogetherOrNotAtAll) {
  const fs::path a = dir_ / "a.json", b = dir_ / "b.csv";
  {
    axisid::OutputSet set(false);
    set.add_file(a, "A");
    const fs::path rep = set.add_folder(dir_ / "report");
    at::write_text(rep / "index.html", "<html>");
    set.add_file(b, "B");
    // Destroyed without commit (a later step failed): nothing appears, nothing is left.
  }
  EXPECT_TRUE(listing(dir_).empty()) << *listing(dir_).begin();
  {
    axisid::OutputSet set(false);
    set.add_file(a, "A");
    const fs::path rep = set.add_folder(dir_ / "report");
    at::write_text(rep / "index.html", "<html>");
    set.add_file(b, "B");
    set.commit();
  }
  EXPECT_EQ(listing(dir_), (std::set<std::string>{"a.json", "b.csv", "report"}));
  EXPECT_EQ(at::read_text(dir_ / "report" / "index.html"), "<html>");
  // A second report replaces the first whole (swapped, the old one removed).
  {
    axisid::OutputSet set(true);
    const fs::path rep = set.add_folder(dir_ / "report");
    at::write_text(rep / "index.html", "<new>");
    set.commit();
  }
  EXPECT_EQ(at::read_text(dir_ / "report" / "index.html"), "<new>");
  EXPECT_EQ(listing(dir_), (std::set<std::string>{"a.json", "b.csv", "report"}));
}

TEST_F(InputOutput, AFolderThatIsNotAReportIsNeverReplaced) {
  fs::create_directory(dir_ / "photos");
  at::write_text(dir_ / "photos" / "x.jpg", "x");
  axisid::OutputSet set(true);
  EXPECT_THROW(set.check_folder(dir_ / "photos"), axisid::InputError);
  EXPECT_TRUE(fs::exists(dir_ / "photos" / "x.jpg"));
}

TEST_F(InputOutput, ALegalLongOutputNameIsWritten) {
  // 255 bytes is the longest name Linux allows; the hidden temporary name is cut to fit.
  for (const std::size_t len : {240u, 254u, 255u}) {
    const std::string name = std::string(len - 4, 'n') + ".csv";
    axisid::write_file_atomic(dir_ / name, "x", false);
    EXPECT_EQ(at::read_text(dir_ / name), "x") << len;
  }
  EXPECT_EQ(listing(dir_).size(), 3u);
}

TEST_F(InputOutput, AllocationBudgetNamesTheOption) {
  EXPECT_NO_THROW(axisid::check_allocation(1e6, 8, "--samples", "draws"));
  try {
    axisid::check_allocation(2e9, 8, "--samples", "the Monte-Carlo draws");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("--samples: ", 0), 0u) << e.what();
    EXPECT_NE(std::string(e.what()).find("memory budget"), std::string::npos) << e.what();
  }
  EXPECT_THROW(axisid::check_allocation(NAN, 8, "--x", "y"), std::invalid_argument);
}

TEST(FileIo, Sha256OfKnownVectorsMatchesTheStandard) {
  EXPECT_EQ(axisid::sha256_hex(""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(axisid::sha256_hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  // FIPS 180-2's two-block message (448 bits: the padding takes a second block) and its
  // million 'a' (many blocks).
  EXPECT_EQ(axisid::sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(axisid::sha256_hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(FileIo, AtomicWriteRefusesToOverwriteWithoutForce) {
  const auto dir = axisid::testing::temp_dir("atomic");
  const auto f = dir / "out.txt";
  axisid::write_file_atomic(f, "first", false);
  EXPECT_EQ(axisid::testing::read_text(f), "first");
  try {
    axisid::write_file_atomic(f, "second", false);
    FAIL() << "overwrote without force";
  } catch (const axisid::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--force"), std::string::npos) << e.what();
  }
  EXPECT_EQ(axisid::testing::read_text(f), "first");
  axisid::write_file_atomic(f, "second", true);
  EXPECT_EQ(axisid::testing::read_text(f), "second");
  // No temporary file left behind.
  int n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++n;
  EXPECT_EQ(n, 1);
}

TEST(FileIo, AtomicWriteIntoMissingFolderIsRefusedWithTheFileName) {
  const auto f = std::filesystem::path("/nonexistent-axisid-dir/out.txt");
  try {
    axisid::write_file_atomic(f, "x", true);
    FAIL();
  } catch (const axisid::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("out.txt"), std::string::npos);
  }
}

}  // namespace
