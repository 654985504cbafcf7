#pragma once
/// \file predictions.hpp
/// A method's predictions (`--pred`, docs/ARCHITECTURE.md "CLI contract"): a folder of `<subject>_<sentence>.npy`, optionally
/// `<subject>_<sentence>_condition_<name>.npy` (FaceFormer's naming), or a lipbench .h5 store.
/// Files are (T, V·3) or (T, V, 3), any float dtype, any order; loaded lazily, one at a time.
///
///   PredictionSet ps = scan_predictions("out/faceformer");
///   auto chosen = select_predictions(ps, "");          // "" = no --condition
///   VertexArray p = load_prediction(ps, chosen[0], 5023);
#include <map>
#include <string>
#include <vector>

#include "core/vertex_array.hpp"

namespace lipbench::io {

struct PredictionFile {
  std::string id;         ///< "<subject>_<sentence>"
  std::string condition;  ///< "" when the name has no _condition_ part
  std::string path;       ///< the .npy file, or the .h5 store
};

struct PredictionSet {
  std::string path;
  std::string kind;  ///< "folder" or "h5"
  std::map<std::string, std::vector<PredictionFile>> by_id;
  std::vector<std::string> ignored;  ///< files in the folder that are not .npy predictions
};

/// \throw InputError when `path` does not exist, holds no predictions, or is not a store.
PredictionSet scan_predictions(const std::string& path);

/// One file per id: with `condition` empty, an id must have exactly one file (several conditions
/// → InputError listing them, asking for --condition); with `condition` set, the file of that
/// condition (an id without it → InputError naming the id and the conditions it has).
std::vector<PredictionFile> select_predictions(const PredictionSet& ps, const std::string& condition);

/// Loads one prediction. `expected_vertices` > 0 checks V. NaN/Inf → FormatError naming file and frame.
/// With `scan_finite` false a memory-mapped prediction is not scanned here (the caller checks the
/// frames it copies out; eval does).
/// @param fps  when not null: set to the frame rate the file records (a store's per-sequence
///             `fps` attribute), or 0 when the file records none (.npy)
VertexArray load_prediction(const PredictionSet& ps, const PredictionFile& f, int64_t expected_vertices,
                            bool scan_finite = true, double* fps = nullptr);

}  // namespace lipbench::io
