#include "json_input.hpp"

#include <fmt/format.h>

#include <set>
#include <vector>

#include "axisid/axis/errors.hpp"

namespace axisid::json_input {
namespace {

using nlohmann::json;

constexpr std::string_view kBom = "\xEF\xBB\xBF";

bool is_continuation(char c) { return (static_cast<unsigned char>(c) & 0xC0) == 0x80; }

/// Byte offset (0-based) of the first number token spelled `literal` outside strings, or npos.
std::size_t find_number_token(std::string_view text, std::string_view literal) {
  std::size_t k = 0;
  while (k < text.size()) {
    const char c = text[k];
    if (c == '"') {  // skip a string, escapes included
      for (++k; k < text.size() && text[k] != '"'; ++k) {
        if (text[k] == '\\') ++k;
      }
      ++k;
    } else if (c == '-' || (c >= '0' && c <= '9')) {
      const std::size_t b = k;
      while (k < text.size() &&
             (text[k] == '-' || text[k] == '+' || text[k] == '.' || text[k] == 'e' ||
              text[k] == 'E' || (text[k] >= '0' && text[k] <= '9'))) {
        ++k;
      }
      if (text.substr(b, k - b) == literal) return b;
    } else {
      ++k;
    }
  }
  return std::string_view::npos;
}

/// One open object or array while parsing, for duplicate-key detection and key paths.
struct Frame {
  bool array = false;
  std::size_t index = 0;       // array: elements completed so far
  std::string key;             // object: the current key
  std::set<std::string> seen;  // object: keys seen so far
};

std::string key_path(const std::vector<Frame>& stack, std::size_t max_chars) {
  std::string p;
  for (const Frame& f : stack) {
    if (f.array) {
      p += fmt::format("[{}]", f.index);
    } else {
      if (!p.empty()) p += '.';
      p += printable(f.key);
    }
    if (p.size() > max_chars) return p.substr(0, max_chars) + "...";
  }
  return p;
}

/// The SAX pass of parse(): nesting depth and duplicate keys, with key paths for the messages.
/// Syntax errors and number overflows are left to the DOM pass (which reports their position).
class DuplicateChecker : public nlohmann::json_sax<json> {
 public:
  DuplicateChecker(const std::string& source, ParseOptions options)
      : source_(source), options_(options) {}

  bool null() override { return value(); }
  bool boolean(bool) override { return value(); }
  bool number_integer(number_integer_t) override { return value(); }
  bool number_unsigned(number_unsigned_t) override { return value(); }
  bool number_float(number_float_t, const string_t&) override { return value(); }
  bool string(string_t&) override { return value(); }
  bool binary(binary_t&) override { return value(); }
  bool start_object(std::size_t) override { return open(false); }
  bool start_array(std::size_t) override { return open(true); }
  bool end_object() override { return close(); }
  bool end_array() override { return close(); }
  bool key(string_t& k) override {
    depth_check();
    if (!stack_.empty()) {
      Frame& top = stack_.back();
      top.key = k;
      if (!top.seen.insert(top.key).second) {
        const std::string where =
            options_.full_key_paths ? key_path(stack_, 200) : printable(top.key);
        throw InputError(source_, "key '" + where + "'", "duplicate key");
      }
    }
    return true;
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    return false;
  }

 private:
  // The depth rule of nlohmann's callback parser, which this replaces: an event is refused when
  // more than max_depth containers are open around it (before a container's own push).
  void depth_check() const {
    if (static_cast<int>(stack_.size()) > options_.max_depth) {
      throw InputError(source_, stack_.empty() ? "" : "key '" + key_path(stack_, 60) + "'",
                       fmt::format("JSON nested deeper than {} levels", options_.max_depth));
    }
  }
  void completed() {
    if (!stack_.empty() && stack_.back().array) ++stack_.back().index;
  }
  bool value() {
    depth_check();
    completed();
    return true;
  }
  bool open(bool array) {
    depth_check();
    stack_.emplace_back();
    stack_.back().array = array;
    return true;
  }
  bool close() {
    if (!stack_.empty()) stack_.pop_back();
    completed();
    return true;
  }

  const std::string& source_;
  ParseOptions options_;
  std::vector<Frame> stack_;
};

}  // namespace

std::string line_col(std::string_view text, std::size_t byte) {
  std::size_t line = 1, col = 1;
  // `byte` is 1-based (nlohmann: the last character read, the offending one).
  const std::size_t first = text.substr(0, 3) == kBom ? 3 : 0;
  for (std::size_t k = first; k + 1 < byte && k < text.size(); ++k) {
    if (text[k] == '\n') {
      ++line;
      col = 1;
    } else if (!is_continuation(text[k])) {
      ++col;
    }
  }
  return fmt::format("line {}, column {}", line, col);
}

json parse(std::string_view text, const std::string& source, ParseOptions options) {
  const std::string_view body = text.substr(0, 3) == kBom ? text.substr(3) : text;
  if (body.find_first_not_of(" \t\r\n") == std::string_view::npos) {
    throw InputError(source, "", "empty file: not valid JSON");
  }
  // Pass 1, SAX: depth, duplicate keys and key paths (nlohmann's callback parser did this in
  // one pass, but its end_object scans the whole parent container each time: quadratic in an
  // array of objects, 2 s for a 10 MB model file). Pass 2: the DOM, without a callback.
  DuplicateChecker checker(source, options);
  try {
    json::sax_parse(text.begin(), text.end(), &checker);
  } catch (const json::exception&) {
    // reported by pass 2 with its position
  }
  try {
    return json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    throw InputError(source, line_col(text, e.byte), "not valid JSON");
  } catch (const json::out_of_range& e) {
    // "number overflow parsing '<literal>'": locate the literal.
    const std::string what = e.what();
    const auto b = what.find('\''), end = what.rfind('\'');
    const std::string lit =
        b != std::string::npos && end > b ? what.substr(b + 1, end - b - 1) : "";
    const auto at = lit.empty() ? std::string_view::npos : find_number_token(text, lit);
    const std::string shown = lit.size() > 40 ? lit.substr(0, 40) + "..." : lit;
    throw InputError(source, at == std::string_view::npos ? "" : line_col(text, at + 1),
                     fmt::format("number {} is out of range (must be a finite number)", shown));
  }
}

std::string printable(std::string_view text, std::size_t max_chars) {
  std::string out;
  std::size_t chars = 0;
  for (std::size_t k = 0; k < text.size(); ++k) {
    const auto c = static_cast<unsigned char>(text[k]);
    if (!is_continuation(text[k]) && ++chars > max_chars) return out + "...";
    switch (c) {
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20 || c == 0x7F) {
          out += fmt::format("\\u{:04x}", c);
        } else {
          out += text[k];
        }
    }
  }
  return out;
}

std::string describe(const json& value) {
  if (value.is_array()) return "an array";
  if (value.is_object()) return "an object";
  if (value.is_string()) {
    const auto& s = value.get_ref<const std::string&>();
    if (s.size() <= 40) return json(s).dump();
    std::size_t cut = 40;
    while (cut > 0 && is_continuation(s[cut])) --cut;  // at a character boundary
    return json(s.substr(0, cut)).dump() + "...";
  }
  return value.dump();  // number, boolean, null, discarded
}

}  // namespace axisid::json_input
