#include "axisid/ident/dataset.hpp"

#include <cmath>
#include <stdexcept>

#include "axisid/axis/errors.hpp"

namespace axisid::ident {

namespace {

bool is_key_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '.' || c == '-';
}

std::string list_names(const std::vector<Channel>& channels) {
  std::string s;
  for (std::size_t j = 0; j < channels.size(); ++j) {
    if (j == 20) return s + ", ... (" + std::to_string(channels.size()) + " channels)";
    s += (s.empty() ? "" : ", ") + channels[j].name.substr(0, 60);
  }
  return s.empty() ? std::string("none") : s;
}

}  // namespace

bool is_valid_channel_name(std::string_view name) noexcept {
  if (name.empty() || name == "t") return false;
  for (const char c : name) {
    const auto uc = static_cast<unsigned char>(c);
    if (uc <= 0x20 || uc == 0x7F || c == ',' || c == '"' || c == '\'' || c == '#' || c == '=') {
      return false;
    }
  }
  return true;
}

Experiment::Experiment(std::string name, std::string source, Eigen::VectorXd t, double Ts)
    : name_(std::move(name)), source_(std::move(source)), t_(std::move(t)), Ts_(Ts) {
  if (!(std::isfinite(Ts) && Ts > 0.0)) {
    throw std::invalid_argument("Experiment: sample time must be a positive finite number");
  }
}

void Experiment::add_channel(Channel channel) {
  if (!is_valid_channel_name(channel.name)) {
    throw std::invalid_argument("Experiment::add_channel: invalid channel name '" + channel.name +
                                "'");
  }
  if (has(channel.name)) {
    throw std::invalid_argument("Experiment::add_channel: channel '" + channel.name +
                                "' already present");
  }
  if (channel.values.size() != t_.size()) {
    throw std::invalid_argument("Experiment::add_channel: channel '" + channel.name + "' has " +
                                std::to_string(channel.values.size()) + " samples, t has " +
                                std::to_string(t_.size()));
  }
  channel_index_.emplace(channel.name, channels_.size());
  channels_.push_back(std::move(channel));
}

std::size_t Experiment::find_channel(std::string_view name) const noexcept {
  const auto it = channel_index_.find(std::string(name));
  return it == channel_index_.end() ? std::string::npos : it->second;
}

void Experiment::rebuild_channel_index() {
  channel_index_.clear();
  for (std::size_t j = 0; j < channels_.size(); ++j) channel_index_.emplace(channels_[j].name, j);
}

void Experiment::set_channel(Channel channel) {
  for (auto& c : channels_) {
    if (c.name == channel.name) {
      if (channel.values.size() != t_.size()) {
        throw std::invalid_argument("Experiment::set_channel: channel '" + channel.name + "' has " +
                                    std::to_string(channel.values.size()) + " samples, t has " +
                                    std::to_string(t_.size()));
      }
      c = std::move(channel);
      return;
    }
  }
  add_channel(std::move(channel));
}

bool Experiment::remove_channel(std::string_view name) {
  for (auto it = channels_.begin(); it != channels_.end(); ++it) {
    if (it->name == name) {
      channels_.erase(it);
      rebuild_channel_index();
      return true;
    }
  }
  return false;
}

void Experiment::rename_channel(std::string_view from, std::string to) {
  if (from == to) {
    if (!has(from))
      throw std::invalid_argument("Experiment::rename_channel: no channel '" + std::string(from) +
                                  "'");
    return;
  }
  if (!is_valid_channel_name(to)) {
    throw std::invalid_argument("Experiment::rename_channel: invalid channel name '" + to + "'");
  }
  if (has(to)) {
    throw std::invalid_argument("Experiment::rename_channel: channel '" + to + "' already present");
  }
  if (const auto j = find_channel(from); j != std::string::npos) {
    channel_index_.erase(channels_[j].name);
    channels_[j].name = std::move(to);
    channel_index_.emplace(channels_[j].name, j);
    return;
  }
  throw std::invalid_argument("Experiment::rename_channel: no channel '" + std::string(from) + "'");
}

bool Experiment::has(std::string_view name) const noexcept {
  return find_channel(name) != std::string::npos;
}

const Channel& Experiment::channel_info(std::string_view name) const {
  if (const auto j = find_channel(name); j != std::string::npos) return channels_[j];
  throw InputError(source_.empty() ? name_ : source_, "column '" + std::string(name) + "'",
                   "missing channel '" + std::string(name) +
                       "' (channels present: " + list_names(channels_) + ")");
}

const Eigen::VectorXd& Experiment::channel(std::string_view name) const {
  return channel_info(name).values;
}

std::vector<std::string> Experiment::channel_names() const {
  std::vector<std::string> names;
  names.reserve(channels_.size());
  for (const auto& c : channels_) names.push_back(c.name);
  return names;
}

const std::string* Experiment::find_metadata(std::string_view key) const noexcept {
  const auto it = metadata_index_.find(std::string(key));
  return it == metadata_index_.end() ? nullptr : &metadata_[it->second].second;
}

void Experiment::set_metadata(std::string key, std::string value) {
  if (key.empty()) throw std::invalid_argument("Experiment::set_metadata: empty key");
  for (const char c : key) {
    if (!is_key_char(c)) {
      throw std::invalid_argument("Experiment::set_metadata: key '" + key +
                                  "' is not an identifier");
    }
  }
  if (key == "units" || key == "sample_time") {
    throw std::invalid_argument("Experiment::set_metadata: key '" + key +
                                "' is reserved (units and sample time are stored apart)");
  }
  if (value.find_first_of("\r\n") != std::string::npos) {
    throw std::invalid_argument("Experiment::set_metadata: value of '" + key +
                                "' contains a line break");
  }
  if (const auto it = metadata_index_.find(key); it != metadata_index_.end()) {
    metadata_[it->second].second = std::move(value);
    return;
  }
  metadata_index_.emplace(key, metadata_.size());
  metadata_.emplace_back(std::move(key), std::move(value));
}

Experiment Experiment::segment(Eigen::Index first, Eigen::Index count) const {
  if (first < 0 || count < 0 || first > size() || count > size() - first) {
    throw std::invalid_argument("Experiment::segment: samples " + std::to_string(first) + " .. " +
                                std::to_string(first + count) + " outside 0 .. " +
                                std::to_string(size()));
  }
  Experiment e(name_, source_, t_.segment(first, count), Ts_);
  for (const auto& c : channels_) {
    e.channels_.push_back(Channel{c.name, c.unit, c.values.segment(first, count)});
  }
  e.channel_index_ = channel_index_;
  e.metadata_ = metadata_;
  e.metadata_index_ = metadata_index_;
  return e;
}

std::string channel_names::label(std::string_view name) {
  if (name == velocity) return "velocity w";
  if (name == position) return "position q";
  if (name == command) return "command u";
  if (name == current) return "current i";
  return std::string(name);
}

}  // namespace axisid::ident
