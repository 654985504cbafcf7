// `lipbench pack --data D --out F.h5 [--data-fps N] [--subject S] [--compression L] [--force] [-q]`:
// any supported dataset layout → one lipbench HDF5 store (docs/PREPROCESS.md).
#include <chrono>
#include <cstdio>
#include <memory>

#include "cli/commands.hpp"
#include "core/error.hpp"
#include "preprocess/pack.hpp"

namespace lipbench::cli {

void add_pack(CLI::App& app) {
  auto opt = std::make_shared<preprocess::PackOptions>();
  auto quiet = std::make_shared<bool>(false);
  auto* c = app.add_subcommand("pack", "Pack any supported dataset layout into one lipbench HDF5 store");
  c->add_option("--data", opt->data, "Dataset: raw VOCASET folder, FaceFormer-layout folder, external-sequence folder or .h5")
      ->required();
  c->add_option("--out", opt->out, "The .h5 file to write (refused if it exists, unless --force)")->required();
  c->add_option("--data-fps", opt->data_fps, "Frame rate of the data (default: the layout's; required for external sequences)");
  c->add_option("--subject", opt->subject, "Subject name of an external-sequence folder (default: the folder's name)");
  c->add_option("--compression", opt->compression, "Deflate level 0-9 (0: none)")->capture_default_str();
  c->add_flag("--force", opt->force, "Replace an existing output file");
  c->add_flag("--quiet,-q", *quiet, "Print nothing on success");
  c->callback([opt, quiet] {
    if (opt->data_fps < 0) throw InputError("--data-fps", "must be positive");
    opt->progress = !*quiet;
    const auto t0 = std::chrono::steady_clock::now();
    const preprocess::PackSummary s = preprocess::pack_dataset(*opt);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!*quiet) std::printf("%s  time: %.1f s\n", s.text().c_str(), secs);
  });
}

}  // namespace lipbench::cli
