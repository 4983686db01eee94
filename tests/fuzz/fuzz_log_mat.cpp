// libFuzzer harness: MATLAB .mat logs (read_log_mat through libmatio). matio reads from a path,
// so each input is written to a private temporary file first.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <unistd.h>

#include "axisid/ident/log_io.hpp"
#include "fuzz_common.hpp"

namespace {

std::filesystem::path& temp_path() {
  static std::filesystem::path p;
  return p;
}

void remove_temp() {
  std::error_code ec;
  std::filesystem::remove(temp_path(), ec);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  temp_path() = std::filesystem::temp_directory_path() /
                ("axisid-fuzz-" + std::to_string(::getpid()) + ".mat");
  std::atexit(remove_temp);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto& path = temp_path();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  const bool written = std::fwrite(data, 1, size, f) == size;
  std::fclose(f);
  if (!written) return 0;
  axisid::ident::Experiment e;
  axisid::fuzz::accepted([&] { e = axisid::ident::read_log_mat(path); });
  axisid::ident::LogReadOptions mapped;
  mapped.column_map = {{"u", "vir"}, {"q", "qm"}};
  mapped.allow_irregular_sampling = true;
  axisid::fuzz::accepted([&] { e = axisid::ident::read_log_mat(path, mapped); });
  return 0;
}
