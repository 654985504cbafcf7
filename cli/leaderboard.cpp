// placeholder: `lipbench leaderboard` is being written
#include "cli/commands.hpp"

namespace lipbench::cli {
void add_leaderboard(CLI::App& app) { app.add_subcommand("leaderboard", "(being written)"); }
}  // namespace lipbench::cli
