// CSV log reader: `# key: value` comment lines, a header row, comma-separated numbers.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/number.hpp"
#include "axisid/ident/log_io.hpp"
#include "log_common.hpp"

namespace axisid::ident {

namespace {

std::string_view trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string_view::npos) return {};
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

std::string line_at(std::size_t line) { return "line " + std::to_string(line); }

std::string where(std::size_t line, const std::string& column) {
  return line_at(line) + ", column '" + detail::printable_name(column) + "'";
}

bool is_key(std::string_view k) {
  if (k.empty()) return false;
  for (const char c : k) {
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
          c == '.' || c == '-')) {
      return false;
    }
  }
  return true;
}

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> f;
  std::size_t start = 0;
  while (true) {
    const auto comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      f.push_back(line.substr(start));
      return f;
    }
    f.push_back(line.substr(start, comma - start));
    start = comma + 1;
  }
}

std::string short_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string printable(std::string_view s) {
  std::string out(s.substr(0, 40));
  if (s.size() > 40) out += "...";
  return out;
}

}  // namespace

Experiment parse_log_csv(std::string_view text, const std::string& source,
                         const LogReadOptions& options) {
  detail::check_options(options);
  const std::string& src = source;
  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  if (trim(text).find_first_not_of("\r\n") == std::string_view::npos) {
    throw InputError(src, line_at(1), "empty file: no header and no data");
  }
  // Binary content: control bytes other than tab, CR and LF.
  {
    std::size_t line = 1;
    for (const char ch : text) {
      const auto c = static_cast<unsigned char>(ch);
      if (c == '\n') {
        ++line;
      } else if ((c < 0x20 && c != '\t' && c != '\r') || c == 0x7F) {
        char hex[8];
        std::snprintf(hex, sizeof hex, "0x%02X", c);
        throw InputError(src, line_at(line),
                         std::string("binary data (byte ") + hex + "): not a text CSV log");
      }
    }
  }

  detail::RawLog raw;
  raw.source = src;
  raw.name = options.experiment_name.empty() ? src : options.experiment_name;

  std::size_t pos = 0;
  std::size_t line_no = 0;
  auto next_line = [&](std::string_view& line) {
    if (pos >= text.size()) return false;
    auto nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    line = text.substr(pos, nl - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos = nl + 1;
    ++line_no;
    return true;
  };

  // Comment lines, then the header.
  std::string_view line;
  std::optional<std::string> units_spec;
  std::size_t units_line = 0;
  bool have_header = false;
  std::unordered_set<std::string> metadata_keys;
  while (next_line(line)) {
    const auto s = trim(line);
    if (s.empty()) continue;
    if (s.front() != '#') {
      have_header = true;
      break;
    }
    const auto body = trim(s.substr(1));
    const auto colon = body.find(':');
    if (colon == std::string_view::npos) continue;  // free-text comment
    const auto key = trim(body.substr(0, colon));
    if (!is_key(key)) continue;  // free-text comment that happens to contain ':'
    const std::string value(trim(body.substr(colon + 1)));
    const std::string k(key);
    if (metadata_keys.size() >= detail::kMaxLogColumns) {
      throw InputError(src, line_at(line_no),
                       "more than " + std::to_string(detail::kMaxLogColumns) +
                           " metadata lines (the most a log may have)");
    }
    if (!metadata_keys.insert(k).second) {
      throw InputError(src, line_at(line_no) + ", key '" + detail::printable_name(k) + "'",
                       "duplicate metadata key '" + detail::printable_name(k) + "'");
    }
    if (k == "units") {
      units_spec = value;
      units_line = line_no;
    } else if (k == "sample_time") {
      double ts = 0.0;
      if (axisid::parse_number(value, ts) != axisid::NumberStatus::ok || !std::isfinite(ts) ||
          !(ts > 0.0)) {
        throw InputError(
            src, line_at(line_no) + ", key 'sample_time'",
            "sample time '" + printable(value) + "' is not a positive number of seconds");
      }
      raw.sample_time = ts;
    }
    raw.metadata.emplace_back(k, value);
  }
  if (!have_header) {
    throw InputError(src, line_at(line_no), "no header row: the file has only comment lines");
  }
  const std::size_t header_line = line_no;
  raw.header_location = line_at(header_line);
  raw.column_where = [header_line](const std::string& col) { return where(header_line, col); };
  const auto header = split_fields(line);
  if (header.size() == 1 &&
      (line.find(';') != std::string_view::npos || line.find('\t') != std::string_view::npos)) {
    throw InputError(src, raw.header_location,
                     "header has a single column; columns must be separated by commas");
  }
  if (header.size() > detail::kMaxLogColumns) {
    throw InputError(src, raw.header_location,
                     "header has " + std::to_string(header.size()) + " columns, more than the " +
                         std::to_string(detail::kMaxLogColumns) + " a log may have");
  }
  std::unordered_map<std::string_view, std::size_t> column_index;
  column_index.reserve(header.size());
  for (std::size_t j = 0; j < header.size(); ++j) {
    auto name = trim(header[j]);
    if (name.size() >= 2 && name.front() == '"' && name.back() == '"') {
      name = name.substr(1, name.size() - 2);
    }
    if (name.empty()) {
      throw InputError(src, raw.header_location + ", column " + std::to_string(j + 1),
                       "empty column name in the header");
    }
    if (!column_index.emplace(name, j).second) {
      throw InputError(src, where(header_line, std::string(name)),
                       "duplicate column '" + detail::printable_name(name) + "'");
    }
    raw.columns.push_back(detail::RawColumn{std::string(name), "", {}});
  }
  if (units_spec) {
    for (const auto& [col, unit] : detail::parse_units(*units_spec, src, line_at(units_line))) {
      if (col == "t" && unit != "s") {
        throw InputError(src, line_at(units_line) + ", key 'units'",
                         "time unit '" + unit + "' is not 's' (time must be in seconds)");
      }
      bool found = false;
      if (const auto c = column_index.find(col); c != column_index.end()) {
        raw.columns[c->second].unit = unit;
        found = true;
      } else {
        // A units line written with canonical names for a mapped file is accepted too.
        for (const auto& m : options.column_map) {
          if (m.channel != col) continue;
          if (const auto c2 = column_index.find(m.column); c2 != column_index.end()) {
            raw.columns[c2->second].unit = unit;
            found = true;
          }
        }
      }
      if (!found) {
        throw InputError(src, line_at(units_line) + ", key 'units'",
                         "unit given for column '" + detail::printable_name(col) +
                             "', which is not in the header");
      }
    }
  }

  // Data rows.
  const std::size_t ncol = raw.columns.size();
  std::vector<std::size_t> row_lines;
  const std::size_t estimate = static_cast<std::size_t>(
      std::count(text.begin() + static_cast<std::ptrdiff_t>(std::min(pos, text.size())), text.end(),
                 '\n') +
      1);
  for (auto& c : raw.columns) c.values.reserve(estimate);
  row_lines.reserve(estimate);
  while (next_line(line)) {
    const auto s = trim(line);
    if (s.empty() || s.front() == '#') continue;
    const auto fields = split_fields(line);
    if (fields.size() < ncol) {
      throw InputError(src, where(line_no, raw.columns[fields.size()].file_name),
                       "truncated row: " + std::to_string(fields.size()) + " of " +
                           std::to_string(ncol) + " fields");
    }
    if (fields.size() > ncol) {
      throw InputError(src, line_at(line_no),
                       "row has " + std::to_string(fields.size()) + " fields, the header has " +
                           std::to_string(ncol) + " columns");
    }
    for (std::size_t j = 0; j < ncol; ++j) {
      auto f = trim(fields[j]);
      const std::string& col = raw.columns[j].file_name;
      if (f.empty()) throw InputError(src, where(line_no, col), "empty field");
      const std::string_view original = f;
      if (f.front() == '+') f.remove_prefix(1);
      double v = 0.0;
      const auto status = axisid::parse_number(f, v);
      if (status == axisid::NumberStatus::overflow) {
        // Beyond a double, with an exponent (1e400) or without (a 400-digit integer).
        throw InputError(src, where(line_no, col),
                         "value '" + printable(original) + "' is absurdly large (limit |x| <= " +
                             short_number(options.max_abs_value) + ")");
      } else if (status != axisid::NumberStatus::ok) {
        throw InputError(src, where(line_no, col),
                         "non-numeric field '" + printable(original) + "'");
      }
      raw.columns[j].values.push_back(v);
    }
    row_lines.push_back(line_no);
  }
  if (row_lines.empty()) {
    throw InputError(src, raw.header_location, "header only: no data rows");
  }
  raw.locate = [row_lines = std::move(row_lines)](std::size_t row, const std::string& col) {
    return where(row_lines[std::min(row, row_lines.size() - 1)], col);
  };
  return detail::finish_log(std::move(raw), options);
}

}  // namespace axisid::ident
