#pragma once
/// \file imitator.hpp
/// The in-house Imitator network (docs/MODEL.md): wav2vec 2.0 audio encoder with FaceFormer's
/// interpolation to 30 fps, the autoregressive viseme decoder with a key/value cache, and the
/// motion decoder. Weights memory-mapped from a lipbench safetensors model file.
///
///   ImitatorModel m = ImitatorModel::load("imitator.safetensors");
///   std::vector<float> feats = m.viseme_features(audio.data(), audio.size());   // T30 × 64
///   std::vector<float> verts = m.predict(audio.data(), audio.size(), template_xyz, 2);
///
///   // The official adaptation protocol (docs/MODEL.md "Feature options"): exactly the reference's
///   // frame count, and the train-mode dropout under which the official code caches the features.
///   FeatureOptions o;
///   o.style_token = style.data();   // when features_depend_on_style()
///   o.frames = reference_frames;    // the ground truth's 30 fps frame count
///   o.dropout = 0.1;                // nn.Dropout / MultiheadAttention p of the released decoder
///   o.seed = 7;
///   std::vector<float> cached = m.viseme_features(audio.data(), audio.size(), o);  // frames × 64
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "runner/config.hpp"
#include "runner/model.hpp"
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
  int t30 = 0;  ///< output frames: int(T50/50·30), or FeatureOptions::frames when that is > 0
  /// Set to true before the call to record the dropout masks of a FeatureOptions::dropout > 0 pass
  /// in `dropout_keep` (off by default: T30 = 300 at feature_dim 64 draws about 35 million flags).
  bool record_dropout = false;
  /// Every keep flag drawn (1 kept, 0 dropped), in draw order (docs/MODEL.md "Draw order").
  std::vector<uint8_t> dropout_keep;
};

/// Options of ImitatorModel::viseme_features beyond the audio (docs/MODEL.md "Feature options").
/// The defaults give the features of the official `predict` (bit-identical to the two-argument
/// form); `frames` and `dropout` reproduce the official adaptation's `style_forward`.
struct FeatureOptions {
  /// feature_dim floats: the decoder's token 0 after the first step when the config's first_token
  /// is "style" (required then; ignored for "zeros"). Not owned.
  const float* style_token = nullptr;
  /// 0: T30 = int(T50/50·30) output frames (FaceFormer's rule, the official predict); > 0: the CNN
  /// features are interpolated to exactly `frames` 30 fps frames and the decoder runs `frames`
  /// steps (style_forward's frame_num = the reference's ground-truth frame count). < 0: InputError.
  int frames = 0;
  /// Train-mode (inverted) dropout probability in the viseme decoder, in [0, 1): the positional
  /// encoding's dropout and, in every decoder layer, the self- and cross-attention weights,
  /// dropout1/2/3 and the feed-forward dropout. 0 = off (bit-identical to no options). The audio
  /// encoder (wav2vec 2.0) stays in eval mode either way (docs/MODEL.md says why).
  double dropout = 0;
  /// Seed of the dropout masks (xoshiro256** seeded through splitmix64; unused when dropout = 0).
  /// The same seed gives the same features for every thread count.
  uint64_t seed = 0;
};

class ImitatorModel {
 public:
  /// Opens, validates (whisper-style: unknown / missing / mis-shaped tensors name the tensor, got
  /// vs expected) and folds weight norm. \throw InputError / FormatError naming the file.
  static ImitatorModel load(const std::string& path);
  /// The same from tensors already read (runner::read_tensor_table: a lipbench model file, or a
  /// released Lightning checkpoint with its names mapped to MODEL.md's) and the configuration
  /// (the file's metadata, or inferred: runner/families.hpp). `table` is copied (views and owner).
  static ImitatorModel load(const TensorTable& table, const ImitatorConfig& config);
  /// Whether the table holds the positional conv's weight norm under PyTorch's newer names
  /// (parametrizations.weight.original0/1) instead of weight_g / weight_v.
  static bool parametrized_pos_conv(const TensorTable& table);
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
  /// The same with options: returns frames × feature_dim features (frames = o.frames when > 0,
  /// else T30). \throw InputError naming the option when o.frames < 0 or o.dropout is outside
  /// [0, 1), as above for short audio or a missing style token.
  std::vector<float> viseme_features(const float* audio, size_t n, const FeatureOptions& o,
                                     Trace* trace = nullptr) const;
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
