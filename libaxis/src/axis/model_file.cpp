#include "axisid/axis/model_file.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "json_input.hpp"

namespace axisid::axis {
namespace {

using nlohmann::json;

struct Ctx {
  const std::string& source;
  // Keys and names quoted from the file are escaped (a key with a line break would otherwise
  // make the refusal span lines) and keys cut at 60 characters, as the other JSON readers do.
  [[noreturn]] void fail(const std::string& key, const std::string& problem) const {
    throw InputError(source, key.empty() ? "" : fmt::format("key '{}'", json_input::printable(key)),
                     json_input::printable(problem, 2000));
  }
  double number(const json& j, const std::string& key) const {
    if (!j.is_number()) fail(key, fmt::format("must be a number (got {})", j.type_name()));
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(key, "must be a finite number");
    return v;
  }
  std::string string(const json& j, const std::string& key) const {
    if (!j.is_string()) fail(key, fmt::format("must be a string (got {})", j.type_name()));
    return j.get<std::string>();
  }
  const json& object(const json& j, const std::string& key) const {
    if (!j.is_object()) fail(key, fmt::format("must be an object (got {})", j.type_name()));
    return j;
  }
  std::array<double, 2> pair(const json& j, const std::string& key) const {
    if (!j.is_array() || j.size() != 2) fail(key, "must be an array of two numbers [lo, hi]");
    std::array<double, 2> r{number(j[0], key + "[0]"), number(j[1], key + "[1]")};
    if (!(r[0] <= r[1]))
      fail(key, fmt::format("lower bound {} exceeds upper bound {}", r[0], r[1]));
    return r;
  }
};

/// The shared strict JSON reader (json_input.hpp): duplicate keys, nesting deeper than 64 levels,
/// numbers beyond a double, empty text refused. Duplicate keys are named by the key alone.
json parse_json(std::string_view text, const std::string& source) {
  return json_input::parse(text, source, {.max_depth = 64, .full_key_paths = false});
}

template <typename F>
auto wrap(const Ctx& c, const std::string& key, F&& f) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    c.fail(key, e.what());
  }
}

Param param_key(const Ctx& c, const std::string& name, const std::string& key,
                const AxisStructure& s) {
  const auto p = parse_parameter(name);
  if (!p)
    c.fail(key, fmt::format("unknown parameter '{}' (valid: {})", name, parameter_names_list()));
  const auto used = structure_parameters(s);
  if (*p != Param::i_max && std::find(used.begin(), used.end(), *p) == used.end()) {
    std::string names;
    for (Param q : used) names += (names.empty() ? "" : ", ") + std::string(parameter_name(q));
    c.fail(key,
           fmt::format("parameter '{}' is not used by this structure (it uses: {})", name, names));
  }
  return *p;
}

