#pragma once
/// \file wav2vec2.hpp
/// The wav2vec 2.0 audio encoder every model family shares (Imitator, FaceFormer, CodeTalker):
/// the base architecture as HuggingFace's Wav2Vec2Model computes it (feat_extract_norm "group",
/// post-LN encoder), in the three steps between which each family puts its own frame-rate rule:
///
///   Wav2Vec2Encoder enc;
///   enc.bind(cfg, "audio_encoder.", false, get);        // get(name) → const float* (the family's lookup)
///   ...                                                   // the family checks every weight for NaN/Inf
///   enc.finalize(path);                                   // folds the positional conv's weight norm
///   FloatBuffer f = enc.features(audio, n);               // (1) normalise + CNN: T50 × conv_dim.back()
///   FloatBuffer x = family_rule(f);                       // (2) 50→30 interpolation, BIWI's even cut, or nothing
///   FloatBuffer h = enc.encode(std::move(x), T);          // (3) projection, pos conv, layers: T × hidden_size
///
/// Tensor names under the prefix are HuggingFace's (`feature_extractor.conv_layers.L.conv.weight`, ...,
/// `encoder.layers.L.final_layer_norm.bias`), the names the families' official state_dicts hold.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "runner/kernels.hpp"

namespace lipbench::runner {

/// Sizes of a wav2vec 2.0 encoder; defaults are wav2vec 2.0 base (facebook/wav2vec2-base-960h).
struct Wav2Vec2Config {
  std::vector<int> conv_dim{512, 512, 512, 512, 512, 512, 512};
  std::vector<int> conv_kernel{10, 3, 3, 3, 3, 2, 2};
  std::vector<int> conv_stride{5, 2, 2, 2, 2, 2, 2};
  int hidden_size = 768;
  int num_layers = 12;
  int num_heads = 12;
  int intermediate_size = 3072;
  int pos_conv_kernel = 128;
  int pos_conv_groups = 16;
};

/// Every tensor of the encoder, name (with `prefix`) → shape. `parametrized_pos_conv` selects
/// `parametrizations.weight.original0/1` (torch ≥ 2.1's weight norm) instead of `weight_g/weight_v`.
std::map<std::string, std::vector<int64_t>> wav2vec2_expected_tensors(const Wav2Vec2Config& c, const std::string& prefix,
                                                                      bool parametrized_pos_conv);

/// LIPBENCH_PROFILE=1 prints the time of each stage of a forward pass to stderr.
class StageClock {
 public:
  StageClock();
  void lap(const char* stage);

 private:
  bool on_;
  std::chrono::steady_clock::time_point t_;
};

class Wav2Vec2Encoder {
 public:
  /// name → float32 data of the tensor (the family's lookup: converts other dtypes, records the
  /// span for its NaN check, throws for a missing tensor).
  using Lookup = std::function<const float*(const std::string&)>;
  /// Looks every tensor up (in a fixed order: feature extractor, projection, positional conv,
  /// encoder LayerNorm, layers) and permutes the convolution weights. Nothing is computed from
  /// the values until finalize().
  void bind(const Wav2Vec2Config& c, const std::string& prefix, bool parametrized_pos_conv, const Lookup& get);
  /// Folds the positional conv's weight norm: W[o,i,k] = g[k]·v[o,i,k]/‖v[:,:,k]‖. Call after the
  /// weights were checked for NaN/Inf. \throw FormatError(path) for a kernel position where v is all zero.
  void finalize(const std::string& path);

  const Wav2Vec2Config& config() const noexcept { return c_; }
  /// CNN output frames (50 per second) for n samples (0 when too short).
  int cnn_frames(size_t n) const noexcept;
  /// Step 1: per-utterance normalisation ((x − mean)/sqrt(var + 1e-7), population variance, in
  /// double) and the convolutional feature extractor: cnn_frames(n) × conv_dim.back(), after the
  /// last GELU. n must give at least one frame.
  FloatBuffer features(const float* audio, size_t n) const;
  /// Step 3: x (T × conv_dim.back(), overwritten) → T × hidden_size, the last encoder layer's output:
  /// feature projection (LayerNorm, Linear), positional conv ("same" pad, the last frame dropped for an
  /// even kernel) + GELU added, encoder LayerNorm, post-LN transformer layers (exact GELU).
  FloatBuffer encode(FloatBuffer&& x, int T) const;

 private:
  struct Layer {
    const float *qw, *qb, *kw, *kb, *vw, *vb, *ow, *ob;
    const float *ln_w, *ln_b, *ff1_w, *ff1_b, *ff2_w, *ff2_b, *fln_w, *fln_b;
  };
  Wav2Vec2Config c_;
  std::string pc_name_;                // the weight_v tensor's name, for the error message
  std::vector<FloatBuffer> conv_w_;    // permuted [O, K·Cin]
  ConvStack stack_;                    // views of conv_w_ and the GroupNorm affine
  const float *fp_ln_w_ = nullptr, *fp_ln_b_ = nullptr, *fp_w_ = nullptr, *fp_b_ = nullptr;
  const float *pos_g_ = nullptr, *pos_v_ = nullptr;  // weight_v [H, H/groups, K], used in place
  std::vector<float> pos_scale_;       // weight norm per tap: g[k] / ‖v[:,:,k]‖
  const float* pos_b_ = nullptr;
  const float *enc_ln_w_ = nullptr, *enc_ln_b_ = nullptr;
  std::vector<Layer> layers_;
};

}  // namespace lipbench::runner
