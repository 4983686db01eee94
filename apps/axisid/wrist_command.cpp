// Placeholder registration, replaced by the real subcommand.
#include "commands.hpp"

namespace axisid::app {
void add_wrist(CLI::App& app) { app.add_subcommand("wrist", "(under construction)"); }
}  // namespace axisid::app