ControllerConfig parse_controller(const Ctx& c, const json& j) {
  c.object(j, "controller");
  ControllerConfig cfg;
  static const char* kKnown[] = {"type",
                                 "Ts",
                                 "kp",
                                 "ki",
                                 "kpos",
                                 "kv",
                                 "u_max",
                                 "w_max",
                                 "encoder_counts_per_rev",
                                 "encoder_resolution",
                                 "velocity_estimate",
                                 "velocity_filter_hz"};
  for (const auto& [k, v] : j.items()) {
    if (std::find(std::begin(kKnown), std::end(kKnown), k) == std::end(kKnown)) {
      c.fail("controller." + k,
             "unknown controller key (valid: type, Ts, kp, ki, kpos, kv, "
             "u_max, w_max, encoder_counts_per_rev, encoder_resolution, "
             "velocity_estimate, velocity_filter_hz)");
    }
  }
  if (!j.contains("type")) c.fail("controller.type", "missing");
  cfg.type = wrap(c, "controller.type", [&] {
    return parse_enum<ControllerType>(c.string(j["type"], "controller.type"));
  });
  const auto required = [&]() -> std::vector<const char*> {
    switch (cfg.type) {
      case ControllerType::none: return {};
      case ControllerType::velocity_pi: return {"Ts", "kp", "ki"};
      case ControllerType::position_p_velocity_pi: return {"Ts", "kpos", "kp", "ki"};
      case ControllerType::cascade_p_pd: return {"Ts", "kp", "kv"};
    }
    return {};
  }();
  for (const char* k : required) {
    if (!j.contains(k)) {
      c.fail(std::string("controller.") + k,
             fmt::format("missing (a {} controller needs {})", to_string(cfg.type),
                         fmt::join(required, ", ")));
    }
  }
  auto num = [&](const char* k, double& out) {
    if (j.contains(k)) out = c.number(j[k], std::string("controller.") + k);
  };
  num("Ts", cfg.Ts);
  num("kp", cfg.kp);
  num("ki", cfg.ki);
  num("kpos", cfg.kpos);
  num("kv", cfg.kv);
  num("u_max", cfg.u_max);
  num("w_max", cfg.w_max);
  num("velocity_filter_hz", cfg.sensor.velocity_filter_hz);
  num("encoder_resolution", cfg.sensor.resolution);
  if (j.contains("encoder_counts_per_rev")) {
    const double n = c.number(j["encoder_counts_per_rev"], "controller.encoder_counts_per_rev");
    if (!(n > 0)) c.fail("controller.encoder_counts_per_rev", "must be > 0");
    cfg.sensor.resolution = 2 * std::numbers::pi / n;
  }
  if (j.contains("velocity_estimate")) {
    cfg.sensor.velocity = wrap(c, "controller.velocity_estimate", [&] {
      return parse_enum<VelocityEstimate>(
          c.string(j["velocity_estimate"], "controller.velocity_estimate"));
    });
  }
  if (auto msg = cfg.check(); !msg.empty()) c.fail("controller", msg);
  return cfg;
}

// ---- The provenance and fit records -----------------------------------------------------------
// Keys the records name are read into typed fields and checked; other keys of the `provenance`,
// `provenance.options` and `fit` objects are kept as compact JSON text. The small fixed-shape
// entries (a file with its hash, the weights, one log's initial state) take their keys only.

/// Refuses keys of `j` outside `known` (fixed-shape entries).
void only_keys(const Ctx& c, const json& j, const std::string& key,
               std::initializer_list<const char*> known) {
  for (const auto& [k, v] : j.items()) {
    const std::string& name = k;  // clang 14 (the fuzz build) cannot capture a binding
    if (std::find_if(known.begin(), known.end(), [&](const char* n) { return name == n; }) ==
        known.end()) {
      std::string list;
      for (const char* n : known) list += (list.empty() ? "" : ", ") + std::string(n);
      c.fail(key + "." + k, fmt::format("unknown key (valid: {})", list));
    }
  }
}

const json& member(const Ctx& c, const json& j, const std::string& key, const char* name) {
  if (!j.contains(name)) c.fail(key + "." + name, "missing");
  return j[name];
}

bool boolean(const Ctx& c, const json& j, const std::string& key) {
  if (!j.is_boolean()) c.fail(key, fmt::format("must be true or false (got {})", j.type_name()));
  return j.get<bool>();
}

/// A count: a whole number in [0, INT_MAX].
int count(const Ctx& c, const json& j, const std::string& key) {
  if (!j.is_number_integer() ||
      (j.is_number_unsigned() && j.get<std::uint64_t>() > std::numeric_limits<int>::max()) ||
      (!j.is_number_unsigned() && j.get<std::int64_t>() < 0)) {
    c.fail(key, fmt::format("must be a whole number in [0, {}] (got {})",
                            std::numeric_limits<int>::max(), json_input::describe(j)));
  }
  return static_cast<int>(j.get<std::int64_t>());
}

/// A number, or null: the writer's rendering of a value that is not finite (read as NaN).
double number_or_null(const Ctx& c, const json& j, const std::string& key) {
  if (j.is_null()) return std::numeric_limits<double>::quiet_NaN();
  if (!j.is_number()) {
    c.fail(key, fmt::format("must be a number or null (got {})", j.type_name()));
  }
  return j.get<double>();
}

std::vector<std::string> strings(const Ctx& c, const json& j, const std::string& key) {
  if (!j.is_array())
    c.fail(key, fmt::format("must be an array of strings (got {})", j.type_name()));
  std::vector<std::string> out;
  for (std::size_t n = 0; n < j.size(); ++n)
    out.push_back(c.string(j[n], fmt::format("{}[{}]", key, n)));
  return out;
}

