#pragma once
/// \file inspect_file.hpp
/// What is in one file, for `lipbench inspect FILE` (docs/CLI.md): npy/npz arrays (dtype, shape,
/// min/max/mean streamed through the map), pickles through the restricted unpickler (long
/// containers cut to their first 10 entries per level, 4 levels, 80-character strings, unless
/// `full`), JSON files (a lipbench result is summarised; other JSON by top-level keys), HDF5 (the
/// generic tree), safetensors (tensors and metadata), audio and meshes.
///
///   nlohmann::json j = pipeline::inspect_file("FLAME_masks.pkl", /*full=*/false);
#include <nlohmann/json.hpp>
#include <string>

namespace lipbench::pipeline {

/// \throw InputError (no such file, unknown type) / FormatError from the readers, naming the file
nlohmann::json inspect_file(const std::string& path, bool full);

}  // namespace lipbench::pipeline
