#pragma once
/// \file flame.hpp
/// The FLAME layer: vertices from FLAME parameters (docs/FORMATS.md "FLAME parameters"), as the
/// public PyTorch implementations compute them (smplx @ 1265df7 smplx/lbs.py `lbs`, which
/// FLAME_PyTorch @ 5a85f60 imports):
///
///   io::FlameModel m = io::read_flame_model("generic_model.pkl");
///   FlameParams p(T);                       // every parameter zero: the template, T times
///   p.expression = ...; p.expression_count = 100; p.jaw_pose = ...;
///   std::vector<float> v = flame_vertices(m, p);   // T × V × 3, metres
///
/// Per frame: v_shaped = v_template + shapedirs · [shape (300), expression (K − 300)]; joints =
/// J_regressor · v_shaped (the shaped mesh, expression included; the file's `J` is not used);
/// rotations by Rodrigues' formula from the axis-angle poses [global, neck, jaw, left eye, right
/// eye], with smplx's ε (the angle is ‖r + 1e-8‖, each component shifted); v_posed = v_shaped +
/// posedirs · vec(R_1..R_4 − I); the kinematic chain G_j = G_parent · [R_j | J_j − J_parent], its
/// transforms relative to the rest joints A_j = G_j − [0 | G_j · J_j]; linear blend skinning
/// v = Σ_j w_vj A_j · [v_posed; 1]; then + translation. The sums over the coefficients and the
/// pose features run in float32 (as the PyTorch layers do), each element in coefficient order, so
/// a frame's vertices depend only on its parameters; the per-frame rotations, the chain and the
/// skinning sums run in double, rounded to float32 at the end.
#include <cstdint>
#include <vector>

#include "io/flame_model.hpp"

namespace lipbench::preprocess {

/// FLAME 2020's split of the shape directions: the first 300 are identity shape, the rest
/// expression (100 in FLAME 2020 and 2023).
inline constexpr int64_t kFlameShapeSpace = 300;

/// T frames of FLAME parameters, row-major per frame. A block left empty is zero for every
/// frame; shape and expression may hold fewer coefficients than the model (the rest are zero).
struct FlameParams {
  explicit FlameParams(int64_t count = 0) : frames(count) {}
  int64_t frames = 0;
  int64_t shape_count = 0;          ///< coefficients per frame in `shape` (≤ 300)
  int64_t expression_count = 0;     ///< coefficients per frame in `expression` (≤ K − 300)
  std::vector<float> shape;         ///< T × shape_count
  std::vector<float> expression;    ///< T × expression_count
  std::vector<float> global_pose;   ///< T × 3 axis-angle (root joint)
  std::vector<float> neck_pose;     ///< T × 3
  std::vector<float> jaw_pose;      ///< T × 3
  std::vector<float> eye_pose;      ///< T × 6: left eye, then right eye
  std::vector<float> translation;   ///< T × 3, metres
};

/// A shaped identity: v_template + Σ_k shape_k · shapedirs_k over the 300 identity directions (in
/// float32, k in order, a zero coefficient skipped): the start of every frame with that shape.
struct FlameIdentity {
  std::vector<float> shape;  ///< the 300 coefficients (a layout's fewer padded with zeros)
  std::vector<float> mesh;   ///< V × 3
};

/// The 300 identity coefficients of frame t of `p` as flame_vertices reads them (zero-padded;
/// all zero without a shape block).
std::vector<float> flame_identity_key(const FlameParams& p, int64_t t);

/// The identities of `shapes` (each 300 coefficients) in one pass through the model's identity
/// directions: of n identities, each direction is read from memory once, not n times. The same
/// bits as flame_vertices' own sums (the kernels' one exception, a −0 that stays ±0 through every
/// product, comes out +0: preprocess/flame_kernels.hpp; no vertex it leads to differs). 	hrow InputError for a shape that is not 300 finite
///        values; FormatError(m.source, ...) for a model with fewer than 300 shape directions
std::vector<FlameIdentity> flame_identities(const io::FlameModel& m, const std::vector<std::vector<float>>& shapes);

/// Vertices T × V × 3 (float32) of `p` through model `m`, computed `chunk` frames at a time over
/// `threads` threads (results do not depend on either). `known`, when given, is an identity
/// computed before (flame_identities): the frames whose shape coefficients equal its `shape`
/// start from its mesh instead of summing the identity directions again (the same bits).
/// \throw InputError(InputName("FLAME parameters"), ...) when a block's size does not match its
///        count and the frame count, a count exceeds the model's directions, or a value is not
///        finite (naming the block and the frame); FormatError(m.source, ...) when the model has
///        fewer than 300 shape directions or not 5 joints.
std::vector<float> flame_vertices(const io::FlameModel& m, const FlameParams& p, int threads = 1, int64_t chunk = 64,
                                  const FlameIdentity* known = nullptr);

}  // namespace lipbench::preprocess