InputFileRecord input_file(const Ctx& c, const json& j, const std::string& key) {
  c.object(j, key);
  only_keys(c, j, key, {"path", "sha256"});
  InputFileRecord r;
  r.path = c.string(member(c, j, key, "path"), key + ".path");
  r.sha256 = c.string(member(c, j, key, "sha256"), key + ".sha256");
  if (r.sha256.size() != 64 || !std::all_of(r.sha256.begin(), r.sha256.end(), [](unsigned char ch) {
        return std::isxdigit(ch) != 0;
      })) {
    c.fail(key + ".sha256", fmt::format("must be a SHA-256: 64 hexadecimal digits (got {})",
                                        json_input::describe(j["sha256"])));
  }
  return r;
}

/// "YYYY-MM-DDTHH:MM:SSZ", the form `axisid fit` writes.
bool utc_date(const std::string& d) {
  if (d.size() != 20) return false;
  for (std::size_t k = 0; k < d.size(); ++k) {
    const char want = k == 4 || k == 7     ? '-'
                      : k == 10            ? 'T'
                      : k == 13 || k == 16 ? ':'
                      : k == 19            ? 'Z'
                                           : '0';
    if (want == '0' ? !std::isdigit(static_cast<unsigned char>(d[k])) : d[k] != want) return false;
  }
  return true;
}

FitOptionsRecord parse_fit_options(const Ctx& c, const json& j) {
  const std::string key = "provenance.options";
  c.object(j, key);
  FitOptionsRecord o;
  for (const auto& [k, v] : j.items()) {
    const std::string kk = key + "." + k;
    if (k == "global") o.global = c.string(v, kk);
    else if (k == "global_search") o.global_search = c.string(v, kk);
    else if (k == "local") o.local = c.string(v, kk);
    else if (k == "global_max_evaluations") o.global_max_evaluations = count(c, v, kk);
    else if (k == "local_max_evaluations") o.local_max_evaluations = count(c, v, kk);
    else if (k == "max_iterations") o.max_iterations = count(c, v, kk);
    else if (k == "multistart") o.multistart = count(c, v, kk);
    else if (k == "threads") o.threads = count(c, v, kk);
    else if (k == "dispersion_starts") o.dispersion_starts = count(c, v, kk);
    else if (k == "good_fit_cost") o.good_fit_cost = c.number(v, kk);
    else if (k == "staged") o.staged = boolean(c, v, kk);
    else if (k == "initial_state") o.initial_state = c.string(v, kk);
    else if (k == "integrator") {
      const json& value = v;  // clang 14 (the fuzz build) cannot capture a binding
      o.integrator = wrap(c, kk, [&] { return parse_enum<IntegratorKind>(c.string(value, kk)); });
    } else if (k == "seed") {
      if (!v.is_number_unsigned()) {
        c.fail(kk, fmt::format("must be a whole number >= 0 (got {})", json_input::describe(v)));
      }
      o.seed = v.get<std::uint64_t>();
    } else if (k == "weights") {
      c.object(v, kk);
      only_keys(c, v, kk, {"u", "i", "w", "q"});
      ChannelWeights w;
      w.u = c.number(member(c, v, kk, "u"), kk + ".u");
      w.i = c.number(member(c, v, kk, "i"), kk + ".i");
      w.w = c.number(member(c, v, kk, "w"), kk + ".w");
      w.q = c.number(member(c, v, kk, "q"), kk + ".q");
      o.weights = w;
    } else if (k == "map") o.map = strings(c, v, kk);
    else if (k == "fix") o.fix = strings(c, v, kk);
    else o.other[k] = v.dump();
  }
  return o;
}

Provenance parse_provenance(const Ctx& c, const json& j) {
  c.object(j, "provenance");
  Provenance p;
  for (const auto& [k, v] : j.items()) {
    const std::string kk = "provenance." + k;
    if (k == "tool") p.tool = c.string(v, kk);
    else if (k == "version") p.version = c.string(v, kk);
    else if (k == "date") {
      p.date = c.string(v, kk);
      if (!utc_date(*p.date)) {
        c.fail(kk, fmt::format("must be a UTC date YYYY-MM-DDTHH:MM:SSZ (got {})",
                               json_input::describe(v)));
      }
    } else if (k == "command") p.command = c.string(v, kk);
    else if (k == "template") p.template_file = input_file(c, v, kk);
    else if (k == "logs") {
      if (!v.is_array())
        c.fail(kk, fmt::format("must be an array of {{path, sha256}} (got {})", v.type_name()));
      p.logs.emplace();
      for (std::size_t n = 0; n < v.size(); ++n) {
        p.logs->push_back(input_file(c, v[n], fmt::format("{}[{}]", kk, n)));
      }
    } else if (k == "options") p.options = parse_fit_options(c, v);
    else p.other[k] = v.dump();
  }
  return p;
}

