// libFuzzer harness: CSV log text (parse_log_csv). Each input is parsed with the default options
// and with a column map and irregular sampling allowed; an accepted log must survive
// format_log_csv -> parse_log_csv bit for bit.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "axisid/ident/log_io.hpp"
#include "fuzz_common.hpp"

namespace {

using namespace axisid::ident;

bool same(const Experiment& a, const Experiment& b) {
  if (a.size() != b.size() || a.Ts() != b.Ts() || a.channel_names() != b.channel_names()) {
    return false;
  }
  for (Eigen::Index k = 0; k < a.size(); ++k) {
    if (a.t()[k] != b.t()[k]) return false;
  }
  for (const auto& c : a.channels()) {
    if (c.unit != b.unit(c.name)) return false;
    const auto& v = b.channel(c.name);
    for (Eigen::Index k = 0; k < a.size(); ++k) {
      if (c.values[k] != v[k] || std::signbit(c.values[k]) != std::signbit(v[k])) return false;
    }
  }
  return a.metadata() == b.metadata();
}

void check_round_trip(const Experiment& e) {
  std::string text;
  if (!axisid::fuzz::accepted([&] { text = format_log_csv(e); })) return;
  Experiment back;
  LogReadOptions o;
  o.allow_irregular_sampling = true;
  if (!axisid::fuzz::accepted([&] { back = parse_log_csv(text, "roundtrip.csv", o); })) {
    axisid::fuzz::finding("format_log_csv wrote a log that parse_log_csv refuses");
  }
  if (!same(e, back)) axisid::fuzz::finding("CSV round trip changed the log");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  Experiment e;
  if (axisid::fuzz::accepted([&] { e = parse_log_csv(text, "fuzz.csv"); })) check_round_trip(e);

  LogReadOptions mapped;
  mapped.column_map = {{"u", "vir"}, {"q", "qm"}, {"q_ref", "qg"}};
  mapped.allow_irregular_sampling = true;
  mapped.max_abs_value = 1e6;
  if (axisid::fuzz::accepted([&] { e = parse_log_csv(text, "fuzz.csv", mapped); })) {
    check_round_trip(e);
  }
  return 0;
}
