// Placeholder registration, replaced by the real subcommand.
#include "commands.hpp"

namespace axisid::app {
void add_fit(CLI::App& app) { app.add_subcommand("fit", "(under construction)"); }
}  // namespace axisid::app