FitRecord parse_fit_record(const Ctx& c, const json& j, const AxisStructure& s) {
  c.object(j, "fit");
  FitRecord f;
  for (const auto& [k, v] : j.items()) {
    const std::string kk = "fit." + k;
    if (k == "cost") f.cost = number_or_null(c, v, kk);
    else if (k == "initial_cost") f.initial_cost = number_or_null(c, v, kk);
    else if (k == "evaluations") f.evaluations = count(c, v, kk);
    else if (k == "seconds") {
      f.seconds = c.number(v, kk);
      if (*f.seconds < 0) c.fail(kk, "must be >= 0");
    } else if (k == "converged") f.converged = boolean(c, v, kk);
    else if (k == "termination") f.termination = c.string(v, kk);
    else if (k == "warnings") f.warnings = strings(c, v, kk);
    else if (k == "free_parameters") {
      if (!v.is_array())
        c.fail(kk, fmt::format("must be an array of parameter names (got {})", v.type_name()));
      f.free_parameters.emplace();
      for (std::size_t n = 0; n < v.size(); ++n) {
        const std::string kn = fmt::format("{}[{}]", kk, n);
        const Param p = param_key(c, c.string(v[n], kn), kn, s);
        if (std::find(f.free_parameters->begin(), f.free_parameters->end(), p) !=
            f.free_parameters->end()) {
          c.fail(kn, fmt::format("'{}' is listed twice", parameter_name(p)));
        }
        f.free_parameters->push_back(p);
      }
    } else if (k == "initial_states") {
      if (!v.is_array())
        c.fail(kk, fmt::format("must be an array of {{log, q, w}} (got {})", v.type_name()));
      f.initial_states.emplace();
      for (std::size_t n = 0; n < v.size(); ++n) {
        const std::string kn = fmt::format("{}[{}]", kk, n);
        c.object(v[n], kn);
        only_keys(c, v[n], kn, {"log", "q", "w"});
        LogInitialState e;
        e.log = c.string(member(c, v[n], kn, "log"), kn + ".log");
        e.state.q = c.number(member(c, v[n], kn, "q"), kn + ".q");
        e.state.w = c.number(member(c, v[n], kn, "w"), kn + ".w");
        f.initial_states->push_back(e);
      }
    } else if (k == "correlation") {
      if (!v.is_array())
        c.fail(kk, fmt::format("must be an array of rows (got {})", v.type_name()));
      f.correlation.emplace();
      for (std::size_t a = 0; a < v.size(); ++a) {
        const std::string ka = fmt::format("{}[{}]", kk, a);
        if (!v[a].is_array() || v[a].size() != v.size()) {
          c.fail(ka, fmt::format("must be a row of {} numbers (the matrix is square)", v.size()));
        }
        std::vector<double> row;
        for (std::size_t b = 0; b < v[a].size(); ++b) {
          row.push_back(number_or_null(c, v[a][b], fmt::format("{}[{}]", ka, b)));
        }
        f.correlation->push_back(std::move(row));
      }
    } else f.other[k] = v.dump();
  }
  if (f.free_parameters && f.correlation && f.correlation->size() != f.free_parameters->size()) {
    c.fail("fit.correlation", fmt::format("has {} rows but fit.free_parameters lists {} parameters",
                                          f.correlation->size(), f.free_parameters->size()));
  }
  return f;
}

json other_value(const std::string& key, const std::string& text) {
  try {
    return json::parse(text);
  } catch (const json::exception&) {
    throw std::invalid_argument(
        fmt::format("model file: the value of '{}' is not JSON text", json_input::printable(key)));
  }
}

json to_json(const InputFileRecord& r) { return {{"path", r.path}, {"sha256", r.sha256}}; }

