// axisid: one program, subcommands registered from their own files. Exit codes:
// 0 success, 1 bad input data (message names file, line/key and problem), 2 bad usage.
// Every error message starts with "axisid: error: " (docs/reliability.md, "Messages").
#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include <malloc.h>

#include <cstdio>
#include <exception>
#include <iostream>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "app_support.hpp"
#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  // SIGINT/SIGTERM/SIGHUP remove the staged outputs and temporaries (before any thread starts).
  axisid::install_interrupt_cleanup();
  // A fit allocates and frees the same few megabytes of simulation and Jacobian buffers at every
  // evaluation. glibc would hand blocks of this size back to the kernel (mmap/trim) each time,
  // and on a virtual machine the fresh pages cost about 3 ms per MB to touch again, more than
  // the simulations themselves (docs/benchmarks.md). The program keeps its freed memory instead:
  // a choice of this process, not of the libraries.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  axisid::app::set_command_line(argc, argv);
  CLI::App app{"axisid: identification and dynamics of robot axes, and the wrist of a "
               "dental-implant robot"};
  app.set_version_flag("--version", std::string("axisid ") + AXISID_VERSION);
  app.require_subcommand(1);
  // --help shows every option's default (the value of its field before parsing).
  app.option_defaults()->always_capture_default();
  axisid::app::add_simulate(app);
  axisid::app::add_generate(app);
  axisid::app::add_fit(app);
  axisid::app::add_validate(app);
  axisid::app::add_compare(app);
  axisid::app::add_wrist(app);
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
