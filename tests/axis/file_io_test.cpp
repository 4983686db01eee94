#include "axisid/axis/file_io.hpp"

#include <gtest/gtest.h>

#include <string>

#include "axisid/axis/errors.hpp"
#include "test_support.hpp"

namespace {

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
