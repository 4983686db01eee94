/// @file
/// Reading and writing logs: CSV (docs/data-formats.md, "CSV logs") and MATLAB .mat (through
/// libmatio; "MATLAB .mat logs (libmatio)" there).
/// Every refusal throws axisid::InputError naming the file, the line (1-based, comment lines
/// counted) or the .mat variable, the column, and the problem. Formats and every refusal are
/// listed in docs/data-formats.md.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "axisid/ident/dataset.hpp"

namespace axisid::ident {

/// One `--map name=column` item: the canonical channel name and the log's column (or variable).
struct ColumnMapping {
  std::string channel;  ///< name in the Experiment ("u", "q", "t", ...)
  std::string column;   ///< name in the file ("vir", "qm", ...)
  friend bool operator==(const ColumnMapping&, const ColumnMapping&) = default;
};

/// Options of read_log(). Defaults accept a regular log with canonical column names.
struct LogReadOptions {
  /// Canonical name <- file column. Unmapped columns keep their own name. Default: none.
  std::vector<ColumnMapping> column_map;
  /// Sampling regularity: every interval t(k)-t(k-1) must lie within
  /// Ts*(1 +- max_relative_jitter), Ts being `# sample_time` when given, otherwise
  /// (t(N-1)-t(0))/(N-1). Default 1e-3 (0.1 %); range (0, 1).
  double max_relative_jitter = 1e-3;
  /// Accept irregular sampling (time must still strictly increase). Default false.
  bool allow_irregular_sampling = false;
  /// Largest accepted magnitude of any value; larger is refused as absurd. Default 1e12.
  double max_abs_value = 1e12;
  /// Name of the experiment; empty (default) means the file stem.
  std::string experiment_name;

  /// Empty when the options are usable, else what is wrong (the project's one check idiom).
  std::string check() const;
};

/// Parses `--map` items: each "name=column", or several joined by commas ("u=vir,q=qm").
/// @throws std::invalid_argument on an item without '=', an empty side, an invalid channel
/// name, or a channel or column mapped twice.
std::vector<ColumnMapping> parse_column_map(const std::vector<std::string>& items);

/// Reads a log, by extension: ".mat" through libmatio, anything else as CSV (a file that starts
/// with a MATLAB 5 header is read as .mat whatever its name). The file is read once
/// (axisid::read_input: a regular file or a pipe, at most limits::log_bytes); `sha256`, when
/// given, receives the SHA-256 of exactly the bytes parsed.
/// @throws axisid::InputError on bad content (see docs/data-formats.md),
/// std::invalid_argument on invalid options.
Experiment read_log(const std::filesystem::path& path, const LogReadOptions& options = {},
                    std::string* sha256 = nullptr);

/// Parses a log already read (`bytes`) as read_log does; `path` names it (messages, the
/// experiment's name, the ".mat" extension).
Experiment parse_log(std::string_view bytes, const std::filesystem::path& path,
                     const LogReadOptions& options = {});

/// Reads several logs into one data set (each with its own name: the file stem); `sha256`, when
/// given, receives one hash per log (of the bytes parsed).
DataSet read_logs(const std::vector<std::filesystem::path>& paths,
                  const LogReadOptions& options = {}, std::vector<std::string>* sha256 = nullptr);

/// Parses CSV log text; `source` names it in error messages (and in Experiment::source()).
Experiment parse_log_csv(std::string_view text, const std::string& source,
                         const LogReadOptions& options = {});

/// Reads a MATLAB level-5 .mat log: column (or row) vectors become channels, scalars become
/// metadata, a char variable `units` is read like the CSV units line, a scalar `sample_time` sets
/// Ts. Same checks as the CSV reader; locations are "variable 'x', element k" (1-based).
Experiment read_log_mat(const std::filesystem::path& path, const LogReadOptions& options = {});

/// One column of a log held in memory (make_log()): its name as a file would have it, its unit
/// (may be empty) and its values.
struct LogColumn {
  std::string name;
  std::string unit;
  Eigen::VectorXd values;
};

/// Builds a log from columns held in memory (arrays from Python, another program's buffers) with
/// exactly the checks of the file readers: the column map, a time column `t` (unit empty or "s"),
/// equal lengths, finite and not absurd values, strictly increasing time, regular sampling
/// within `options.max_relative_jitter` of `sample_time` (when given, > 0) or of
/// (t(N-1)-t(0))/(N-1), valid names and metadata. `source` names the log in error messages, whose
/// locations are "column 'w', index k" (0-based) or "column 'w'". The experiment is named
/// `options.experiment_name`, else `source`.
/// @throws axisid::InputError on bad content, std::invalid_argument on invalid options.
Experiment make_log(const std::vector<LogColumn>& columns, const std::string& source,
                    std::optional<double> sample_time = std::nullopt,
                    const std::vector<std::pair<std::string, std::string>>& metadata = {},
                    const LogReadOptions& options = {});

/// Formats an experiment as a CSV log that read_log() reads back to the same values, bit for bit:
/// `# units:`, `# sample_time:` and metadata comment lines, header `t,<channels>`, values as
/// `%.17g`. @throws std::invalid_argument when a unit contains a comma or line break.
std::string format_log_csv(const Experiment& experiment);

/// Writes format_log_csv() atomically. @throws axisid::InputError when the file exists and
/// `overwrite` is false, or cannot be written.
void write_log_csv(const std::filesystem::path& path, const Experiment& experiment, bool overwrite);

/// Writes a MATLAB level-5 .mat log (t, one N x 1 double per channel, metadata that parse as
/// numbers as scalars and the others as char rows, `units` and `sample_time`), atomically.
void write_log_mat(const std::filesystem::path& path, const Experiment& experiment, bool overwrite);

/// libmatio reports the problems of a file by printing them (to stderr, by default) through a
/// log function that is process-wide state. libident leaves it alone unless the host asks: every
/// problem of a read or a write is also thrown as an InputError, so a program that prints those
/// (the axisid program, the Python module) calls `set_matio_messages_quiet(true)` once at
/// start-up. libident then installs a silent log function at its next use of libmatio (not at
/// the call: it initialises libhdf5, a few milliseconds), and `false` puts libmatio's default
/// printer back. This replaces any log function another part of the host installed; a host with
/// its own matio logging leaves it off.
void set_matio_messages_quiet(bool quiet) noexcept;

}  // namespace axisid::ident
