// Placeholder registration, replaced by the real subcommand.
#include "commands.hpp"

namespace axisid::app {
void add_generate(CLI::App& app) { app.add_subcommand("generate", "(under construction)"); }
}  // namespace axisid::app
