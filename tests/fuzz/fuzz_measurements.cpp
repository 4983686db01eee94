// libFuzzer harness: the calibration measurement table (wrist::parse_measurements). An accepted
// table holds at least 3 poses with finite values inside the documented bounds (joints within
// 360 deg, tips within 10 m, unit axes); a refusal is an InputError naming the file, with a
// problem, on one line of bounded length.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "axisid/wrist/calibration.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace axisid::wrist;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::vector<Measurement> ms;
  try {
    ms = parse_measurements(text, "fuzz.csv");
  } catch (const axisid::InputError& e) {
    const char* what = e.what();
    if (e.source() != "fuzz.csv") axisid::fuzz::finding("refusal does not name the file");
    if (e.problem().empty()) axisid::fuzz::finding("refusal without a problem");
    if (std::strpbrk(what, "\r\n") != nullptr) axisid::fuzz::finding("refusal not one line");
    if (std::strlen(what) >= 1000) axisid::fuzz::finding("refusal longer than 1000 bytes");
    return 0;
  }
  if (ms.size() < 3) axisid::fuzz::finding("fewer than 3 measurements accepted");
  const double deg = 3.14159265358979323846 / 180.0;
  for (const auto& m : ms) {
    for (const double q : {m.joints.theta4, m.joints.theta5, m.joints.theta6}) {
      if (!std::isfinite(q) || std::abs(q) > 360 * deg * (1 + 1e-12)) {
        axisid::fuzz::finding("joint outside [-360, 360] deg accepted");
      }
    }
    if (!m.tip.allFinite() || m.tip.cwiseAbs().maxCoeff() > 10000) {
      axisid::fuzz::finding("tip outside [-10000, 10000] mm accepted");
    }
    if (!m.axis.allFinite() || std::abs(m.axis.norm() - 1) > 1e-12) {
      axisid::fuzz::finding("axis not a unit vector after reading");
    }
  }
  return 0;
}
