#include "cli/commands.hpp"
namespace lipbench::cli {
void add_ablate(CLI::App&) {}  // placeholder
}  // namespace lipbench::cli
