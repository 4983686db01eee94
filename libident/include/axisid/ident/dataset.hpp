/// @file
/// Data sets like MATLAB's iddata: an Experiment is one log (a time vector, a nominal sample time,
/// named channels with units, and the log's metadata); a DataSet holds several experiments, of
/// different lengths and rates, for one fit. See docs/data-formats.md.
#pragma once

#include <Eigen/Core>

#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

namespace axisid::ident {

/// Canonical channel names (docs/data-formats.md, "Experiments and channels"; the signals of
/// docs/model.md, "Signals"). A log may carry any other channel under its own name.
namespace channel_names {
inline constexpr std::string_view command = "u";   ///< command to the drive (desired current, V)
inline constexpr std::string_view current = "i";   ///< actual current or drive force
inline constexpr std::string_view velocity = "w";  ///< velocity
inline constexpr std::string_view position = "q";  ///< position
inline constexpr std::string_view position_ref = "q_ref";  ///< position reference (closed loop)
inline constexpr std::string_view velocity_ref = "w_ref";  ///< velocity reference (closed loop)
/// command disturbance, added after saturation
inline constexpr std::string_view disturbance = "d";

/// The channel as figures and tables name it: "velocity w", "position q", "command u",
/// "current i"; any other name as it is.
std::string label(std::string_view name);
}  // namespace channel_names

/// One signal of an experiment, sampled at the experiment's time instants.
struct Channel {
  std::string name;        ///< channel name ("u", "w", ... or the log's own column name)
  std::string unit;        ///< unit as written in the log ("mA", "rad/s"); empty when unknown
  Eigen::VectorXd values;  ///< one value per time instant
};

/// One log: time vector, nominal sample time, channels by name, metadata.
/// Channel names are unique, non-empty, never "t", and contain no comma, quote, '#', '=' or
/// white space (so that they can be written back as a CSV header).
class Experiment {
 public:
  Experiment() = default;
  /// @param name experiment name (e.g. the file stem), @param source file it came from (or
  /// "<memory>"), @param t strictly increasing time instants in s, @param Ts nominal sample time
  /// in s (> 0). @throws std::invalid_argument when Ts <= 0 or not finite.
  Experiment(std::string name, std::string source, Eigen::VectorXd t, double Ts);

  const std::string& name() const noexcept { return name_; }
  void set_name(std::string name) { name_ = std::move(name); }
  /// The file the experiment was read from, used in error messages.
  const std::string& source() const noexcept { return source_; }
  /// Time instants, s.
  const Eigen::VectorXd& t() const noexcept { return t_; }
  /// Nominal sample time, s.
  double Ts() const noexcept { return Ts_; }
  /// Number of samples.
  Eigen::Index size() const noexcept { return t_.size(); }

  /// Adds a channel. @throws std::invalid_argument when its length differs from t's, its name is
  /// invalid (see the class comment) or already present.
  void add_channel(Channel channel);
  /// Adds the channel, or replaces the one of the same name. Same checks as add_channel.
  void set_channel(Channel channel);
  /// Removes a channel; returns false when there was none of that name.
  bool remove_channel(std::string_view name);
  /// Renames a channel. @throws std::invalid_argument when `from` is absent or `to` is taken.
  void rename_channel(std::string_view from, std::string to);

  bool has(std::string_view name) const noexcept;
  /// The values of a channel. @throws axisid::InputError naming the source file and the missing
  /// channel (with the list of the channels present).
  const Eigen::VectorXd& channel(std::string_view name) const;
  /// The whole channel (name, unit, values). @throws axisid::InputError like channel().
  const Channel& channel_info(std::string_view name) const;
  /// Unit of a channel, empty when unknown. @throws axisid::InputError like channel().
  const std::string& unit(std::string_view name) const { return channel_info(name).unit; }
  /// All channels, in the order of the log's columns.
  const std::vector<Channel>& channels() const noexcept { return channels_; }
  /// Channel names, in order.
  std::vector<std::string> channel_names() const;

  /// Metadata of the log (`# key: value` comment lines, or .mat scalars), in file order.
  const std::vector<std::pair<std::string, std::string>>& metadata() const noexcept {
    return metadata_;
  }
  /// The value of a metadata key, or nullptr.
  const std::string* find_metadata(std::string_view key) const noexcept;
  /// Sets (adds or replaces) a metadata entry. @throws std::invalid_argument when the key is not
  /// an identifier ([A-Za-z0-9_.-]+), is reserved ("units", "sample_time") or the value contains
  /// a line break.
  void set_metadata(std::string key, std::string value);

  /// Samples first .. first+count-1 as a new experiment (same name, source, Ts, metadata, units).
  /// @throws std::invalid_argument when the range is outside 0 .. size().
  Experiment segment(Eigen::Index first, Eigen::Index count) const;

 private:
  std::string name_;
  std::string source_;
  Eigen::VectorXd t_;
  double Ts_ = 0.0;
  std::vector<Channel> channels_;
  std::vector<std::pair<std::string, std::string>> metadata_;
  // Name -> position in channels_ / metadata_: adding n channels or keys is linear, not
  // quadratic (a log of 100 000 columns or metadata lines).
  std::unordered_map<std::string, std::size_t> channel_index_, metadata_index_;
  std::size_t find_channel(std::string_view name) const noexcept;  ///< npos when absent
  void rebuild_channel_index();
};

/// Several experiments for one fit or validation (different lengths and rates allowed).
struct DataSet {
  std::vector<Experiment> experiments;
};

/// True when `name` is a valid channel name (see Experiment).
bool is_valid_channel_name(std::string_view name) noexcept;

}  // namespace axisid::ident
