#pragma once
/// \file blendshape_basis.hpp
/// A blendshape basis: a neutral mesh and one named delta per channel, any topology
/// (docs/FORMATS.md "Blendshape predictions"). Predictions of blendshape weights (T, C) become
/// vertices neutral + Σ_c w_c · delta_c (pipeline/param_predictions.hpp).
///
///   io::BlendshapeBasis b = io::read_blendshape_basis("EmoTalk.npz", io::blendshape_order("emotalk"));
///   io::BlendshapeBasis b = io::read_blendshape_basis("arkit_meshes/", {});   // neutral.obj + jawOpen.obj ...
///
/// Formats:
/// - `.npz` as UniTalker stores one (X-niper/UniTalker @ 2148113, loss/loss.py BlendShapeLoss):
///   `meanshape` (V, 3) or (V·3,), `blendshape` (C, V, 3) or (C, V·3), the rows in the order
///   `npz_order` names (the file holds no names);
/// - a folder of meshes (.obj, .ply, .off): `neutral.<ext>` and one `<channel>.<ext>` per channel,
///   named by channel (ARKit's names: `jawOpen.obj`, ...); each delta is the mesh minus the neutral.
#include <cstdint>
#include <string>
#include <vector>

namespace lipbench::io {

struct BlendshapeBasis {
  std::string source;               ///< the file or folder, for errors and the JSON
  std::string kind;                 ///< "npz" or "meshes"
  int64_t vertices = 0;             ///< V
  std::vector<std::string> names;   ///< C channel names, in the order of `deltas`
  std::vector<float> neutral;       ///< V × 3
  std::vector<float> deltas;        ///< C × V × 3
};

/// The 52 ARKit blendshape names in EmoTalk's order (psyai-net/EmoTalk_release @ 5179b27 render.py
/// `model_bsList`: alphabetical), the order of EmoTalk's 3D-ETF weights and of UniTalker's
/// `3DETF_blendshape_weight` annotations.
const std::vector<std::string>& emotalk_channels();

/// A channel order as `--pred-params blendshapes:ORDER` spells it: `emotalk` (alias `unitalker`),
/// `@FILE` (one name per line, or comma-separated), or the names joined by commas. Names are
/// case-sensitive; a name given twice is refused. \throw OptionError(option, ...) for an empty
/// order or a repeated name; InputError(FILE, ...) when the file cannot be read
std::vector<std::string> blendshape_order(const std::string& spec, const std::string& option = "pred_params");

/// Reads a basis (`npz_order`: the names of an .npz basis's rows, unused for a mesh folder).
/// \throw NotFoundError when `path` does not exist; FormatError(path, ...) for a missing key, shapes
///        that do not fit, a row count other than npz_order's, non-finite values, a folder without
///        `neutral.*`, meshes of other vertex counts than the neutral (naming the file), two files of
///        one channel
BlendshapeBasis read_blendshape_basis(const std::string& path, const std::vector<std::string>& npz_order);

}  // namespace lipbench::io
