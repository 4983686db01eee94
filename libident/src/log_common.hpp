// Private to libident: the checks shared by the CSV and .mat log readers.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "axisid/ident/log_io.hpp"

namespace axisid::ident::detail {

/// A name read from a file (a .mat variable name) made fit to quote in a one-line message:
/// bytes below 0x20 and 0x7f escaped as \xNN, cut after 60 bytes ("...").
inline std::string printable_name(std::string_view name) {
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (std::size_t k = 0; k < name.size(); ++k) {
    if (k == 60) return out + "...";
    const auto c = static_cast<unsigned char>(name[k]);
    if (c < 0x20 || c == 0x7f) {
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    } else {
      out += static_cast<char>(c);
    }
  }
  return out;
}

/// Most columns (channels) and metadata entries a log may have (CSV columns and `# key:`
/// lines, .mat variables): a log has a handful; this bounds the readers' memory per input byte
/// (docs/reliability.md, "Budgets").
inline constexpr std::size_t kMaxLogColumns = 10000;

/// A column as read from a file, before the column map is applied.
struct RawColumn {
  std::string file_name;  ///< name in the file
  std::string unit;
  std::vector<double> values;
};

/// Where sample `row` (0-based) of column `file_column` is, e.g. "line 12, column 'w'".
using Locator = std::function<std::string(std::size_t row, const std::string& file_column)>;

struct RawLog {
  std::string source;
  std::string name;
  std::vector<RawColumn> columns;
  std::vector<std::pair<std::string, std::string>> metadata;
  std::optional<double> sample_time;
  std::string header_location;  ///< where the column names are ("line 4"; "file" for .mat)
  Locator locate;
  /// Where a column (or variable) is named: "line 4, column 'w'" or "variable 'w'".
  std::function<std::string(const std::string& file_column)> column_where;
};

/// Applies the column map, checks values (finite, not huge), time (present, strictly
/// increasing, regular) and builds the Experiment. Throws InputError.
Experiment finish_log(RawLog raw, const LogReadOptions& options);

/// Parses a units specification "t s, u mA, w rad/s" into (column, unit) pairs; `where` locates
/// it for errors. Throws InputError.
std::vector<std::pair<std::string, std::string>> parse_units(const std::string& spec,
                                                             const std::string& source,
                                                             const std::string& where);

/// Parses the bytes of a MATLAB .mat log (read_log_mat on bytes already read); `name` is the
/// experiment's name. Throws InputError.
Experiment parse_log_mat(std::string_view bytes, const std::string& source, const std::string& name,
                         const LogReadOptions& options);

/// Formats a double with %.17g.
std::string format_double(double v);

/// Throws std::invalid_argument unless the options are valid.
void check_options(const LogReadOptions& options);

}  // namespace axisid::ident::detail
