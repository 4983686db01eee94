// Log reading: dispatch, the checks shared by the CSV and .mat readers, the column map.
#include "axisid/ident/log_io.hpp"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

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
  std::string why;
  if (!options.is_valid(&why)) throw std::invalid_argument("LogReadOptions: " + why);
}

std::vector<std::pair<std::string, std::string>> parse_units(const std::string& spec,
                                                             const std::string& source,
                                                             const std::string& where) {
  std::vector<std::pair<std::string, std::string>> units;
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
      throw InputError(source, where + ", key 'units'",
                       "units item '" + item + "' has no unit (expected 'name unit')");
    }
    const std::string name = item.substr(0, space);
    const std::string unit = trim(item.substr(space));
    for (const auto& [n, u] : units) {
      if (n == name) {
        throw InputError(source, where + ", key 'units'",
                         "duplicate units item for column '" + name + "'");
      }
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
  auto present = [&] {
    std::string s;
    for (const auto& c : raw.columns) s += (s.empty() ? "" : ", ") + c.file_name;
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
                       "mapped column '" + m.column + "' not found (--map " + m.channel + "=" +
                           m.column + "); columns present: " + present());
    }
  }
  for (std::size_t j = 0; j < names.size(); ++j) {
    for (std::size_t k = 0; k < j; ++k) {
      if (names[j] == names[k]) {
        const std::string& mapped = raw.columns[j].file_name != names[j]
                                        ? raw.columns[j].file_name
                                        : raw.columns[k].file_name;
        throw InputError(src, raw.column_where(names[j]),
                         "duplicate column '" + names[j] + "': column '" + mapped +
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
                       "invalid column name '" + names[j] +
                           "' (no spaces, commas, quotes, '#' or '=')");
    }
  }
  if (it == names.size()) {
    throw InputError(src, raw.column_where("t"),
                     "missing time column 't' (columns present: " + present() +
                         "; use --map t=<column>)");
  }
  const std::size_t n = raw.columns[it].values.size();
  for (std::size_t j = 0; j < raw.columns.size(); ++j) {
    if (raw.columns[j].values.size() != n) {  // only reachable from .mat
      throw InputError(src, raw.locate(std::min(n, raw.columns[j].values.size()),
                                       raw.columns[j].file_name),
                       "length " + std::to_string(raw.columns[j].values.size()) +
                           " differs from the length of t (" + std::to_string(n) + ")");
    }
  }
  if (n == 0) throw InputError(src, raw.header_location, "no samples");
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
        throw InputError(
            src, raw.locate(k, tname),
            "irregular sampling: interval " + format_short(dt) + " s differs from the sample "
                "time " + format_short(Ts) + " s by " +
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

bool LogReadOptions::is_valid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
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
      if (column_map[j].channel == m.channel) return fail("channel '" + m.channel + "' mapped twice");
      if (column_map[j].column == m.column) return fail("column '" + m.column + "' mapped twice");
    }
  }
  return true;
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
  std::string why;
  if (!probe.is_valid(&why)) throw std::invalid_argument("--map: " + why);
  return map;
}

Experiment read_log(const std::filesystem::path& path, const LogReadOptions& options) {
  detail::check_options(options);
  auto ext = path.extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  bool is_mat = ext == ".mat";
  if (!is_mat) {
    std::ifstream in(path, std::ios::binary);
    char head[6] = {};
    if (in.read(head, 6) && std::string(head, 6) == "MATLAB") is_mat = true;
  }
  if (is_mat) return read_log_mat(path, options);
  const std::string text = axisid::read_file(path);
  LogReadOptions o = options;
  if (o.experiment_name.empty()) o.experiment_name = path.stem().string();
  return parse_log_csv(text, path.string(), o);
}

DataSet read_logs(const std::vector<std::filesystem::path>& paths,
                  const LogReadOptions& options) {
  DataSet set;
  set.experiments.reserve(paths.size());
  for (const auto& p : paths) set.experiments.push_back(read_log(p, options));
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
