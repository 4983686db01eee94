// libFuzzer harness: wrist geometry JSON (parse_geometry). An accepted geometry must write
// (geometry_to_json) a file that parses back to the same geometry within rounding of the
// degree conversion, and whose second round trip is exact. A refusal must be an InputError
// (not std::invalid_argument, which the program reports as bad usage) naming the file, with a
// problem, on one line of bounded length.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "axisid/wrist/geometry.hpp"
#include "fuzz_common.hpp"

namespace {

bool close(double a, double b) { return std::abs(a - b) <= 1e-12 * (1.0 + std::abs(a)); }

bool same(const axisid::wrist::WristDimensions& a, const axisid::wrist::WristDimensions& b) {
  return a.Lx0 == b.Lx0 && a.Ly0 == b.Ly0 && a.Lz0 == b.Lz0 && a.Lx5 == b.Lx5 && a.Lz6 == b.Lz6 &&
         a.Lyca == b.Lyca && a.Lzca == b.Lzca && a.Lztool == b.Lztool && close(a.alpha, b.alpha) &&
         close(a.limits.theta4.lower, b.limits.theta4.lower) &&
         close(a.limits.theta4.upper, b.limits.theta4.upper) &&
         close(a.limits.theta5.lower, b.limits.theta5.lower) &&
         close(a.limits.theta5.upper, b.limits.theta5.upper) &&
         close(a.limits.theta6.lower, b.limits.theta6.lower) &&
         close(a.limits.theta6.upper, b.limits.theta6.upper);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace axisid::wrist;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  WristGeometry g;
  try {
    g = parse_geometry(text, "fuzz.json");
  } catch (const axisid::InputError& e) {
    const char* what = e.what();
    if (e.source() != "fuzz.json") axisid::fuzz::finding("refusal does not name the file");
    if (e.problem().empty()) axisid::fuzz::finding("refusal without a problem");
    if (std::strpbrk(what, "\r\n") != nullptr) axisid::fuzz::finding("refusal not one line");
    if (std::strlen(what) >= 1000) axisid::fuzz::finding("refusal longer than 1000 bytes");
    return 0;
  }
  const std::string once = geometry_to_json(g);
  WristGeometry back;
  if (!axisid::fuzz::accepted([&] { back = parse_geometry(once, "roundtrip.json"); })) {
    axisid::fuzz::finding("geometry_to_json wrote a file that parse_geometry refuses");
  }
  if (!same(g.dimensions(), back.dimensions())) {
    axisid::fuzz::finding("geometry round trip changed a value");
  }
  const std::string twice = geometry_to_json(back);
  WristGeometry again;
  if (!axisid::fuzz::accepted([&] { again = parse_geometry(twice, "second.json"); }) ||
      geometry_to_json(again) != twice) {
    axisid::fuzz::finding("second geometry round trip not exact");
  }
  return 0;
}
