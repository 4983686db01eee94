// Registration of the axisid subcommands. Each subcommand lives in its own <name>_command.cpp:
// an options struct, an add_<name>(CLI::App&) that binds flags to it, and a run function.
// Errors are thrown (InputError -> exit 1, UsageError/std::invalid_argument -> exit 2) and mapped
// to exit codes in main.cpp only.
#pragma once

#include <CLI/CLI.hpp>

#include <stdexcept>
#include <string>

namespace axisid::app {

/// Bad usage detected after parsing (conflicting or malformed option values): exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

void add_simulate(CLI::App& app);
void add_generate(CLI::App& app);
void add_fit(CLI::App& app);
void add_validate(CLI::App& app);
void add_compare(CLI::App& app);
void add_wrist(CLI::App& app);

}  // namespace axisid::app
