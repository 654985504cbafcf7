#pragma once
/// \file imitator.hpp
/// The in-house Imitator network (docs/MODEL.md): wav2vec 2.0 audio encoder with FaceFormer's
/// interpolation to 30 fps, the autoregressive viseme decoder with a key/value cache, and the
/// motion decoder. Weights memory-mapped from a lipbench safetensors model file.
///
///   ImitatorModel m = ImitatorModel::load("imitator.safetensors");
///   std::vector<float> feats = m.viseme_features(audio.data(), audio.size());   // T30 × 64
///   std::vector<float> verts = m.predict(audio.data(), audio.size(), template_xyz, 2);
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "runner/config.hpp"
#include "runner/motion_decoder.hpp"

namespace lipbench::runner {

/// Intermediate activations, filled when a Trace* is passed (row-major, time-major).
struct Trace {
  std::vector<float> cnn;       ///< T50 × conv_dim.back(), after the last GELU
  std::vector<float> interp;    ///< T30 × conv_dim.back(), after interpolation
  std::vector<float> encoder;   ///< T30 × hidden_size, after the last encoder layer
  std::vector<float> memory;    ///< T30 × feature_dim, after audio_feature_map
  std::vector<float> viseme;    ///< T30 × feature_dim, decoder outputs (before style)
  int t50 = 0;
  int t30 = 0;
};

class ImitatorModel {
 public:
  /// Opens, validates (whisper-style: unknown / missing / mis-shaped tensors name the tensor, got
  /// vs expected) and folds weight norm. \throw InputError / FormatError naming the file.
  static ImitatorModel load(const std::string& path);
  ImitatorModel(ImitatorModel&&) noexcept;
  ImitatorModel& operator=(ImitatorModel&&) noexcept;
  ~ImitatorModel();

  const ImitatorConfig& config() const noexcept;
  const std::string& path() const noexcept;
  const MotionDecoder& motion() const noexcept;
  MotionDecoder& motion() noexcept;

  /// Number of 30 fps output frames for `n` samples at 16 kHz (0 when the audio is too short).
  int output_frames(size_t n) const noexcept;
  /// Audio: mono float32 at 16 kHz, not normalised (normalised here per utterance).
  /// Returns T30 × feature_dim viseme features. `style_token` (feature_dim) is the decoder's
  /// token 0 after the first step when the config's first_token is "style" (the released code;
  /// pass the style of the condition, motion().style_for_condition(c)); required then, ignored
  /// for "zeros". \throw InputError when the audio is too short or the style token is missing.
  std::vector<float> viseme_features(const float* audio, size_t n, Trace* trace = nullptr,
                                     const float* style_token = nullptr) const;
  /// Whether viseme_features needs the style token (config first_token "style").
  bool features_depend_on_style() const noexcept;
  /// Vertices (T30 × vertice_dim) = template (vertice_dim) + motion offsets for `condition`.
  std::vector<float> predict(const float* audio, size_t n, const float* template_xyz, int condition,
                             Trace* trace = nullptr) const;

 private:
  struct Impl;
  explicit ImitatorModel(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// Sets the number of threads used by the runner's kernels and OpenBLAS (≥ 1). Results are
/// bit-identical for every count.
void set_runner_threads(int n);

}  // namespace lipbench::runner
