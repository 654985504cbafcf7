// placeholder: `lipbench compare` is being written
#include "cli/commands.hpp"

namespace lipbench::cli {
void add_compare(CLI::App& app) { app.add_subcommand("compare", "(being written)"); }
}  // namespace lipbench::cli
