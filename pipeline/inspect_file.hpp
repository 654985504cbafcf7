#pragma once
/// \file inspect_file.hpp
/// What is in one file, for `lipbench inspect FILE` (docs/CLI.md): npy/npz arrays (dtype, shape,
/// min/max/mean streamed through the map), pickles through the restricted unpickler (long
/// containers cut to their first 10 entries per level, 4 levels, 80-character strings, unless
/// `full`), JSON files (a lipbench result is summarised; other JSON by top-level keys), HDF5 (the
/// generic tree), safetensors (tensors and metadata), PyTorch checkpoints (the state dict's
/// tensors and the plain top-level entries, `list_checkpoint`), audio and meshes.
///
///   nlohmann::json j = pipeline::inspect_file("FLAME_masks.pkl", /*full=*/false);
///   CheckpointListing l = pipeline::list_checkpoint("biwi.pth");   // the same listing as data
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/pickle.hpp"

namespace lipbench::pipeline {

/// What `lipbench inspect X.pth|.pt|.pth.tar|.ckpt` shows (io/torch_checkpoint.hpp).
struct CheckpointListing {
  struct Tensor {
    std::string name;
    std::string dtype;           ///< "F32", "F16", "BF16", "F64", "I64", "I32", "I16", "I8", "U8", "BOOL"
    std::vector<int64_t> shape;
    int64_t elements = 0;
    size_t bytes = 0;
  };
  std::string path;
  std::string archive;         ///< the zip's top folder
  int64_t version = 0;         ///< the archive's `version` record
  std::string state_dict_key;  ///< "" when the root is the state dict, else "state_dict", "model", ...
  std::vector<Tensor> tensors; ///< in name order, names as stored
  int64_t elements = 0;        ///< total over `tensors`
  size_t bytes = 0;            ///< total over `tensors`
  size_t zero_copy = 0;        ///< tensors read in place from the file
  io::PyValue::Dict entries;   ///< the root's other entries (epoch, hyper_parameters, ...)
  /// The model family the runner recognises from the tensors, with the set-up and the reason
  /// ("faceformer (biwi): ..."), or "none (...)" naming the nearest family (runner/families.hpp).
  std::string architecture;
};

/// \throw the errors of io::TorchCheckpoint::open
CheckpointListing list_checkpoint(const std::string& path);

/// \throw InputError (no such file, unknown type) / FormatError from the readers, naming the file
nlohmann::json inspect_file(const std::string& path, bool full);

}  // namespace lipbench::pipeline