json to_json(const FitOptionsRecord& o) {
  json j = json::object();
  for (const auto& [k, v] : o.other) j[k] = other_value("provenance.options." + k, v);
  if (o.global) j["global"] = *o.global;
  if (o.global_search) j["global_search"] = *o.global_search;
  if (o.local) j["local"] = *o.local;
  if (o.global_max_evaluations) j["global_max_evaluations"] = *o.global_max_evaluations;
  if (o.local_max_evaluations) j["local_max_evaluations"] = *o.local_max_evaluations;
  if (o.max_iterations) j["max_iterations"] = *o.max_iterations;
  if (o.multistart) j["multistart"] = *o.multistart;
  if (o.threads) j["threads"] = *o.threads;
  if (o.good_fit_cost) j["good_fit_cost"] = *o.good_fit_cost;
  if (o.dispersion_starts) j["dispersion_starts"] = *o.dispersion_starts;
  if (o.staged) j["staged"] = *o.staged;
  if (o.initial_state) j["initial_state"] = *o.initial_state;
  if (o.integrator) j["integrator"] = std::string(to_string(*o.integrator));
  if (o.seed) j["seed"] = *o.seed;
  if (o.weights) {
    j["weights"] = {
        {"u", o.weights->u}, {"i", o.weights->i}, {"w", o.weights->w}, {"q", o.weights->q}};
  }
  if (o.map) j["map"] = *o.map;
  if (o.fix) j["fix"] = *o.fix;
  return j;
}

json to_json(const Provenance& p) {
  json j = json::object();
  for (const auto& [k, v] : p.other) j[k] = other_value("provenance." + k, v);
  if (p.tool) j["tool"] = *p.tool;
  if (p.version) j["version"] = *p.version;
  if (p.date) j["date"] = *p.date;
  if (p.command) j["command"] = *p.command;
  if (p.template_file) j["template"] = to_json(*p.template_file);
  if (p.logs) {
    j["logs"] = json::array();
    for (const auto& l : *p.logs) j["logs"].push_back(to_json(l));
  }
  if (p.options) j["options"] = to_json(*p.options);
  return j;
}

json to_json(const FitRecord& f) {
  json j = json::object();
  for (const auto& [k, v] : f.other) j[k] = other_value("fit." + k, v);
  if (f.cost) j["cost"] = *f.cost;  // NaN and infinities become null
  if (f.initial_cost) j["initial_cost"] = *f.initial_cost;
  if (f.evaluations) j["evaluations"] = *f.evaluations;
  if (f.seconds) j["seconds"] = *f.seconds;
  if (f.converged) j["converged"] = *f.converged;
  if (f.termination) j["termination"] = *f.termination;
  if (f.warnings) j["warnings"] = *f.warnings;
  if (f.free_parameters) {
    j["free_parameters"] = json::array();
    for (Param p : *f.free_parameters)
      j["free_parameters"].push_back(std::string(parameter_name(p)));
  }
  if (f.initial_states) {
    j["initial_states"] = json::array();
    for (const auto& e : *f.initial_states) {
      j["initial_states"].push_back({{"log", e.log}, {"q", e.state.q}, {"w", e.state.w}});
    }
  }
  if (f.correlation) j["correlation"] = *f.correlation;
  return j;
}

}  // namespace

