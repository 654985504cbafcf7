#pragma once
/// \file predictions.hpp
/// A method's predictions (`--pred`, docs/ARCHITECTURE.md "CLI contract"): a folder of `<subject>_<sentence>.npy`, optionally
/// `<subject>_<sentence>_condition_<name>.npy` (FaceFormer's naming), or a lipbench .h5 store.
/// A stochastic method's several samples of one sequence (and condition) are named
/// `<id>_sample_<k>.npy` / `<id>_condition_<name>_sample_<k>.npy`, k a whole number (0, 1, 2, ...;
/// `_sample_01` and `_sample_1` are the same sample). A non-numeric k, one sample twice, or sample
/// files beside a file without a sample number of the same id and condition is an InputError.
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
#include <set>
#include <string>
#include <vector>

#include "core/vertex_array.hpp"
#include "io/ndarray.hpp"

namespace lipbench::io {

struct PredictionFile {
  std::string id;         ///< "<subject>_<sentence>"
  std::string condition;  ///< "" when the name has no _condition_ part
  std::string path;       ///< the .npy file, the .h5 store, or the folder of per-frame meshes
  bool meshes = false;    ///< `path` is a folder with one mesh file per frame
  int64_t sample = -1;    ///< k of a `_sample_<k>` name; -1 when the name has none
};

/// How sample numbers are spelled in file names.
struct ScanOptions {
  /// Also read FaceDiffuser's `<id>_condition_<name>_<k>.npy` (main.py, test_diff with
  /// --num_samples > 1) as sample k of condition <name>: a condition ending in `_<digits>` is split
  /// there. Off by default: such a condition name (e.g. an intensity `happy_2`) stays a condition.
  bool facediffuser_samples = false;
  /// The files of a folder that are predictions: ".npy" (vertices, or FLAME parameters in a .npy
  /// layout), or ".npz" (FLAME parameters of an .npz layout: DiffPoseTalk, BEAT2).
  std::string extension = ".npy";
};

struct PredictionSet {
  std::string path;
  std::string kind;  ///< "folder" (.npy files), "meshes" (mesh folders), "folder+meshes" (both) or "h5"
  std::map<std::string, std::vector<PredictionFile>> by_id;
  std::vector<std::string> ignored;  ///< files in the folder that are not .npy predictions
  std::set<std::string> names;       ///< every entry of the folder (file names), as the scan listed it; empty for a store
  /// Some file has a `_sample_<k>` part. Then each id's files are ordered by (condition, sample);
  /// otherwise they keep the scan order (.npy files by name, then mesh folders by name).
  bool has_samples = false;
};

/// \throw InputError when `path` does not exist, holds no predictions, or is not a store; when a
///        sequence (and condition, and sample) is given twice (as a .npy file and as a mesh folder,
///        or as `_sample_1` and `_sample_01`); when a sample number is not a whole number; when a
///        sequence and condition has both sample files and a file without a sample number.
PredictionSet scan_predictions(const std::string& path, const ScanOptions& opt = {});

/// Every file of one condition per id, all of its samples: with `condition` empty, an id's files
/// must all have one condition (several → InputError listing them, asking for --condition); with
/// `condition` set, the files of that condition (an id without it → InputError naming the id and
/// the conditions it has).
std::vector<PredictionFile> select_condition(const PredictionSet& ps, const std::string& condition);

/// The files of `files` (from select_condition, or every file) with sample number `sample` (>= 0),
/// one per (id, condition). \throw OptionError("sample") when the set has no sample files, or a
/// sequence has sample files but not this one (naming the sequence and the samples it has)
std::vector<PredictionFile> select_sample(const PredictionSet& ps, const std::vector<PredictionFile>& files,
                                          int64_t sample);

/// One file per id: select_condition, then with `sample` >= 0 select_sample. With `sample` < 0 a
/// sequence with several samples is an InputError naming them and asking for --sample (one
/// sample is never picked silently).
std::vector<PredictionFile> select_predictions(const PredictionSet& ps, const std::string& condition,
                                               int64_t sample = -1);

/// "0, 1, 2": the sample numbers of `files`, in order (messages).
std::string sample_list_text(const std::vector<const PredictionFile*>& files);

/// Loads one prediction. `expected_vertices` > 0 checks V. NaN/Inf → FormatError naming file and frame.
/// A mesh folder is read into an owned T×V×3 float buffer (meters, as written); each frame's file
/// must have the same vertex count (else FormatError naming the file and frame); .stl frames are
/// refused (STL merges corner points, so its vertex order is not the template's).
/// With `scan_finite` false a memory-mapped prediction is not scanned here (the caller checks the
/// frames it copies out; eval does).
/// @param fps  when not null: set to the frame rate the file records (a store's per-sequence
///             `fps` attribute), or 0 when the file records none (.npy)
/// @param dtype  when not null and the prediction is a .npy file: set to its dtype (else untouched)
VertexArray load_prediction(const PredictionSet& ps, const PredictionFile& f, int64_t expected_vertices,
                            bool scan_finite = true, double* fps = nullptr, DType* dtype = nullptr);

}  // namespace lipbench::io
