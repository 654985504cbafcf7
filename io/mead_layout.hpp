#pragma once
/// \file mead_layout.hpp
/// The 3D MEAD layout as ProbTalk3D ships it (uuembodiedsocialai/ProbTalk3D @ c7d157a,
/// docs/FORMATS.md "3D MEAD"): FLAME 2020 parameters, not vertices.
///
///   <data>/param/<subject>_<seq>_<emotion>_<intensity>.npy   (1, T, 403) or (T, 403): 300 shape,
///                                                             100 expression, 3 jaw; 25 fps
///   <data>/wav/<same stem>.wav                                the sentence's audio
///   <data>/mead-splits-pred/{train,val,test}, mead-splits-prior/{train,val,test}, mead-splits-pred/rest
///   (or the same folders beside <data>, where ProbTalk3D keeps them): one subject per line
///
///   MeadName n = parse_mead_name("M003_028_3_1", "param/M003_028_3_1.npy");
///   // n.subject "M003", n.sentence 28, n.emotion 3 ("surprised"), n.intensity 1 ("level_2")
///
/// The loader (io/dataset_loader.hpp, layout "3dmead") reads only the files' headers: the
/// parameters are turned into vertices one sequence at a time by preprocess/mead_layout.hpp.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"

namespace lipbench::io {

struct FlameModel;

/// The layout's frame rate (EMOTE's mead_25fps reconstruction; ProbTalk3D configs/data/mead_pred.yaml
/// video_framerate: 25), frames per second.
inline constexpr double kMeadFps = 25.0;
/// Parameters per frame: 300 shape + 100 expression + 3 jaw (process_animation.py).
inline constexpr int64_t kMeadWidth = 403;

/// ProbTalk3D's emotion codes (process_animation.py emo_dict): 0 neutral, 1 happy, 2 sad,
/// 3 surprised, 4 fear, 5 disgusted, 6 angry, 7 contempt.
const std::vector<std::string>& mead_emotions();
/// Its intensity codes (intensity_dict): 0 level_1, 1 level_2, 2 level_3 (MEAD's folder names).
const std::vector<std::string>& mead_intensities();

/// A sequence's name split into its fields.
struct MeadName {
  std::string subject;    ///< "M003"
  std::string sequence;   ///< "028" as written
  int sentence = 0;       ///< 28: int(key.split("_")[1]), as ProbTalk3D's data loader reads it
  int emotion = 0;        ///< code 0..7
  int intensity = 0;      ///< code 0..2
  const std::string& emotion_name() const { return mead_emotions()[static_cast<size_t>(emotion)]; }
  const std::string& intensity_name() const { return mead_intensities()[static_cast<size_t>(intensity)]; }
};

/// Parses `<subject>_<seq>_<emotion>_<intensity>` (a file stem). \throw FormatError(file, ...) when
/// the stem has not four fields, the sequence is not a number, or a code is outside the tables.
MeadName parse_mead_name(const std::string& stem, const std::string& file);

/// A ProbTalk3D split file (framework/data/utils.py get_split_keyids: readlines, strip): the
/// subjects it lists, blank lines dropped. \throw InputError (cannot open), FormatError (a line
/// with a space or an underscore inside, which cannot be a subject of the layout's names)
std::vector<std::string> read_mead_split_file(const std::string& path);

/// ProbTalk3D's split lists @ c7d157a, for a folder that has no split files: "pred" → the 32
/// subjects of mead-splits-pred/train (= val = test), "rest" → mead-splits-pred/rest (15),
/// "prior-train" / "prior-val" / "prior-test" → mead-splits-prior (32 / 7 / 8).
const std::map<std::string, std::vector<std::string>>& mead_split_subjects();

/// The sentence-level split of ProbTalk3D's second stage (framework/data/mead.py load_data): for
/// `split` "train" / "val" / "test", whether a sequence belongs: neutral (emotion 0) sentences
/// 1–32 / 33–36 / 37–40, the other emotions 1–24 / 25–27 / 28–30 (and 0, which range(33)
/// holds, for train). False for another split name.
bool in_mead_sentence_split(const std::string& split, const MeadName& n);

/// True when `dir` holds a param/ folder with at least one .npy file.
bool looks_like_mead(const std::string& dir);

/// Loads the layout: one Sequence per param/*.npy (header only: `vertices` has the frame count and
/// the model's vertex count but no data; `source` is the parameter file), each subject's template
/// the model's zero-parameter mesh (v_template, ProbTalk3D's evaluation.py compares with
/// flame_zero_pose) unless templates.pkl is beside param/, the model's faces, the splits
/// (ProbTalk3D's files when present, else mead_split_subjects): train/val/test (sentence level
/// over the "pred" subjects), prior-train/prior-val/prior-test and rest (every sequence).
/// \throw OptionError("flame_model") when `model` is null; FormatError naming the file for a bad
/// name or a shape that is not (1, T, 403) / (T, 403) of float32/float64.
Dataset load_mead(const std::string& dir, const FlameModel* model, double data_fps, bool load_audio);

}  // namespace lipbench::io
