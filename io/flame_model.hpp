#pragma once
/// \file flame_model.hpp
/// The arrays of a FLAME model file (docs/FORMATS.md "FLAME model files"), as the FLAME layer
/// (preprocess/flame.hpp) computes with them:
///
///   io::FlameModel m = io::read_flame_model("generic_model.pkl");   // FLAME 2020 or 2023
///   // m.vertices == 5023, m.shape_dirs == 400 (300 shape + 100 expression), m.joints == 5
///
/// The file is a pickle of a dict, read with lipbench's allow-listed unpickler (io/pickle.hpp):
/// FLAME 2020's `generic_model.pkl` (Python 2) stores `v_template` and `shapedirs` as chumpy
/// arrays and `J_regressor` as a scipy.sparse csc_matrix, FLAME 2023's as plain arrays; both read
/// alike, nothing in them is executed. Every array is rounded to float32 on reading, as the
/// public PyTorch implementations do (smplx's `to_tensor(..., dtype=torch.float32)`), and the
/// file's `kintree_table[0][0]` is replaced by −1 (FLAME_PyTorch and smplx both do: FLAME 2020
/// stores 2**32 − 1 there). The file's `J` (the rest joints) is never read: joints come from
/// `J_regressor` applied to the shaped mesh.
///
/// A `.npz` archive with the same keys (np.savez; J_regressor a dense J × V array) reads alike:
/// `lipbench synth --preset mead-mini` writes its synthetic model so, as C++ cannot write chumpy
/// pickles (docs/FORMATS.md "FLAME model files").
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace lipbench::io {

struct FlameModel {
  std::string source;                          ///< the file, for errors
  int64_t vertices = 0;                        ///< V (5023)
  int64_t shape_dirs = 0;                      ///< K: shape then expression directions (400 = 300 + 100)
  int64_t pose_dirs = 0;                       ///< P = 9 · (joints − 1) (36)
  int64_t joints = 0;                          ///< J (5: global, neck, jaw, left eye, right eye)
  std::vector<float> v_template;               ///< V × 3
  std::vector<float> shapedirs;                ///< K × V × 3: direction-major (the file's V × 3 × K, transposed)
  std::vector<float> posedirs;                 ///< P × V × 3: direction-major (the file's V × 3 × P, transposed)
  std::vector<float> j_regressor;              ///< J × V, dense
  std::vector<float> weights;                  ///< V × J skinning weights
  std::vector<int32_t> parents;                ///< J; parents[0] = −1
  std::vector<std::array<int32_t, 3>> faces;   ///< F triangles
  /// How the file stores J_regressor, for `inspect` and the result JSON: "csc", "csr" (a scipy
  /// sparse matrix) or "dense".
  std::string j_regressor_storage;
  int64_t j_regressor_nonzeros = 0;
};

/// Reads a FLAME model pickle (FLAME 2020 generic_model.pkl, FLAME 2023, or any file with the same
/// keys: f, v_template, shapedirs, posedirs, J_regressor, kintree_table, weights), or a `.npz`
/// with those keys.
/// \throw NotFoundError(path, ...) when the file does not exist; FormatError(path, reason) naming
///        the key for a missing key, a shape that does not fit the others ("shapedirs has shape
///        (5023, 3) but v_template (5023, 3) needs (5023, 3, K)"), non-finite values, a face or
///        sparse index outside its range, or a kinematic tree whose parents do not precede their
///        children.
FlameModel read_flame_model(const std::string& path);

class PyValue;
/// read_flame_model of a pickle already read (`path` names it in errors).
FlameModel flame_model_from_pickle(const PyValue& root, const std::string& path);

/// True when `keys` (a pickle dict's str keys) are those of a FLAME model file: inspect uses it
/// to recognise one.
bool looks_like_flame_model(const std::vector<std::string>& keys);

}  // namespace lipbench::io