ModelFile parse_model_file(std::string_view text, const std::string& source, bool partial) {
  const Ctx c{source};
  const json j = parse_json(text, source);
  c.object(j, "");
  static const char* kTop[] = {"structure",     "parameters", "std",        "ci95",
                               "fixed",         "bounds",     "controller", "units",
                               "initial_state", "provenance", "fit"};
  for (const auto& [k, v] : j.items()) {
    if (std::find(std::begin(kTop), std::end(kTop), k) == std::end(kTop)) {
      c.fail(k,
             "unknown top-level key (valid: structure, parameters, std, ci95, fixed, bounds, "
             "controller, units, initial_state, provenance, fit)");
    }
  }
  if (!j.contains("structure")) c.fail("structure", "missing");
  const json& js = c.object(j["structure"], "structure");
  AxisStructure s;
  for (const auto& [k, v] : js.items()) {
    if (k != "electronic" && k != "nonlinearity" && k != "mechanics") {
      c.fail("structure." + k, "unknown key (valid: electronic, nonlinearity, mechanics)");
    }
  }
  if (js.contains("electronic")) {
    s.electronic = wrap(c, "structure.electronic", [&] {
      return parse_enum<Electronic>(c.string(js["electronic"], "structure.electronic"));
    });
  }
  if (js.contains("nonlinearity")) {
    s.nonlinearity = wrap(c, "structure.nonlinearity", [&] {
      return parse_enum<Nonlinearity>(c.string(js["nonlinearity"], "structure.nonlinearity"));
    });
  }
  if (js.contains("mechanics")) {
    s.mechanics = wrap(c, "structure.mechanics", [&] {
      return parse_enum<Mechanics>(c.string(js["mechanics"], "structure.mechanics"));
    });
  }
  ModelFile f;
  f.model = AxisModel(s);
  if (j.contains("parameters")) {
    for (const auto& [k, v] : c.object(j["parameters"], "parameters").items()) {
      const std::string key = "parameters." + k;
      const Param p = param_key(c, k, key, s);
      if (p == Param::i_max && v.is_null()) continue;  // null: no saturation
      f.model.set(p, c.number(v, key));
      f.record(p).given = true;
    }
  }
  if (!partial) {
    for (Param p : structure_parameters(s)) {
      if (!f.record(p).given) {
        c.fail(fmt::format("parameters.{}", parameter_name(p)),
               "missing (every parameter of the structure needs a value)");
      }
    }
  }
  if (auto msg = f.model.check(); !msg.empty()) {
    const auto q = msg.find('\'');
    std::string key = msg.rfind("parameter '", 0) == 0 ? "parameters" : "structure";
    if (key == "parameters" && q != std::string::npos) {
      // append(), not `"." + substr(...)`: GCC 12 warns -Wrestrict on the latter once inlined
      // here (a false positive, GCC bug 105329).
      key.append(".").append(msg, q + 1, msg.find('\'', q + 1) - q - 1);
    }
    c.fail(key, msg);
  }
  if (j.contains("std")) {
    for (const auto& [k, v] : c.object(j["std"], "std").items()) {
      const Param p = param_key(c, k, "std." + k, s);
      const double sd = c.number(v, "std." + k);
      if (sd < 0) c.fail("std." + k, "must be >= 0");
      f.record(p).std = sd;
    }
  }
  if (j.contains("ci95")) {
    for (const auto& [k, v] : c.object(j["ci95"], "ci95").items()) {
      f.record(param_key(c, k, "ci95." + k, s)).ci95 = c.pair(v, "ci95." + k);
    }
  }
  if (j.contains("bounds")) {
    for (const auto& [k, v] : c.object(j["bounds"], "bounds").items()) {
      const Param p = param_key(c, k, "bounds." + k, s);
      const auto b = c.pair(v, "bounds." + k);
      // Both ends must be valid values of the parameter (a fit moves anywhere in between).
      for (int e = 0; e < 2; ++e) {
        AxisModel probe = f.model;
        probe.set(p, b[e]);
        if (auto msg = probe.check(); !msg.empty()) c.fail(fmt::format("bounds.{}[{}]", k, e), msg);
      }
      if ((p == Param::K || p == Param::k) && b[0] < 0 && b[1] > 0) {
        c.fail("bounds." + k, fmt::format("[{}, {}] includes 0, where '{}' is invalid (it must be "
                                          "nonzero)",
                                          b[0], b[1], k));
      }
      f.record(p).bounds = b;
    }
  }
  if (j.contains("fixed")) {
    const json& jf = j["fixed"];
    if (!jf.is_array()) c.fail("fixed", "must be an array of parameter names");
    for (std::size_t n = 0; n < jf.size(); ++n) {
      const std::string key = fmt::format("fixed[{}]", n);
      const Param p = param_key(c, c.string(jf[n], key), key, s);
      if (!f.record(p).given) {
        c.fail(key, fmt::format("'{}' is fixed but has no value in \"parameters\" (a fixed "
                                "parameter needs its value)",
                                parameter_name(p)));
      }
      f.record(p).fixed = true;
    }
  }
  if (j.contains("controller") && !j["controller"].is_null()) {
    f.controller = parse_controller(c, j["controller"]);
  }
  if (j.contains("units")) {
    const json& ju = c.object(j["units"], "units");
    for (const auto& [k, v] : ju.items()) {
      std::string* dst = k == "u"   ? &f.units.u
                         : k == "i" ? &f.units.i
                         : k == "w" ? &f.units.w
                         : k == "q" ? &f.units.q
                                    : nullptr;
      if (!dst) c.fail("units." + k, "unknown signal (valid: u, i, w, q)");
      *dst = c.string(v, "units." + k);
      if (dst->find_first_of(",\r\n") != std::string::npos) {
        c.fail("units." + k, "a unit must not contain a comma or a line break");
      }
    }
  }
  if (j.contains("initial_state")) {
    const json& ji = c.object(j["initial_state"], "initial_state");
    InitialState x0;
    for (const auto& [k, v] : ji.items()) {
      if (k == "q") x0.q = c.number(v, "initial_state.q");
      else if (k == "w") x0.w = c.number(v, "initial_state.w");
      else c.fail("initial_state." + k, "unknown state (valid: q, w)");
    }
    f.initial_state = x0;
  }
  if (j.contains("provenance")) f.provenance = parse_provenance(c, j["provenance"]);
  if (j.contains("fit")) f.fit = parse_fit_record(c, j["fit"], s);
  return f;
}

