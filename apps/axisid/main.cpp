// axisid: one program, subcommands registered from their own files. Exit codes:
// 0 success, 1 bad input data (message names file, line/key and problem), 2 bad usage.
// Every error message starts with "axisid: error: " (docs/reliability.md, "Messages").
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <string>
#include <string_view>
#include <thread>

#include <nlohmann/json.hpp>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/ident/log_io.hpp"
#include "commands.hpp"

namespace {

// The process's memory policy (a choice of this program, not of the libraries, which never touch
// process-wide state). A fit touches some 15-20 MB of fresh simulation, sensitivity and Jacobian
// buffers, and on a virtual machine each fresh 4 KB page costs a fault of several microseconds:
// about a quarter of the EMPS closed-loop fit's CPU time (docs/benchmarks.md). So:
// - freed memory is kept for reuse, not handed back to the kernel (mmap threshold at glibc's
//   maximum of 32 MB, trim threshold 1 GB): the same buffer sizes come back at every evaluation;
// - the heap grows in one 64 MB step at start-up (virtual memory; pages are only backed when
//   touched), and that range asks the kernel for transparent huge pages (MADV_HUGEPAGE, honoured
//   when /sys/kernel/mm/transparent_hugepage/enabled is "always" or "madvise"): one fault per
//   2 MB instead of 512. Threads share the one heap (M_ARENA_MAX 1) so that they use it too;
//   the fit's threads allocate their buffers once and reuse them, so the lock is not contended.
// - the first 16 MB of that range are touched at start-up by a thread of its own (HeapWarmer),
//   while the main thread parses the command line and reads its inputs: a fit's buffers then
//   land on pages already backed. About the working set of an EMPS fit (24 841 samples); each
//   fresh 2 MB page costs about 2.8 ms of zeroing on this project's VM, which had been paid in
//   the first evaluations of each thread (docs/benchmarks.md, "2026-12-24, second session").
// AXISID_HUGE_PAGES=0 keeps glibc's defaults (to compare, or on a machine short of memory).
class HeapWarmer {
 public:
  void start(std::size_t bytes) {
    thread_ = std::thread([this, bytes] {
      auto* block = static_cast<volatile char*>(std::malloc(bytes));
      if (block == nullptr) return;
      for (std::size_t k = 0; k < bytes && !stop_.load(std::memory_order_relaxed); k += 4096)
        block[k] = 0;
      std::free(const_cast<char*>(block));  // back to the heap, for the program's buffers
    });
  }
  // At exit: a short command (--help, a failure) does not wait for the rest of the warming.
  ~HeapWarmer() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
};
HeapWarmer heap_warmer;

void tune_heap() {
  const char* env = std::getenv("AXISID_HUGE_PAGES");
  if (env != nullptr && std::string_view(env) == "0") return;
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 64 << 20);
  mallopt(M_ARENA_MAX, 1);
  void* grow = std::malloc(1 << 20);  // extends the heap by the pad
  if (grow == nullptr) return;
  auto lo = reinterpret_cast<std::uintptr_t>(grow);
  const auto hi = reinterpret_cast<std::uintptr_t>(::sbrk(0));
  std::free(grow);
  constexpr std::uintptr_t huge = 2u << 20;
  lo = (lo + huge - 1) & ~(huge - 1);
  // Only when the block came from the brk heap (not an mmap fallback) and the range is sane.
  if (hi > lo && hi - lo <= (std::uintptr_t{256} << 20)) {
    ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // advice: failure is harmless
  }
  heap_warmer.start(std::size_t{16} << 20);
}

}  // namespace

int main(int argc, char** argv) {
  // SIGINT/SIGTERM/SIGHUP remove the staged outputs and temporaries (before any thread starts).
  axisid::install_interrupt_cleanup();
  tune_heap();
  // Every libmatio problem is an InputError printed as one line: its own printing is off.
  axisid::ident::set_matio_messages_quiet(true);
  axisid::app::set_command_line(argc, argv);
  CLI::App app{
      "axisid: identification and dynamics of robot axes, and the wrist of a "
      "dental-implant robot"};
  app.set_version_flag("--version", std::string("axisid ") + AXISID_VERSION);
  app.require_subcommand(1);
  // --help shows every option's default (the value of its field before parsing).
  app.option_defaults()->always_capture_default();
  // Only the subcommand named first is built when it is one (all six, with their options,
  // validators and defaults, took 0.9 ms of every run, fit's alone 0.5 ms); anything else (--help,
  // --version, no or an unknown subcommand) builds them all, for the full help and the list of
  // valid names.
  using Add = void (*)(CLI::App&);
  constexpr std::array<std::pair<std::string_view, Add>, 6> kSubcommands{{
      {"simulate", axisid::app::add_simulate},
      {"generate", axisid::app::add_generate},
      {"fit", axisid::app::add_fit},
      {"validate", axisid::app::add_validate},
      {"compare", axisid::app::add_compare},
      {"wrist", axisid::app::add_wrist},
  }};
  const std::string_view first = argc > 1 ? std::string_view(argv[1]) : std::string_view();
  const bool named = std::any_of(kSubcommands.begin(), kSubcommands.end(),
                                 [&](const auto& c) { return c.first == first; });
  for (const auto& [name, add] : kSubcommands)
    if (!named || name == first) add(app);
  // Under --json a failure also prints one JSON object on stdout (the --json contract: one
  // object), {"error": message, "file": the input or output named (or null), "exit": code}.
  bool json = false;
  for (int k = 1; k < argc; ++k) json = json || std::string_view(argv[k]) == "--json";
  const auto fail = [&](int code, const std::string& prefix, const std::string& message,
                        const std::string& file, bool usage) {
    fmt::print(stderr, "axisid: {}: {}\n{}", prefix, message,
               usage ? "Run with --help for usage.\n" : "");
    if (json && !axisid::app::json_printed()) {
      nlohmann::json j = {{"error", message},
                          {"file", file.empty() ? nlohmann::json(nullptr) : nlohmann::json(file)},
                          {"exit", code}};
      std::cout << j.dump() << std::endl;
    }
    return code;
  };
  try {
    axisid::app::check_command_line(app, argc, argv);
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version are ParseErrors with the success code: CLI11 prints them.
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);
    // Every other one is bad usage, printed like the program's own usage errors.
    return fail(2, "error", e.what(), "", true);
  } catch (const axisid::app::UsageError& e) {
    return fail(2, "error", e.what(), "", true);
  } catch (const std::invalid_argument& e) {
    return fail(2, "error", e.what(), "", false);
  } catch (const axisid::InputError& e) {
    return fail(1, "error", e.what(), e.source(), false);
  } catch (const axisid::NumericalError& e) {
    return fail(1, "numerical failure", e.what(), "", false);
  } catch (const std::exception& e) {
    return fail(1, "error", e.what(), "", false);
  }
  return axisid::app::check_stdout();  // --json > /dev/full is a failure too
}
