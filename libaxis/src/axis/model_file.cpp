#include "axisid/axis/model_file.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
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
    throw InputError(source,
                     key.empty() ? "" : fmt::format("key '{}'", json_input::printable(key)),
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
    if (!(r[0] <= r[1])) fail(key, fmt::format("lower bound {} exceeds upper bound {}", r[0], r[1]));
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
  if (!p) c.fail(key, fmt::format("unknown parameter '{}' (valid: {})", name, parameter_names_list()));
  const auto used = structure_parameters(s);
  if (*p != Param::i_max && std::find(used.begin(), used.end(), *p) == used.end()) {
    std::string names;
    for (Param q : used) names += (names.empty() ? "" : ", ") + std::string(parameter_name(q));
    c.fail(key, fmt::format("parameter '{}' is not used by this structure (it uses: {})", name,
                            names));
  }
  return *p;
}

ControllerConfig parse_controller(const Ctx& c, const json& j) {
  c.object(j, "controller");
  ControllerConfig cfg;
  static const char* kKnown[] = {"type", "Ts", "kp", "ki", "kpos", "kv", "u_max", "w_max",
                                 "encoder_counts_per_rev", "encoder_resolution",
                                 "velocity_estimate", "velocity_filter_hz"};
  for (const auto& [k, v] : j.items()) {
    if (std::find(std::begin(kKnown), std::end(kKnown), k) == std::end(kKnown)) {
      c.fail("controller." + k, "unknown controller key (valid: type, Ts, kp, ki, kpos, kv, "
                                "u_max, w_max, encoder_counts_per_rev, encoder_resolution, "
                                "velocity_estimate, velocity_filter_hz)");
    }
  }
  if (!j.contains("type")) c.fail("controller.type", "missing");
  cfg.type = wrap(c, "controller.type",
                  [&] { return parse_enum<ControllerType>(c.string(j["type"], "controller.type")); });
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
      return parse_enum<VelocityEstimate>(c.string(j["velocity_estimate"], "controller.velocity_estimate"));
    });
  }
  if (auto msg = cfg.check(); !msg.empty()) c.fail("controller", msg);
  return cfg;
}

}  // namespace

ModelFile parse_model_file(std::string_view text, const std::string& source, bool partial) {
  const Ctx c{source};
  const json j = parse_json(text, source);
  c.object(j, "");
  static const char* kTop[] = {"structure", "parameters", "std", "ci95", "fixed", "bounds",
                               "controller", "units", "initial_state", "provenance", "fit"};
  for (const auto& [k, v] : j.items()) {
    if (std::find(std::begin(kTop), std::end(kTop), k) == std::end(kTop)) {
      c.fail(k, "unknown top-level key (valid: structure, parameters, std, ci95, fixed, bounds, "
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
      key += "." + msg.substr(q + 1, msg.find('\'', q + 1) - q - 1);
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
                                          "nonzero)", b[0], b[1], k));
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
                                "parameter needs its value)", parameter_name(p)));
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
      std::string* dst = k == "u" ? &f.units.u : k == "i" ? &f.units.i : k == "w" ? &f.units.w
                         : k == "q" ? &f.units.q : nullptr;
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
  if (j.contains("provenance")) f.provenance_json = c.object(j["provenance"], "provenance").dump();
  if (j.contains("fit")) f.fit_json = c.object(j["fit"], "fit").dump();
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
  json params = json::object(), stds = json::object(), ci = json::object(),
       bounds = json::object(), fixed = json::array();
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
      case ControllerType::velocity_pi: jc["kp"] = c.kp; jc["ki"] = c.ki; break;
      case ControllerType::position_p_velocity_pi:
        jc["kpos"] = c.kpos; jc["kp"] = c.kp; jc["ki"] = c.ki;
        if (std::isfinite(c.w_max)) jc["w_max"] = c.w_max;
        break;
      case ControllerType::cascade_p_pd: jc["kp"] = c.kp; jc["kv"] = c.kv; break;
    }
    if (std::isfinite(c.u_max)) jc["u_max"] = c.u_max;
    if (c.sensor.resolution > 0) jc["encoder_resolution"] = c.sensor.resolution;
    jc["velocity_estimate"] = std::string(to_string(c.sensor.velocity));
    if (c.sensor.velocity_filter_hz > 0) jc["velocity_filter_hz"] = c.sensor.velocity_filter_hz;
    j["controller"] = jc;
  }
  j["units"] = {{"u", f.units.u}, {"i", f.units.i}, {"w", f.units.w}, {"q", f.units.q}};
  if (f.initial_state) j["initial_state"] = {{"q", f.initial_state->q}, {"w", f.initial_state->w}};
  if (!f.fit_json.empty()) j["fit"] = json::parse(f.fit_json);
  if (!f.provenance_json.empty()) j["provenance"] = json::parse(f.provenance_json);
  return j.dump(2) + "\n";
}

}  // namespace axisid::axis
