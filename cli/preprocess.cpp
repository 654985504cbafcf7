// placeholder: `lipbench preprocess` is being written
#include "cli/commands.hpp"

namespace lipbench::cli {
void add_preprocess(CLI::App& app) { app.add_subcommand("preprocess", "(being written)"); }
}  // namespace lipbench::cli
