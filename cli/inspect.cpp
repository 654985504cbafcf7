// placeholder: `lipbench inspect` is being written
#include "cli/commands.hpp"

namespace lipbench::cli {
void add_inspect(CLI::App& app) {
  auto* cmd = app.add_subcommand("inspect", "Show what is in an npy/npz/pkl/h5/safetensors/wav/mesh file");
  (void)cmd;
}
}  // namespace lipbench::cli
