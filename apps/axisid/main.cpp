// axisid: one program, subcommands registered from their own files. Exit codes:
// 0 success, 1 bad input data (message names file, line/key and problem), 2 bad usage.
// Every error message starts with "axisid: error: " (docs/reliability.md, "Messages").
#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include <malloc.h>

#include <cstdio>
#include <exception>

#include "axisid/axis/errors.hpp"
#include "app_support.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  // A fit allocates and frees the same few megabytes of simulation and Jacobian buffers at every
  // evaluation. glibc would hand blocks of this size back to the kernel (mmap/trim) each time,
  // and on a virtual machine the fresh pages cost about 3 ms per MB to touch again, more than
  // the simulations themselves (docs/benchmarks.md). The program keeps its freed memory instead:
  // a choice of this process, not of the libraries.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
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
  try {
    axisid::app::check_command_line(app, argc, argv);
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version are ParseErrors with the success code: CLI11 prints them.
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);
    // Every other one is bad usage, printed like the program's own usage errors.
    fmt::print(stderr, "axisid: error: {}\nRun with --help for usage.\n", e.what());
    return 2;
  } catch (const axisid::app::UsageError& e) {
    fmt::print(stderr, "axisid: error: {}\nRun with --help for usage.\n", e.what());
    return 2;
  } catch (const std::invalid_argument& e) {
    fmt::print(stderr, "axisid: error: {}\n", e.what());
    return 2;
  } catch (const axisid::InputError& e) {
    fmt::print(stderr, "axisid: error: {}\n", e.what());
    return 1;
  } catch (const axisid::NumericalError& e) {
    fmt::print(stderr, "axisid: numerical failure: {}\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "axisid: error: {}\n", e.what());
    return 1;
  }
  return 0;
}
