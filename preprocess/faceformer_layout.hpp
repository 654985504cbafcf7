#pragma once
/// \file faceformer_layout.hpp
/// `lipbench preprocess vocaset`: a raw VOCASET release → the FaceFormer layout (FORMATS.md),
/// file for file what FaceFormer's `vocaset/process_voca_data.py` writes:
///   vertices_npy/<subject>_<sentence>.npy   (T, V·3) float32, 60 fps, one row per entry of
///                                           subj_seq_to_idx[subject][sentence], in the pickle's
///                                           iteration order (the script's `.items()`)
///   wav/<subject>_<sentence>.wav            16-bit PCM mono at raw_audio_fixed.pkl's sample_rate,
///                                           the int16 samples unchanged (scipy's wavfile.write)
/// plus copies of templates.pkl and, when present, masks.pkl, FLAME_masks.pkl, regions.json,
/// splits.json, template.ply, phonemes.json and synth.json, so the folder describes itself.
///
///   FaceformerOptions o; o.raw = "/data/vocaset_raw"; o.out = "/data/vocaset";
///   FaceformerSummary s = make_faceformer_layout(o);
///
/// \note Frame order: the rows follow subj_seq_to_idx's iteration order, as the script does, not
/// the frame numbers. io::load_dataset's raw loader sorts by frame number instead; the two agree
/// for VOCASET and for `lipbench synth`, whose frame dicts are inserted in frame order.
/// \note Vertices are enumerated from subj_seq_to_idx, wavs from raw_audio_fixed.pkl (each as the
/// script does): a sentence listed in only one of them gets only that file.
/// \note Memory: data_verts.npy is memory-mapped and read one sequence at a time; the pages of
/// each sequence are released after it is written, so the resident set stays about one sequence.
/// \note Atomicity: everything is written into `<out>.tmp-<pid>` and renamed onto `out` at the end;
/// an error or Ctrl-C (check_interrupted) leaves no `out` and no temporary folder.
/// \note Stricter than the script: data_verts.npy must be little-endian float32 in C order (what
/// VOCASET ships; the script would keep another dtype), audio must be 1-D int16, a sentence
/// without frames is an error (the script would write a float64 (0, V·3) array), and names that
/// are not plain file names ('/', "..", NUL) are refused.
#include <cstdint>
#include <string>
#include <vector>

namespace lipbench::preprocess {

struct FaceformerOptions {
  std::string raw;        ///< raw VOCASET folder: data_verts.npy, subj_seq_to_idx.pkl, raw_audio_fixed.pkl, templates.pkl
  std::string out;        ///< output folder; must not exist or be empty unless `force`
  bool force = false;     ///< replace an existing non-empty `out`
  bool progress = true;   ///< progress bar on stderr (only when stderr is a terminal)
};

struct FaceformerSummary {
  std::string out;
  int subjects = 0;
  int sequences = 0;         ///< .npy files written
  int wavs = 0;              ///< .wav files written
  int64_t frames = 0;        ///< rows written over all .npy files
  int64_t vertices = 0;      ///< V
  double audio_seconds = 0;
  std::vector<std::string> copied;  ///< side files copied (templates.pkl, ...)
  uint64_t bytes = 0;        ///< total size of the files written
};

/// \throw InputError (a raw file is missing, `out` exists and is not empty, `out` would replace
///        `raw`), FormatError (a raw file is malformed: names the file and the problem),
///        IOError (writing failed), Interrupted. Nothing is left at `out` on any error.
FaceformerSummary make_faceformer_layout(const FaceformerOptions& opt);

}  // namespace lipbench::preprocess
