/// @file
/// Inputs and outputs, one mechanism for every file the program reads or writes
/// (docs/reliability.md, "Budgets").
///
/// Inputs: `read_input` reads a regular file, or a pipe or FIFO once (`<(zcat log.gz)`), in
/// chunks up to a size limit, and refuses anything else (a device such as /dev/zero, a socket, a
/// folder) naming the file. A pipe or FIFO that delivers nothing for the idle timeout (no
/// writer) is refused instead of blocking forever.
///
/// Outputs: an `OutputSet` stages every output of a command (files written to hidden temporary
/// files beside their targets and fsynced, folders built in hidden staging folders) and commits
/// them together at the end, or removes them all when the command fails or is interrupted
/// (SIGINT, SIGTERM, SIGHUP). Targets must be regular files (or absent); without `overwrite`
/// an existing target is refused and the commit creates the target exclusively (two runs cannot
/// both succeed on the same output).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace axisid {

/// Size limits of the inputs, in bytes (docs/reliability.md, "Budgets").
namespace limits {
inline constexpr std::uint64_t log_bytes = 256ull << 20;   ///< a CSV or .mat log
inline constexpr std::uint64_t json_bytes = 16ull << 20;   ///< a model, geometry or scenario file
inline constexpr std::uint64_t table_bytes = 64ull << 20;  ///< a calibration measurement table
/// Memory budget of one computed output or buffer (sample counts times their size), checked
/// before allocating.
inline constexpr std::uint64_t output_bytes = 2ull << 30;
}  // namespace limits

/// Seconds a pipe or FIFO may stay silent before read_input gives up (default 10; the
/// environment variable AXISID_INPUT_TIMEOUT, a number of seconds in [0.01, 86400], sets it).
double input_idle_timeout_seconds();

/// Reads a whole input once: a regular file, or a pipe/FIFO. Throws InputError naming the file
/// when it cannot be opened, is not a regular file or a pipe, is larger than `max_bytes`
/// (the limit is named), or is a pipe silent for the idle timeout.
std::string read_input(const std::filesystem::path& path, std::uint64_t max_bytes);

/// read_input with the largest input limit (limits::log_bytes).
std::string read_file(const std::filesystem::path& path);

/// Throws InputError naming `option` when `count` items of `item_bytes` bytes exceed
/// limits::output_bytes (`what` says what would be allocated).
void check_allocation(double count, double item_bytes, const std::string& option,
                      const std::string& what);

/// Several outputs committed together (see the file comment).
class OutputSet {
 public:
  explicit OutputSet(bool overwrite);
  ~OutputSet();  ///< removes whatever is staged and not committed
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;

  /// Checks a target before any work: its folder exists; it is absent, or (with overwrite) a
  /// regular file. Throws InputError naming it.
  void check_file(const std::filesystem::path& target) const;
  /// The same for a folder output (a report): absent or empty, or (with overwrite) a folder
  /// holding an index.html (a previous report).
  void check_folder(const std::filesystem::path& target) const;

  /// Stages `content` for `target` (checked, written to a hidden temporary file, fsynced).
  void add_file(const std::filesystem::path& target, std::string_view content);
  /// Stages an empty hidden file beside `target` with the same extension and returns its path,
  /// for a writer that needs a path (a figure); the file is committed as `target`.
  std::filesystem::path add_file_path(const std::filesystem::path& target);
  /// Stages a hidden folder beside `target` and returns it; the caller fills it, and the commit
  /// puts it in place of `target` (an old report is swapped out and removed).
  std::filesystem::path add_folder(const std::filesystem::path& target);

  /// Puts every staged output in place, in the order staged. Throws InputError naming the
  /// output that could not be committed (a target created meanwhile by another run, without
  /// overwrite).
  void commit();

 private:
  struct Item {
    std::filesystem::path target, staged;
    bool folder = false;
  };
  bool overwrite_;
  std::vector<Item> items_;
};

/// Writes one output (an OutputSet of one file).
void write_file_atomic(const std::filesystem::path& path, std::string_view content, bool overwrite);

/// Registers a temporary path (file or folder) to remove when the process is interrupted by
/// SIGINT, SIGTERM or SIGHUP; `unregister_temporary` forgets it.
void register_temporary(const std::filesystem::path& p);
void unregister_temporary(const std::filesystem::path& p);

/// Registers a child process (gnuplot) to end with SIGTERM when the process is interrupted.
void register_child(int pid);
void unregister_child(int pid);

/// Installs the interrupt handling of a program (call first in main, before any thread starts):
/// SIGINT, SIGTERM and SIGHUP are blocked in every thread and taken by one watcher thread that
/// removes the registered temporaries, then lets the signal end the process as it would have.
void install_interrupt_cleanup();

/// Lower-case hexadecimal SHA-256 of a byte string (for provenance records).
std::string sha256_hex(std::string_view bytes);

}  // namespace axisid
