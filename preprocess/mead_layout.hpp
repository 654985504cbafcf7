#pragma once
/// \file mead_layout.hpp
/// 3D MEAD's ground truth as vertices (io/mead_layout.hpp reads the layout; docs/FORMATS.md
/// "3D MEAD"), and `lipbench synth --preset mead-mini`.
///
///   io::FlameModel m = io::read_flame_model("generic_model.pkl");
///   VertexArray v = mead_vertices(m, "mead/param/M003_001_0_0.npy");   // T × 5023 × 3, metres
///
/// The conversion is ProbTalk3D's pre_process/param_to_vert.py (@ c7d157a) through
/// FLAME_PyTorch: shape = columns 0:300, expression = 300:400, and pose_params = [0, 0, 0,
/// jaw (400:403)]. FLAME_PyTorch's forward reads pose_params[:, :3] as the global rotation (the
/// script's "neck pose" zeros land there) and takes the neck and eye poses and the translation
/// from its zero buffers. So: global, neck and eye poses zero, jaw from the file, no translation.
#include <cstdint>
#include <string>

#include "core/vertex_array.hpp"
#include "io/flame_model.hpp"
#include "preprocess/flame.hpp"
#include "preprocess/synth.hpp"

namespace lipbench::preprocess {

/// How the parameters are turned into vertices.
struct MeadConversion {
  /// Identity shape coefficients used (columns 0:300). 300: param_to_vert.py; 0: ProbTalk3D's
  /// evaluation.py (zero shape).
  int64_t shape = 300;
  /// Expression coefficients used (columns 300:300 + n, the rest zero). 100: param_to_vert.py;
  /// 50: evaluation.py (`motion_gt[:, :, 300:350]`, then 50 zeros).
  int64_t expression = 100;
};

/// FlameParams (preprocess/flame.hpp) of T frames of 403 parameters (`p`, T × 403 row-major).
FlameParams mead_flame_params(const float* p, int64_t T, const MeadConversion& c = {});

/// The vertices of one parameter file of the layout (T × V × 3 float32, metres, owned).
/// \throw FormatError(file, ...) for a shape other than (1, T, 403) / (T, 403), or a NaN/Inf
///        parameter ("frame 12: parameter 401 (jaw) is NaN").
VertexArray mead_vertices(const io::FlameModel& m, const std::string& file, const MeadConversion& c = {}, int threads = 1);

/// `--preset mead-mini` (generate_synth calls it): a small 3D MEAD-like set in ProbTalk3D's layout:
/// param/<subj>_<seq>_<emotion>_<intensity>.npy (1, T, 403) float32 at 25 fps, wav/ (int16,
/// espeak-ng's 22050 Hz), regions/lve.txt and fdd.txt, generic_model.npz (a synthetic FLAME model
/// with FLAME 2020's layout: 5023 vertices, 9976 faces, 400 shape directions, 36 pose directions,
/// 5 joints; lipbench cannot ship FLAME), synth.json. Subjects M003 and W009 (ProbTalk3D's "pred"
/// subjects) say test sentences (neutral 037, 038; happy, sad, angry × levels 1–3 on 028, 029),
/// M032 (a "rest" subject) two. Same atomicity and determinism as generate_synth.
SynthSummary generate_synth_mead(const SynthOptions& opt);

/// The synthetic FLAME model of mead-mini, deterministic in `seed`: a head of FLAME 2020's sizes
/// with smooth random shape and expression directions, pose correctives and skinning weights
/// over the five joints (global, neck, jaw, eyes).
io::FlameModel synthetic_flame_model(uint64_t seed);

/// Writes `m` as a .npz with the FLAME keys (f uint32, v_template / shapedirs / posedirs /
/// J_regressor / weights float64, kintree_table int64), as np.savez would.
void write_flame_npz(const io::FlameModel& m, const std::string& path);

}  // namespace lipbench::preprocess
