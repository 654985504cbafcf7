#pragma once
/// \file codetalker.hpp
/// The CodeTalker family (Doubiiu/CodeTalker @ 1b7cb95; docs/MODEL.md "CodeTalker"): the stage-2
/// predictor (wav2vec 2.0 audio encoder, audio_feature_map, learnable_style_emb, a post-LN
/// nn.TransformerDecoder with FaceFormer's biased mask and alignment mask, feat_map) and, from a
/// second file, the stage-1 VQ-VAE whose codebook quantises the predicted features and whose
/// decoder turns codes into vertex offsets. Both set-ups: vocaset (30 fps, stage1_vocaset) and
/// BIWI (25 fps, stage1_BIWI).
///
///   TensorTable s2 = ..., s1 = ...;                    // biwi_stage2.pth.tar, biwi_stage1.pth.tar
///   std::unique_ptr<Model> m = load_codetalker(s2, s1, LoadOptions{});
///   std::vector<float> v = m->predict(audio.data(), audio.size(), template_xyz.data(), 0);
///   std::string vq = find_codetalker_vqvae("models/biwi_stage2.pth.tar");  // models/biwi_stage1.pth.tar
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "runner/model.hpp"

namespace lipbench::runner {

/// The tensors (name → shape) a stage-2 checkpoint of this size must hold, sizes read from the
/// table's own shapes (feature_dim from audio_feature_map.weight, vertice_dim from
/// vertice_map.weight, the decoder depth from the layers present, ...). `dataset` ("vocaset",
/// "biwi" or "" for either) changes nothing in the names; it is checked by load_codetalker.
/// \throw FormatError naming the first tensor the sizes are read from when it is absent or not 2-D.
std::map<std::string, std::vector<int64_t>> codetalker_expected_tensors(const TensorTable& stage2,
                                                                        const std::string& dataset);
/// The tensors of a stage-1 VQ-VAE checkpoint (encoder, decoder, codebook), sizes from its shapes;
/// the BIWI structure (stage1_BIWI.py) is recognised by decoder.decoder_linear_embedding_pre.
std::map<std::string, std::vector<int64_t>> codetalker_vqvae_expected_tensors(const TensorTable& vqvae);

/// The stage-1 checkpoint the releases ship beside a stage-2 file: in the same folder, the name
/// with its last "stage2" replaced by "stage1" (biwi_stage2.pth.tar → biwi_stage1.pth.tar, as
/// the README's downloads are named), else the training layout of the configs'
/// vqvae_pretrained_path (RUN/<ds>/<exp>_s2/model/model.pth.tar → RUN/<ds>/<exp>_s1/model/model.pth.tar).
/// \throw NotFoundError naming the model and every path looked for.
std::string find_codetalker_vqvae(const std::string& model_path);

/// Validates both tables (whisper-style: the first missing, unknown or mis-shaped tensor, got vs
/// expected; NaN/Inf weights named) and binds the weights (the tables' data stays owned by them;
/// the model keeps their owners alive). `o.dataset` overrides the set-up recognised from the
/// VQ-VAE's structure. \throw FormatError / InputError naming the file.
std::unique_ptr<Model> load_codetalker(const TensorTable& stage2, const TensorTable& vqvae, const LoadOptions& o);

/// The predictor after the audio encoder, for tests and diagnosis: `hidden` is the encoder's
/// last_hidden_state (S × 768, S as the official Wav2Vec2Model.forward returns it: interpolated to
/// 30 fps on vocaset, cut to an even length on BIWI). Returns frames × vertice_dim vertices.
/// `m` must come from load_codetalker. \throw InputError as Model::predict.
std::vector<float> codetalker_predict_hidden(const Model& m, const float* hidden, int S, const float* template_xyz,
                                             int condition);

}  // namespace lipbench::runner
