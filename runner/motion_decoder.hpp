#pragma once
/// \file motion_decoder.hpp
/// Imitator's motion decoder (seed section 3.3): style = obj_vector · one_hot (Linear 8→64, no
/// bias) added to every viseme feature, 4 × [Linear(64→64) + LeakyReLU(slope)], then
/// final_out_layer Linear(64 → V·3), the subject's motion deformation basis. Outputs are vertex
/// offsets in meters (the caller adds the template).
///
/// All matrices are row-major in PyTorch's [out, in] order, float32.
///
///   MotionDecoder m = ...;                       // filled by ImitatorModel::load
///   std::vector<float> s = m.style_for_condition(2);
///   std::vector<float> off(T * m.vertice_dim);
///   m.forward(features.data(), T, s.data(), off.data());
#include <array>
#include <vector>

namespace lipbench::io {
class SafeTensors;
}

namespace lipbench::runner {

struct MotionDecoder {
  int feature_dim = 64;
  int num_classes = 8;
  int vertice_dim = 0;
  float leaky_slope = 0.01f;
  std::vector<float> obj_vector;               ///< [feature_dim, num_classes]
  std::array<std::vector<float>, 4> weight;    ///< vertice_map_r.decoder.{0,2,4,6}.weight [fd, fd]
  std::array<std::vector<float>, 4> bias;      ///< vertice_map_r.decoder.{0,2,4,6}.bias [fd]
  std::vector<float> final_weight;             ///< vertice_map_r.final_out_layer.weight [vertice_dim, fd]
  std::vector<float> final_bias;               ///< vertice_map_r.final_out_layer.bias [vertice_dim]

  /// obj_vector's column `condition` (= obj_vector · one_hot(condition)), length feature_dim.
  /// \throw InputError when condition is outside [0, num_classes).
  std::vector<float> style_for_condition(int condition) const;
  /// obj_vector · w for an arbitrary weight vector over the classes (length num_classes).
  std::vector<float> style_for_weights(const std::vector<float>& w) const;
  /// features: T × feature_dim viseme features (before the style is added); style: feature_dim;
  /// offsets: T × vertice_dim out. Large product through cblas_sgemm.
  void forward(const float* features, int T, const float* style, float* offsets) const;
  /// template_xyz (vertice_dim) + forward(features): T × vertice_dim vertices, T = features / feature_dim.
  std::vector<float> vertices(const std::vector<float>& features, const float* style, const float* template_xyz) const;
  /// The last hidden activations H (T × feature_dim, after the 4th LeakyReLU) for `style`.
  void hidden(const float* features, int T, const float* style, float* H) const;
};

/// The motion decoder's tensors of a model file (obj_vector.weight, vertice_map_r.decoder.{0,2,4,6}.*,
/// vertice_map_r.final_out_layer.*); feature_dim, num_classes and vertice_dim are taken from the
/// shapes (other tensors of the file are ignored). Used by `lipbench adapt` without the audio side.
/// \throw FormatError(st.path(), "tensor 'x' is missing" / "... has wrong shape: got [..], expected [..]")
MotionDecoder read_motion_decoder(const io::SafeTensors& st, float leaky_slope);

}  // namespace lipbench::runner
