// Placeholder registration, replaced by the real subcommand.
#include "commands.hpp"

namespace axisid::app {
void add_simulate(CLI::App& app) { app.add_subcommand("simulate", "(under construction)"); }
}  // namespace axisid::app
