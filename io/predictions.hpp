#pragma once
/// \file predictions.hpp
/// A method's predictions (`--pred`, docs/ARCHITECTURE.md "CLI contract"): a folder of `<subject>_<sentence>.npy`, optionally
/// `<subject>_<sentence>_condition_<name>.npy` (FaceFormer's naming), or a lipbench .h5 store.
/// Files are (T, V·3) or (T, V, 3), any float dtype, any order; loaded lazily, one at a time.
/// The folder may also (or instead) hold one sub-folder per sequence, named like the .npy stems,
/// with one mesh per frame (.obj, .ply, .off; formats may differ between frames). Frames are in
/// the numeric order of the last number in the file name (frame_2.obj before frame_10.obj,
/// 000123.ply is frame 123); a name without a number, or two files with the same number, is an
/// InputError. Sub-folders without mesh files are listed in `ignored`.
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
  std::string path;       ///< the .npy file, the .h5 store, or the folder of per-frame meshes
  bool meshes = false;    ///< `path` is a folder with one mesh file per frame
};

struct PredictionSet {
  std::string path;
  std::string kind;  ///< "folder" (.npy files), "meshes" (mesh folders), "folder+meshes" (both) or "h5"
  std::map<std::string, std::vector<PredictionFile>> by_id;
  std::vector<std::string> ignored;  ///< files in the folder that are not .npy predictions
};

/// \throw InputError when `path` does not exist, holds no predictions, or is not a store; when a
///        sequence (and condition) is given both as a .npy file and as a mesh folder.
PredictionSet scan_predictions(const std::string& path);

/// One file per id: with `condition` empty, an id must have exactly one file (several conditions
/// → InputError listing them, asking for --condition); with `condition` set, the file of that
/// condition (an id without it → InputError naming the id and the conditions it has).
std::vector<PredictionFile> select_predictions(const PredictionSet& ps, const std::string& condition);

/// Loads one prediction. `expected_vertices` > 0 checks V. NaN/Inf → FormatError naming file and frame.
/// A mesh folder is read into an owned T×V×3 float buffer (meters, as written); each frame's file
/// must have the same vertex count (else FormatError naming the file and frame); .stl frames are
/// refused (STL merges corner points, so its vertex order is not the template's).
/// With `scan_finite` false a memory-mapped prediction is not scanned here (the caller checks the
/// frames it copies out; eval does).
/// @param fps  when not null: set to the frame rate the file records (a store's per-sequence
///             `fps` attribute), or 0 when the file records none (.npy)
VertexArray load_prediction(const PredictionSet& ps, const PredictionFile& f, int64_t expected_vertices,
                            bool scan_finite = true, double* fps = nullptr);

}  // namespace lipbench::io
