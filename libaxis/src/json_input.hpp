/// @file
/// Private to libaxis: reading JSON input files (model, geometry and scenario files) strictly.
/// nlohmann::json accepts, or cannot survive, things an input file must not hold; parse()
/// refuses them with an axisid::InputError naming the file, where (line and column, or the
/// key path) and the problem (docs/reliability.md, "Messages"):
///   * empty text (or only a UTF-8 BOM and white space), syntax errors, NaN/Infinity literals,
///     invalid UTF-8, trailing text: "line N, column M: not valid JSON";
///   * duplicate keys in one object (nlohmann silently keeps the last one);
///   * nesting deeper than max_depth (the serialiser and many readers recurse);
///   * numbers beyond the range of a double, e.g. 1e400 (nlohmann throws out_of_range).
/// A UTF-8 BOM, CRLF line ends and any key order are accepted.
#pragma once

#include <nlohmann/json.hpp>

#include <cstddef>
#include <string>
#include <string_view>

namespace axisid::json_input {

struct ParseOptions {
  int max_depth = 64;  ///< deepest nesting of objects and arrays accepted
  /// Duplicate keys are reported with their full key path (`arm.motions[0].duration`); false:
  /// with the key alone (the model file's historical message).
  bool full_key_paths = true;
};

/// "line N, column M" of the 1-based byte position `byte` (the offending character): lines
/// counted from 1, columns in characters (UTF-8 continuation bytes and a leading BOM not counted).
std::string line_col(std::string_view text, std::size_t byte);

/// Parses `text`, one JSON value. @throws axisid::InputError naming `source` as described above.
nlohmann::json parse(std::string_view text, const std::string& source, ParseOptions options = {});

/// A short description of a value for messages: a number, string, boolean or null as it is
/// written (long text cut at 40 characters), an array or object as "an array" / "an object".
/// Never dumps a whole (possibly huge or deeply nested) value.
std::string describe(const nlohmann::json& value);

/// Text from the file (a key, a name) made fit to quote in a one-line message: control
/// characters escaped as in JSON (\n, \t, \u0001), cut after `max_chars` characters ("...").
std::string printable(std::string_view text, std::size_t max_chars = 60);

}  // namespace axisid::json_input
