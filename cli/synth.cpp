// `lipbench synth --preset mini|full|tiny|biwi-mini|mead-mini --out DIR [--seed N] [--threads N] [--force]`: the embedded
// default dataset in the raw VOCASET layout (docs/SYNTH.md).
#include <cstdio>
#include <memory>

#include "cli/commands.hpp"
#include "core/error.hpp"
#include "preprocess/synth.hpp"

namespace lipbench::cli {

void add_synth(CLI::App& app) {
  auto opt = std::make_shared<preprocess::SynthOptions>();
  auto quiet = std::make_shared<bool>(false);
  auto* c = app.add_subcommand("synth", "Generate the embedded default dataset (raw VOCASET layout)");
  c->add_option("--preset", opt->preset, "mini (the demo, ~160 MB), full (VOCASET's scale, ~5 GB), tiny (for tests), biwi-mini (BIWI's processed layout, V = 23370, 25 fps, 46 MB) or mead-mini (3D MEAD's FLAME parameters with a synthetic FLAME model, 25 fps)")
      ->capture_default_str();
  c->add_option("--out", opt->out, "Output folder (must not exist or be empty, unless --force)")->required();
  c->add_option("--seed", opt->seed, "Random seed: the same seed gives byte-identical files")->capture_default_str();
  c->add_option("--threads", opt->threads, "Animation threads (0 = all cores); the output does not depend on it")
      ->capture_default_str();
  c->add_flag("--force", opt->force, "Replace an existing non-empty output folder");
  c->add_flag("--quiet,-q", *quiet, "Print nothing on success");
  c->callback([opt, quiet] {
    if (opt->threads < 0) throw InputError("--threads", "must be 0 (all cores) or positive");
    const preprocess::SynthSummary s = preprocess::generate_synth(*opt);
    if (!*quiet)
      std::printf("wrote %s: %d subjects, %d sequences, %lld frames at %g fps (%.1f s of speech), V = %lld, %.1f MB\n",
                  s.out.c_str(), s.subjects, s.sequences, static_cast<long long>(s.frames), s.fps, s.audio_seconds,
                  static_cast<long long>(s.vertices), static_cast<double>(s.bytes) / 1e6);
  });
}

}  // namespace lipbench::cli
