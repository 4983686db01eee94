// Log reading: dispatch, the checks shared by the CSV and .mat readers, the column map.
#include "axisid/ident/log_io.hpp"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "log_common.hpp"

namespace axisid::ident {

namespace detail {

std::string format_double(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

namespace {

std::string format_short(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

}  // namespace

void check_options(const LogReadOptions& options) {
  if (const std::string why = options.check(); !why.empty()) {
    throw std::invalid_argument("LogReadOptions: " + why);
  }
}

std::vector<std::pair<std::string, std::string>> parse_units(const std::string& spec,
                                                             const std::string& source,
                                                             const std::string& where) {
  std::vector<std::pair<std::string, std::string>> units;
  std::unordered_set<std::string> seen;
  std::size_t start = 0;
  while (start <= spec.size()) {
    auto comma = spec.find(',', start);
    if (comma == std::string::npos) comma = spec.size();
    const std::string item = trim(spec.substr(start, comma - start));
    start = comma + 1;
    if (item.empty()) {
      if (comma == spec.size() && units.empty()) break;
      throw InputError(source, where + ", key 'units'", "empty item in the units list");
    }
    const auto space = item.find_first_of(" \t");
    if (space == std::string::npos) {
      throw InputError(
          source, where + ", key 'units'",
          "units item '" + printable_name(item) + "' has no unit (expected 'name unit')");
    }
    const std::string name = item.substr(0, space);
    const std::string unit = trim(item.substr(space));
    if (!seen.insert(name).second) {
      throw InputError(source, where + ", key 'units'",
                       "duplicate units item for column '" + printable_name(name) + "'");
    }
    units.emplace_back(name, unit);
  }
  return units;
}

Experiment finish_log(RawLog raw, const LogReadOptions& options) {
  const std::string& src = raw.source;
  // Column map: canonical name <- file column.
  std::vector<std::string> names;
  names.reserve(raw.columns.size());
  for (const auto& c : raw.columns) names.push_back(c.file_name);
  auto present = [&] {  // at most 20 names, each cut, so that a refusal stays one short line
    std::string s;
    for (std::size_t j = 0; j < raw.columns.size(); ++j) {
      if (j == 20) return s + ", ... (" + std::to_string(raw.columns.size()) + " columns)";
      s += (s.empty() ? "" : ", ") + printable_name(raw.columns[j].file_name);
    }
    return s;
  };
  for (const auto& m : options.column_map) {
    bool found = false;
    for (std::size_t j = 0; j < raw.columns.size(); ++j) {
      if (raw.columns[j].file_name == m.column) {
        names[j] = m.channel;
        found = true;
      }
    }
    if (!found) {
      throw InputError(src, raw.column_where(m.column),
                       "mapped column '" + printable_name(m.column) + "' not found (--map " +
                           m.channel + "=" + printable_name(m.column) +
                           "); columns present: " + present());
    }
  }
  std::unordered_map<std::string, std::size_t> first_with_name;
  first_with_name.reserve(names.size());
  for (std::size_t j = 0; j < names.size(); ++j) {
    const auto [at, fresh] = first_with_name.emplace(names[j], j);
    if (!fresh) {
      const std::size_t k = at->second;
      {
        const std::string& mapped = raw.columns[j].file_name != names[j] ? raw.columns[j].file_name
                                                                         : raw.columns[k].file_name;
        throw InputError(src, raw.column_where(names[j]),
                         "duplicate column '" + printable_name(names[j]) + "': column '" +
                             printable_name(mapped) +
                             "' is mapped onto a name the file already has");
      }
    }
  }
  std::size_t it = names.size();
  for (std::size_t j = 0; j < names.size(); ++j) {
    if (names[j] == "t") {
      it = j;
    } else if (!is_valid_channel_name(names[j])) {
      throw InputError(src, raw.column_where(raw.columns[j].file_name),
                       "invalid column name '" + printable_name(names[j]) +
                           "' (no spaces, commas, quotes, '#' or '=')");
    }
  }
  if (it == names.size()) {
    throw InputError(
        src, raw.column_where("t"),
        "missing time column 't' (columns present: " + present() + "; use --map t=<column>)");
  }
  const std::size_t n = raw.columns[it].values.size();
  for (std::size_t j = 0; j < raw.columns.size(); ++j) {
    if (raw.columns[j].values.size() != n) {  // only reachable from .mat
      throw InputError(
          src, raw.locate(std::min(n, raw.columns[j].values.size()), raw.columns[j].file_name),
          "length " + std::to_string(raw.columns[j].values.size()) +
              " differs from the length of t (" + std::to_string(n) + ")");
    }
  }
  if (n == 0) throw InputError(src, raw.header_location, "no samples");
  if (n == 1 && raw.sample_time) {
    // Every consumer (simulation, fit, validation) needs an interval: refused here, naming the
    // file, not later as a usage error.
    throw InputError(src, raw.header_location, "a single sample: a log needs at least 2");
  }
  // Values: finite and not absurd, reported in file order (row by row).
  for (std::size_t k = 0; k < n; ++k) {
    for (const auto& c : raw.columns) {
      const double v = c.values[k];
      if (!std::isfinite(v)) {
        throw InputError(src, raw.locate(k, c.file_name), "value is NaN or infinite");
      }
      if (std::abs(v) > options.max_abs_value) {
        throw InputError(src, raw.locate(k, c.file_name),
                         "value " + format_short(v) + " is absurdly large (limit |x| <= " +
                             format_short(options.max_abs_value) + ")");
      }
    }
  }
  const auto& tv = raw.columns[it].values;
  const std::string& tname = raw.columns[it].file_name;
  for (std::size_t k = 1; k < n; ++k) {
    if (!(tv[k] > tv[k - 1])) {
      throw InputError(src, raw.locate(k, tname),
                       "time not strictly increasing: " + format_double(tv[k]) + " s after " +
                           format_double(tv[k - 1]) + " s (" +
                           (tv[k] == tv[k - 1] ? "duplicate" : "decreasing") + " time)");
    }
  }
  double Ts = 0.0;
  if (raw.sample_time) {
    Ts = *raw.sample_time;
  } else if (n >= 2) {
    Ts = (tv[n - 1] - tv[0]) / static_cast<double>(n - 1);
  } else {
    throw InputError(src, raw.header_location,
                     "a single sample: the sample time cannot be derived (give "
                     "'# sample_time: <s>')");
  }
  if (!options.allow_irregular_sampling) {
    for (std::size_t k = 1; k < n; ++k) {
      const double dt = tv[k] - tv[k - 1];
      if (std::abs(dt - Ts) > options.max_relative_jitter * Ts) {
        throw InputError(src, raw.locate(k, tname),
                         "irregular sampling: interval " + format_short(dt) +
                             " s differs from the sample "
                             "time " +
                             format_short(Ts) + " s by " +
                             format_short(100.0 * std::abs(dt - Ts) / Ts) + " % (tolerance " +
                             format_short(100.0 * options.max_relative_jitter) +
                             " %; allow irregular sampling to accept it)");
      }
    }
  }
  if (raw.columns[it].unit != "" && raw.columns[it].unit != "s") {
    throw InputError(src, raw.column_where(tname),
                     "time unit '" + raw.columns[it].unit + "' is not 's'");
  }
  Experiment e(raw.name, src, Eigen::Map<const Eigen::VectorXd>(tv.data(), Eigen::Index(n)), Ts);
  for (std::size_t j = 0; j < raw.columns.size(); ++j) {
    if (j == it) continue;
    auto& c = raw.columns[j];
    e.add_channel(Channel{names[j], c.unit,
                          Eigen::Map<const Eigen::VectorXd>(c.values.data(), Eigen::Index(n))});
  }
  for (auto& [k, v] : raw.metadata) {
    if (k == "units" || k == "sample_time") continue;
    try {
      e.set_metadata(k, v);
    } catch (const std::invalid_argument&) {
      throw InputError(src, "key '" + k + "'", "invalid metadata key or value");
    }
  }
  return e;
}

}  // namespace detail

std::string LogReadOptions::check() const {
  auto fail = [](std::string m) { return m; };
  if (!(max_relative_jitter > 0.0 && max_relative_jitter < 1.0)) {
    return fail("max_relative_jitter must lie in (0, 1)");
  }
  if (!(max_abs_value > 0.0)) return fail("max_abs_value must be positive");
  for (std::size_t i = 0; i < column_map.size(); ++i) {
    const auto& m = column_map[i];
    if (m.channel != "t" && !is_valid_channel_name(m.channel)) {
      return fail("invalid channel name '" + m.channel + "' in the column map");
    }
    if (m.column.empty()) return fail("empty column name in the column map");
    for (std::size_t j = 0; j < i; ++j) {
      if (column_map[j].channel == m.channel)
        return fail("channel '" + m.channel + "' mapped twice");
      if (column_map[j].column == m.column) return fail("column '" + m.column + "' mapped twice");
    }
  }
  return {};
}

std::vector<ColumnMapping> parse_column_map(const std::vector<std::string>& items) {
  std::vector<ColumnMapping> map;
  auto trim = [](std::string s) {
    const auto b = s.find_first_not_of(" \t");
    if (b == std::string::npos) return std::string();
    return s.substr(b, s.find_last_not_of(" \t") - b + 1);
  };
  for (const auto& joined : items) {
    std::size_t start = 0;
    while (start <= joined.size()) {
      auto comma = joined.find(',', start);
      if (comma == std::string::npos) comma = joined.size();
      const std::string item = trim(joined.substr(start, comma - start));
      start = comma + 1;
      const auto eq = item.find('=');
      if (eq == std::string::npos) {
        throw std::invalid_argument("--map: item '" + item + "' is not name=column");
      }
      ColumnMapping m{trim(item.substr(0, eq)), trim(item.substr(eq + 1))};
      if (m.channel.empty() || m.column.empty()) {
        throw std::invalid_argument("--map: item '" + item + "' has an empty side");
      }
      if (m.column.find('=') != std::string::npos) {
        throw std::invalid_argument("--map: item '" + item + "' has more than one '='");
      }
      map.push_back(std::move(m));
    }
  }
  LogReadOptions probe;
  probe.column_map = map;
  if (const std::string why = probe.check(); !why.empty()) {
    throw std::invalid_argument("--map: " + why);
  }
  return map;
}

Experiment read_log(const std::filesystem::path& path, const LogReadOptions& options,
                    std::string* sha256) {
  detail::check_options(options);
  // One read of the bytes (a pipe is read once), then everything works on them: the format
  // sniff, the parse and the provenance hash.
  const std::string bytes = axisid::read_input(path, axisid::limits::log_bytes);
  if (sha256 != nullptr) *sha256 = axisid::sha256_hex(bytes);
  return parse_log(bytes, path, options);
}

Experiment parse_log(std::string_view bytes, const std::filesystem::path& path,
                     const LogReadOptions& options) {
  detail::check_options(options);
  auto ext = path.extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const bool is_mat = ext == ".mat" || bytes.substr(0, 6) == "MATLAB";
  LogReadOptions o = options;
  if (o.experiment_name.empty()) o.experiment_name = path.stem().string();
  if (is_mat) return detail::parse_log_mat(bytes, path.string(), o.experiment_name, o);
  return parse_log_csv(bytes, path.string(), o);
}

DataSet read_logs(const std::vector<std::filesystem::path>& paths, const LogReadOptions& options,
                  std::vector<std::string>* sha256) {
  DataSet set;
  set.experiments.reserve(paths.size());
  if (sha256 != nullptr) sha256->clear();
  for (const auto& p : paths) {
    std::string h;
    set.experiments.push_back(read_log(p, options, sha256 != nullptr ? &h : nullptr));
    if (sha256 != nullptr) sha256->push_back(h);
  }
  return set;
}

std::string format_log_csv(const Experiment& e) {
  std::string out;
  std::string units = "t s";
  for (const auto& c : e.channels()) {
    if (c.unit.find_first_of(",\r\n") != std::string::npos) {
      throw std::invalid_argument("format_log_csv: unit of '" + c.name +
                                  "' contains a comma or line break");
    }
    if (!c.unit.empty()) units += ", " + c.name + " " + c.unit;
  }
  out += "# units: " + units + "\n";
  out += "# sample_time: " + detail::format_double(e.Ts()) + "\n";
  for (const auto& [k, v] : e.metadata()) out += "# " + k + ": " + v + "\n";
  out += "t";
  for (const auto& c : e.channels()) out += "," + c.name;
  out += "\n";
  // Never write what the reader refuses (docs/reliability.md): every value finite and within
  // the reader's default limit (|x| <= 1e12).
  const double limit = LogReadOptions{}.max_abs_value;
  for (Eigen::Index k = 0; k < e.size(); ++k) {
    for (const auto& c : e.channels()) {
      const double v = c.values[k];
      if (!std::isfinite(v) || std::abs(v) > limit) {
        throw axisid::NumericalError(
            "log '" + e.name() + "': channel '" + c.name +
            "' at t = " + detail::format_double(e.t()[k]) + " s is " + detail::format_double(v) +
            (std::isfinite(v) ? ", beyond the log readers' limit |x| <= 1e12" : "") +
            ": not written (the log readers would refuse it)");
      }
    }
  }
  out.reserve(out.size() + static_cast<std::size_t>(e.size()) * (e.channels().size() + 1) * 24);
  for (Eigen::Index k = 0; k < e.size(); ++k) {
    out += detail::format_double(e.t()[k]);
    for (const auto& c : e.channels()) {
      out += ',';
      out += detail::format_double(c.values[k]);
    }
    out += '\n';
  }
  return out;
}

Experiment make_log(const std::vector<LogColumn>& columns, const std::string& source,
                    std::optional<double> sample_time,
                    const std::vector<std::pair<std::string, std::string>>& metadata,
                    const LogReadOptions& options) {
  detail::check_options(options);
  if (sample_time && !(*sample_time > 0.0 && std::isfinite(*sample_time))) {
    throw InputError(source, "key 'sample_time'", "sample time must be a positive finite number");
  }
  detail::RawLog raw;
  raw.source = source;
  raw.name = options.experiment_name.empty() ? source : options.experiment_name;
  raw.sample_time = sample_time;
  raw.metadata = metadata;
  raw.header_location = "";
  raw.column_where = [](const std::string& c) { return "column '" + c + "'"; };
  raw.locate = [](std::size_t row, const std::string& c) {
    return "column '" + c + "', index " + std::to_string(row);
  };
  for (const auto& c : columns) {
    for (const auto& other : raw.columns) {
      if (other.file_name == c.name) {
        throw InputError(source, "column '" + c.name + "'", "duplicate column '" + c.name + "'");
      }
    }
    raw.columns.push_back(
        {c.name, c.unit, std::vector<double>(c.values.data(), c.values.data() + c.values.size())});
  }
  for (const auto& [k, v] : metadata) {
    if (k == "units" || k == "sample_time") {
      throw InputError(source, "key '" + k + "'",
                       "reserved metadata key (give units with the columns and the sample time "
                       "on its own)");
    }
  }
  return detail::finish_log(std::move(raw), options);
}

void write_log_csv(const std::filesystem::path& path, const Experiment& e, bool overwrite) {
  axisid::write_file_atomic(path, format_log_csv(e), overwrite);
}

}  // namespace axisid::ident
