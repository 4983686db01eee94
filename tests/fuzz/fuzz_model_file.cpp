// libFuzzer harness: model JSON (parse_model_file), complete and partial (fit template). An
// accepted file must format to text that parses back and formats identically.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "axisid/axis/model_file.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace axisid::axis;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  for (const bool partial : {false, true}) {
    ModelFile f;
    if (!axisid::fuzz::accepted([&] { f = parse_model_file(text, "fuzz.json", partial); })) {
      continue;
    }
    const std::string once = format_model_file(f);
    ModelFile g;
    if (!axisid::fuzz::accepted([&] { g = parse_model_file(once, "roundtrip.json", partial); })) {
      axisid::fuzz::finding("format_model_file wrote a file that parse_model_file refuses");
    }
    if (format_model_file(g) != once) axisid::fuzz::finding("model file round trip not stable");
  }
  return 0;
}
