#pragma once
/// \file dataset_loader.hpp
/// Dataset loaders. `--data` takes any of these, detected from the folder's contents:
///  - "vocaset_raw": data_verts.npy (memory-mapped) + subj_seq_to_idx.pkl + templates.pkl
///                   (+ raw_audio_fixed.pkl); 60 fps
///  - "faceformer":  vertices_npy/<subject>_<sentence>.npy (60 fps) + templates.pkl (+ wav/)
///  - "biwi":        the FaceFormer layout with BIWI's names (vertices_npy/<F|M><n>_e<NN>.npy, V = 23370,
///                   25 fps) as CodeTalker/FaceFormer process it; regions/lve.txt → "lips",
///                   regions/fdd.txt → "upper_face"; the split of CodeTalker and FaceFormer
///                   (train, val, test-a, test-b; docs/FORMATS.md)
///  - "multiface":   FaceDiffuser's Multiface (vertices_npy/<n>_<NN>.npy, V = 6172, 30 fps, templates.pkl
///                   "1".."13"); regions/weighted_mouth_mask.txt > 0.1 → "lips", forehead_mask.txt > 0.4 →
///                   "upper_face"; FaceDiffuser's split (train, val, test, test-unseen)
///  - "scantalk":    ScanTalk's converted sets (vertices/<subj>_<seq>.npy, templates/<subj>.obj|ply,
///                   mouth_indices.npy → "lips", upper_indices.npy → "upper_face"; Biwi_6: V = 3895, 25 fps);
///                   ScanTalk's subject split (train, val, test)
///  - "external":    template.obj|ply + <sequence>/ per-frame meshes or <sequence>.npy
///                   (+ <sequence>.wav); fps from LoadOptions::data_fps (required)
///  - "3dmead":      ProbTalk3D's 3D MEAD (param/<subj>_<seq>_<emotion>_<intensity>.npy FLAME 2020
///                   parameters (1, T, 403) + wav/; 25 fps; io/mead_layout.hpp): sequences without
///                   vertex data, turned into vertices per sequence (preprocess/mead_layout.hpp);
///                   needs LoadOptions::flame_model
///  - "h5":          a lipbench HDF5 store
/// Regions (regions.json, else masks.pkl / FLAME_masks.pkl beside the data) and splits
/// (splits.json, else VOCASET's standard split when the subjects are VOCASET's) are picked up.
///
///   LoadOptions opt; opt.load_audio = false;
///   Dataset d = load_dataset("/data/vocaset", opt);
///   for (auto& [id, seq] : d.sequences) { seq.vertices ... }   // views into memory maps
#include <string>

#include "core/dataset_model.hpp"

namespace lipbench::io {

struct FlameModel;

struct LoadOptions {
  double data_fps = 0;       ///< overrides the layout's frame rate; required for "external"
  std::string subject;       ///< subject name for "external" (default: the folder's name)
  bool load_audio = false;   ///< read audio (eval does not need it)
  bool load_regions = true;  ///< pick up the data folder's own regions file
  /// Scan every ground-truth frame for NaN/Inf at load (FormatError naming file and frame). `eval`
  /// turns this off and checks only the frames it scores, as it reads them.
  bool verify_finite = true;
  /// The FLAME model that turns a parameter dataset ("3dmead") into vertices; required for one.
  const FlameModel* flame_model = nullptr;
};

/// BIWI's frame rate (scans and predictions), frames per second.
inline constexpr double kBiwiFps = 25.0;

/// Multiface (FaceDiffuser's): frame rate and the weight thresholds of its metric script.
inline constexpr double kMultifaceFps = 30.0;
inline constexpr double kMultifaceMouthThreshold = 0.1;
inline constexpr double kMultifaceForeheadThreshold = 0.4;

/// What `path` holds: "vocaset_raw", "faceformer", "biwi", "multiface", "scantalk", "3dmead", "external" or "h5".
/// \throw InputError saying what was found instead.
std::string detect_layout(const std::string& path);

/// \throw InputError / FormatError naming the offending file.
Dataset load_dataset(const std::string& path, const LoadOptions& opt = {});

/// Templates from a pickle of subject → (V, 3) or (V·3,) array (VOCASET's and FaceFormer's
/// templates.pkl, a Python-2 pickle read as pickle.load(f, encoding='latin1') reads it; int keys
/// become their decimal text). Positions in float (rounded) and in the file's own precision.
/// \throw FormatError naming the file: not a dict, a value that is not a (V, 3) array, NaN/Inf, no entry
std::map<std::string, Template> read_templates_pkl(const std::string& path);

/// Splits "<subject>_<sentence>" at the last '_' (VOCASET subjects contain underscores).
std::pair<std::string, std::string> split_sequence_id(const std::string& id);

/// VOCASET's standard split (FORMATS.md): split name → subjects, and sentence ranges.
struct SplitRule {
  std::vector<std::string> subjects;
  int first_sentence = 1;
  int last_sentence = 40;
  bool every_sentence = false;  ///< every sequence of the subjects (the sentence range is not read)
};
const std::map<std::string, SplitRule>& vocaset_standard_split();

/// BIWI's subject names: F or M and a number (F1..F8, M1..M6 in the release).
bool is_biwi_subject(const std::string& s);

/// BIWI's split as CodeTalker's dataset/data_loader.py + config/BIWI/stage2.yaml and
/// FaceFormer's biwi/data_loader.py + main.py define it: train = F2 F3 F4 M3 M4 M5 × e01–e32,
/// val = the same subjects × e33–e36, test-a = the same × e37–e40, test-b = F1 F5 F6 F7 F8 M1 M2
/// M6 × e37–e40.
const std::map<std::string, SplitRule>& biwi_standard_split();

/// FaceDiffuser's Multiface split (data_loader.py + README's subjects): train = 2 3 6 7 9 10 11 12 13 ×
/// 1–40, val = × 41–45, test = × 46–50 (what evaluation/compute_objective_metrics.py scores),
/// test-unseen = 1 4 5 8 × 46–50.
const std::map<std::string, SplitRule>& multiface_standard_split();

/// ScanTalk's split (src/scantalk_test.py defaults): subjects only, every sequence of a subject.
const std::map<std::string, SplitRule>& scantalk_standard_split();

/// What a layout implies for evaluation when the user does not say otherwise (all empty/zero for
/// the VOCASET layouts, whose defaults stay those of EvalRequest).
struct LayoutDefaults {
  double pred_fps = 0;            ///< > 0: the predictions' frame rate (BIWI: 25, no [::2])
  std::string upper_face;         ///< non-empty: FDD's upper-face region(s) (BIWI: "upper_face" = fdd.txt)
  bool lip_pair_optional = false; ///< no lip pair is known: `--metrics all` skips lip_sync with a warning
};
LayoutDefaults layout_defaults(const Dataset& d);

/// Reads splits.json: {"train": {"subjects": [...], "sentences": [first, last]}, ...} or
/// {"train": ["<id>", ...], ...}; assigns the dataset's sequence ids to splits.
void apply_splits_file(Dataset& d, const std::string& path);

/// Sequence ids of `split` ("train" | "val" | "test" | a custom name). \throw InputError
std::vector<std::string> split_ids(const Dataset& d, const std::string& split);

}  // namespace lipbench::io
