// placeholder: `lipbench plot` is being written
#include "cli/commands.hpp"

namespace lipbench::cli {
void add_plot(CLI::App& app) { app.add_subcommand("plot", "(being written)"); }
}  // namespace lipbench::cli