ModelFile load_model_file(const std::filesystem::path& path, bool partial) {
  return parse_model_file(read_input(path, limits::json_bytes), path.string(), partial);
}

std::string format_model_file(const ModelFile& f) {
  json j = json::object();
  const auto& s = f.model.structure();
  j["structure"] = {{"electronic", std::string(to_string(s.electronic))},
                    {"nonlinearity", std::string(to_string(s.nonlinearity))},
                    {"mechanics", std::string(to_string(s.mechanics))}};
  json params = json::object(), stds = json::object(), ci = json::object(), bounds = json::object(),
       fixed = json::array();
  auto list = structure_parameters(s);
  if (std::isfinite(f.model[Param::i_max])) list.push_back(Param::i_max);
  for (Param p : list) {
    const std::string name(parameter_name(p));
    params[name] = f.model[p];
    const auto& r = f.record(p);
    if (r.std) stds[name] = *r.std;
    if (r.ci95) ci[name] = {(*r.ci95)[0], (*r.ci95)[1]};
    if (r.bounds) bounds[name] = {(*r.bounds)[0], (*r.bounds)[1]};
    if (r.fixed) fixed.push_back(name);
  }
  j["parameters"] = params;
  if (!stds.empty()) j["std"] = stds;
  if (!ci.empty()) j["ci95"] = ci;
  if (!bounds.empty()) j["bounds"] = bounds;
  if (!fixed.empty()) j["fixed"] = fixed;
  if (f.controller) {
    const auto& c = *f.controller;
    json jc = {{"type", std::string(to_string(c.type))}, {"Ts", c.Ts}};
    switch (c.type) {
      case ControllerType::none: break;
      case ControllerType::velocity_pi:
        jc["kp"] = c.kp;
        jc["ki"] = c.ki;
        break;
      case ControllerType::position_p_velocity_pi:
        jc["kpos"] = c.kpos;
        jc["kp"] = c.kp;
        jc["ki"] = c.ki;
        if (std::isfinite(c.w_max)) jc["w_max"] = c.w_max;
        break;
      case ControllerType::cascade_p_pd:
        jc["kp"] = c.kp;
        jc["kv"] = c.kv;
        break;
    }
    if (std::isfinite(c.u_max)) jc["u_max"] = c.u_max;
    if (c.sensor.resolution > 0) jc["encoder_resolution"] = c.sensor.resolution;
    jc["velocity_estimate"] = std::string(to_string(c.sensor.velocity));
    if (c.sensor.velocity_filter_hz > 0) jc["velocity_filter_hz"] = c.sensor.velocity_filter_hz;
    j["controller"] = jc;
  }
  j["units"] = {{"u", f.units.u}, {"i", f.units.i}, {"w", f.units.w}, {"q", f.units.q}};
  if (f.initial_state) j["initial_state"] = {{"q", f.initial_state->q}, {"w", f.initial_state->w}};
  if (f.fit) j["fit"] = to_json(*f.fit);
  if (f.provenance) j["provenance"] = to_json(*f.provenance);
  return j.dump(2) + "\n";
}

}  // namespace axisid::axis
