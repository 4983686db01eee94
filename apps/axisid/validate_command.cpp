// Placeholder registration, replaced by the real subcommand.
#include "commands.hpp"

namespace axisid::app {
void add_validate(CLI::App& app) { app.add_subcommand("validate", "(under construction)"); }
}  // namespace axisid::app
