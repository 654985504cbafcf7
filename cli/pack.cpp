// placeholder: `lipbench pack` is being written
#include "cli/commands.hpp"

namespace lipbench::cli {
void add_pack(CLI::App& app) { app.add_subcommand("pack", "(being written)"); }
}  // namespace lipbench::cli
