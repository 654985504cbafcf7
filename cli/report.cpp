// placeholder: `lipbench report` is being written
#include "cli/commands.hpp"

namespace lipbench::cli {
void add_report(CLI::App& app) { app.add_subcommand("report", "(being written)"); }
}  // namespace lipbench::cli
