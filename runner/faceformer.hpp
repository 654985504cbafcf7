#pragma once
/// \file faceformer.hpp
/// The FaceFormer family (EvelynFan/FaceFormer @ dfaea81, faceformer.py + wav2vec.py; docs/MODEL.md
/// "FaceFormer"): the wav2vec 2.0 encoder (runner/wav2vec2.hpp), audio_feature_map, and the
/// autoregressive decoder with the periodic positional encoding, the ALiBi-style temporal bias and
/// the alignment memory mask, for the two set-ups of the official code:
///   vocaset  30 fps, period 30, features interpolated 50→30, memory mask open at [t, t];
///   biwi     25 fps, period 25, an odd feature count loses its last feature, mask open at [t, 2t..2t+1].
/// Sizes come from the tensor shapes (vertice_dim, feature_dim, training subjects, the wav2vec 2.0
/// sizes); the set-up from LoadOptions::dataset or, when empty, from PPE.pe's length (630 rows:
/// period 30, vocaset; 625: period 25, biwi) or feature_dim (64 / 128).
///
///   runner::TensorTable t = ...;                      // the state_dict, official names
///   auto m = runner::load_faceformer(t, {});          // validates, binds, checks for NaN
///   std::vector<float> v = m->predict(audio, n, template_xyz, 3);   // T × vertice_dim, meters
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "runner/model.hpp"

namespace lipbench::runner {

/// The tensor table (name → shape) of a FaceFormer checkpoint with the sizes of `t` for `dataset`
/// ("vocaset", "biwi", or "" = recognised as load_faceformer does). Sizes that `t` does not show
/// take the official full-size values (wav2vec 2.0 base; vertice_dim 15069 / 70110, feature_dim
/// 64 / 128, 8 / 6 subjects). `audio_encoder.masked_spec_embed` is not listed: a checkpoint may
/// hold it (HuggingFace's Wav2Vec2Model has it), and it is ignored.
/// With "" and a set-up that cannot be recognised (neither PPE.pe's length nor feature_dim fits),
/// the vocaset table (load_faceformer refuses such a file, asking for the dataset).
/// \throw InputError for a dataset that is not vocaset or biwi
std::map<std::string, std::vector<int64_t>> faceformer_expected_tensors(const TensorTable& t, const std::string& dataset);

/// Validates `t` against faceformer_expected_tensors (whisper-style: the first unknown, missing or
/// mis-shaped tensor in name order is named, got vs expected), refuses NaN/Inf weights naming the
/// tensor, and binds the weights (used in place when float32; `t.owner` is kept alive).
/// \throw InputError / FormatError naming t.path
std::unique_ptr<Model> load_faceformer(const TensorTable& t, const LoadOptions& o);

}  // namespace lipbench::runner
