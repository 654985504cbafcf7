// placeholder: `lipbench baseline` is being written
#include "cli/commands.hpp"

namespace lipbench::cli {
void add_baseline(CLI::App& app) { app.add_subcommand("baseline", "(being written)"); }
}  // namespace lipbench::cli
