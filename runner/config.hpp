#pragma once
/// \file config.hpp
/// The Imitator configuration stored in a lipbench model file's safetensors `__metadata__`
/// ("format": "lipbench-imitator-v1", "config": JSON string). Keys as docs/MODEL.md; conv_dim,
/// conv_kernel and conv_stride are lists with one entry per feature-extractor layer (a single
/// integer conv_dim is broadcast to every layer).
///
///   ImitatorConfig c = ImitatorConfig::from_json(text, "model.safetensors");
///   auto table = c.expected_tensors(false);   // name → shape, for SafeTensors::validate
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "runner/wav2vec2.hpp"

namespace lipbench::runner {

inline constexpr const char* kImitatorFormat = "lipbench-imitator-v1";

struct ImitatorConfig {
  std::vector<int> conv_dim{512, 512, 512, 512, 512, 512, 512};
  std::vector<int> conv_kernel{10, 3, 3, 3, 3, 2, 2};
  std::vector<int> conv_stride{5, 2, 2, 2, 2, 2, 2};
  int hidden_size = 768;
  int num_layers = 12;
  int num_heads = 12;
  int intermediate_size = 3072;
  int pos_conv_kernel = 128;
  int pos_conv_groups = 16;
  int feature_dim = 64;        ///< viseme feature / decoder width
  int decoder_heads = 4;
  int decoder_ffn = 128;
  int decoder_layers = 1;
  int num_identity_classes = 8;
  int vertice_dim = 15069;     ///< V·3
  double leaky_slope = 0.01;
  double input_fps = 50.0;     ///< audio feature rate of the CNN
  double output_fps = 30.0;    ///< motion rate
  std::string positional_encoding = "imitator-constant";  ///< or "sinusoidal"
  /// Decoder token 0: "zeros" (zeros at every step: the official code since its style-leak fix)
  /// or "style" (the code the released checkpoint was trained with: zeros at step 0, then the
  /// style embedding obj_vector·one_hot from step 1 on). docs/MODEL.md "The official code".
  std::string first_token = "zeros";
  /// The training subjects in one-hot order (optional key "train_subjects": one distinct non-empty
  /// name per identity class; tools/export_imitator.py takes them from the run's yaml,
  /// tools/train_tiny_imitator.py from the dataset's train split). Empty: the file does not say.
  std::vector<std::string> train_subjects;

  /// Parses and checks (positive sizes, divisibility of heads, known encoding).
  /// \throw FormatError(file, "config: ...") naming the bad key.
  static ImitatorConfig from_json(const std::string& text, const std::string& file);
  std::string to_json() const;
  /// Every tensor the model reads, name → shape (official names, no `nn_model.` prefix).
  /// `parametrized_pos_conv` selects parametrizations.weight.original0/1 instead of weight_g/v.
  std::map<std::string, std::vector<int64_t>> expected_tensors(bool parametrized_pos_conv) const;
  /// The sizes of the audio encoder (conv_*, hidden_size, num_layers, num_heads, intermediate_size,
  /// pos_conv_*) as the shared wav2vec 2.0 encoder takes them (runner/wav2vec2.hpp).
  Wav2Vec2Config wav2vec2() const;
  /// Tensors a checkpoint may carry that the model ignores (PPE.pe, masked_spec_embed, lm_head.*).
  static bool ignored_tensor(const std::string& name);
};

}  // namespace lipbench::runner
