#pragma once
/// \file synth_preset.hpp
/// What the dataset presets beside the VOCASET-like one (`synth --preset biwi-mini`,
/// preprocess/synth_biwi.cpp; `--preset mead-mini`, preprocess/mead_layout.cpp) share: the first
/// keys of their synth.json, and the end of a generation (the bytes counted, the temporary folder
/// moved into place).
#include <nlohmann/json.hpp>

#include "core/signals.hpp"
#include "preprocess/output_folder.hpp"
#include "preprocess/synth.hpp"

namespace lipbench::preprocess {

/// synth.json's generator, format_version, preset, layout, seed, fps and vertices, in that order.
inline nlohmann::ordered_json synth_json_head(const char* preset, const char* layout, const SynthOptions& opt,
                                              const SynthSummary& sum) {
  nlohmann::ordered_json j;
  j["generator"] = "lipbench synth";
  j["format_version"] = 1;
  j["preset"] = preset;
  j["layout"] = layout;
  j["seed"] = opt.seed;
  j["fps"] = sum.fps;
  j["vertices"] = sum.vertices;
  return j;
}

/// After the last file: stops on an interrupt, counts the folder's bytes into `sum` and moves the
/// folder to opt.out.
inline SynthSummary finish_synth_preset(TempDir& tmp, const SynthOptions& opt, SynthSummary sum) {
  check_interrupted();
  sum.bytes = folder_bytes(tmp.path);
  move_folder_into_place(tmp, opt.out, opt.force);
  return sum;
}

}  // namespace lipbench::preprocess
