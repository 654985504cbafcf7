#include "runner/codetalker.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/finite.hpp"
#include "runner/kernels.hpp"
#include "runner/wav2vec2.hpp"
#include "runner/weight_binder.hpp"

// Every formula below cites Doubiiu/CodeTalker @ 1b7cb95 (docs/MODEL.md "CodeTalker").
namespace lipbench::runner {
namespace {

using Table = std::map<std::string, std::vector<int64_t>>;

constexpr int kStage2Heads = 4;    // init_biased_mask(n_head = 4, ...) in models/stage2.py:27
constexpr int kVqHeads = 8;        // num_attention_heads of both released stage-1 configs
constexpr int kConvK = 5;          // Conv1d(dim, dim, 5, padding=2, padding_mode='replicate')
constexpr float kLeaky = 0.2f;     // NETWORK.neg of both configs
constexpr float kEps = 1e-5f;

size_t sz(int a, int b) { return static_cast<size_t>(a) * static_cast<size_t>(b); }

const io::TensorView& need(const TensorTable& t, const std::string& name, size_t rank) {
  auto it = t.tensors.find(name);
  if (it == t.tensors.end()) throw FormatError(t.path, "tensor '" + name + "' is missing (not a CodeTalker checkpoint?)");
  if (it->second.shape.size() != rank)
    throw FormatError(t.path, "tensor '" + name + "' has shape " + shape_text(it->second.shape) + ", expected " +
                                  std::to_string(rank) + " dimensions");
  return it->second;
}

int count_layers(const TensorTable& t, const std::string& prefix, const std::string& suffix, int step = 1) {
  int n = 0;
  while (t.tensors.count(prefix + std::to_string(n * step) + suffix)) ++n;
  return n;
}

int dim(const io::TensorView& v, size_t i) { return static_cast<int>(v.shape[i]); }

/// The period of the periodic positional encoding: PPE.pe is one period of sinusoids repeated
/// (models/utils.py:57-61), so it is the first row equal to row 0.
int pe_period(const TensorTable& t, const io::TensorView& pe) {
  const std::vector<float> v = pe.to_float();
  const int L = dim(pe, 1), D = dim(pe, 2);
  for (int p = 1; p < L; ++p)
    if (std::memcmp(v.data(), v.data() + sz(p, D), sizeof(float) * static_cast<size_t>(D)) == 0) return p;
  throw FormatError(t.path, "tensor 'PPE.pe' does not repeat (not a periodic positional encoding)");
}

/// The wav2vec 2.0 encoder's sizes from the stage-2 table's shapes (transformers' Wav2Vec2Model
/// names under `audio_encoder.`). The strides and the head count are not in the shapes: wav2vec 2.0
/// base's (stride 5 then 2, 12 heads), what wav2vec2model_path facebook/wav2vec2-base-960h has.
Wav2Vec2Config wav2vec2_config(const TensorTable& t, bool& parametrized) {
  Wav2Vec2Config c;
  const std::string fe = "audio_encoder.feature_extractor.conv_layers.";
  const int nconv = count_layers(t, fe, ".conv.weight");
  if (nconv == 0) need(t, fe + "0.conv.weight", 3);
  c.conv_dim.clear();
  c.conv_kernel.clear();
  c.conv_stride.clear();
  for (int l = 0; l < nconv; ++l) {
    const io::TensorView& w = need(t, fe + std::to_string(l) + ".conv.weight", 3);
    c.conv_dim.push_back(dim(w, 0));
    c.conv_kernel.push_back(dim(w, 2));
    c.conv_stride.push_back(l == 0 ? 5 : 2);
  }
  c.hidden_size = dim(need(t, "audio_encoder.feature_projection.projection.weight", 2), 0);
  const std::string pc = "audio_encoder.encoder.pos_conv_embed.conv.";
  parametrized = t.tensors.count(pc + "parametrizations.weight.original1") != 0;
  const io::TensorView& v = need(t, pc + (parametrized ? "parametrizations.weight.original1" : "weight_v"), 3);
  c.pos_conv_kernel = dim(v, 2);
  c.pos_conv_groups = dim(v, 1) > 0 ? std::max(1, c.hidden_size / dim(v, 1)) : 1;
  const std::string lp = "audio_encoder.encoder.layers.";
  c.num_layers = count_layers(t, lp, ".attention.q_proj.weight");
  c.num_heads = 12;
  if (c.num_layers > 0) c.intermediate_size = dim(need(t, lp + "0.feed_forward.intermediate_dense.weight", 2), 0);
  return c;
}

/// models/lib/base_models.py Transformer: Residual(Norm(Attention)), Residual(Norm(MLP)) per layer.
void vq_transformer_tensors(const std::string& p, int layers, int64_t H, int64_t I, Table& e) {
  for (int l = 0; l < layers; ++l) {
    const std::string a = p + std::to_string(2 * l) + ".fn.", m = p + std::to_string(2 * l + 1) + ".fn.";
    e[a + "norm.weight"] = {H};
    e[a + "norm.bias"] = {H};
    e[a + "fn.to_qkv.weight"] = {3 * H, H};
    e[a + "fn.to_out.weight"] = {H, H};
    e[a + "fn.to_out.bias"] = {H};
    e[m + "norm.weight"] = {H};
    e[m + "norm.bias"] = {H};
    e[m + "fn.l1.weight"] = {I, H};
    e[m + "fn.l1.bias"] = {I};
    e[m + "fn.l2.weight"] = {H, I};
    e[m + "fn.l2.bias"] = {H};
  }
}

/// First missing / unknown / mis-shaped tensor (in name order), whisper-style.
void validate(const TensorTable& t, const Table& expected) {
  validate_weights(t, expected, nullptr, [](const std::string&, const std::vector<int64_t>& shape) {
    return " (shape " + shape_text(shape) + ") for a CodeTalker checkpoint of these sizes";
  });
}

}  // namespace

Table codetalker_expected_tensors(const TensorTable& t, const std::string& dataset) {
  if (!dataset.empty() && dataset != "vocaset" && dataset != "biwi")
    throw InputError(t.path, "dataset '" + dataset + "' is not one of vocaset, biwi");
  Table e;
  const io::TensorView& afm = need(t, "audio_feature_map.weight", 2);
  const int64_t D = afm.shape[0];
  const int64_t V = need(t, "vertice_map.weight", 2).shape[1];
  const int64_t S = need(t, "learnable_style_emb.weight", 2).shape[0];
  const int64_t F = need(t, "feat_map.weight", 2).shape[0];
  const int64_t L = need(t, "PPE.pe", 3).shape[1];
  bool param = false;
  const Wav2Vec2Config wc = wav2vec2_config(t, param);
  e = wav2vec2_expected_tensors(wc, "audio_encoder.", param);
  // Wav2Vec2Model's SpecAugment embedding (a parameter when mask_time_prob > 0, as in base-960h).
  if (t.tensors.count("audio_encoder.masked_spec_embed")) e["audio_encoder.masked_spec_embed"] = {wc.hidden_size};
  e["audio_feature_map.weight"] = {D, wc.hidden_size};
  e["audio_feature_map.bias"] = {D};
  e["vertice_map.weight"] = {D, V};
  e["vertice_map.bias"] = {D};
  e["PPE.pe"] = {1, L, D};
  e["feat_map.weight"] = {F, D};
  e["learnable_style_emb.weight"] = {S, D};
  const std::string lp = "transformer_decoder.layers.";
  const int nl = std::max(1, count_layers(t, lp, ".self_attn.in_proj_weight"));
  for (int l = 0; l < nl; ++l) {
    const std::string p = lp + std::to_string(l) + ".";
    for (const char* a : {"self_attn", "multihead_attn"}) {
      e[p + a + ".in_proj_weight"] = {3 * D, D};
      e[p + a + ".in_proj_bias"] = {3 * D};
      e[p + a + ".out_proj.weight"] = {D, D};
      e[p + a + ".out_proj.bias"] = {D};
    }
    // dim_feedforward=2*args.feature_dim (models/stage2.py:28)
    e[p + "linear1.weight"] = {2 * D, D};
    e[p + "linear1.bias"] = {2 * D};
    e[p + "linear2.weight"] = {D, 2 * D};
    e[p + "linear2.bias"] = {D};
    for (const char* n : {"norm1", "norm2", "norm3"}) {
      e[p + n + ".weight"] = {D};
      e[p + n + ".bias"] = {D};
    }
  }
  return e;
}

Table codetalker_vqvae_expected_tensors(const TensorTable& t) {
  Table e;
  const bool biwi = t.tensors.count("decoder.decoder_linear_embedding_pre.net.weight") != 0;
  const io::TensorView& code = need(t, "quantize.embedding.weight", 2);
  const io::TensorView& rev = need(t, "decoder.vertice_map_reverse.weight", 2);
  const int64_t V = rev.shape[0], H = rev.shape[1];
  const int64_t I = need(t, "decoder.decoder_transformer.net.1.fn.fn.l1.weight", 2).shape[0];
  const int layers = count_layers(t, "decoder.decoder_transformer.net.", ".fn.fn.to_qkv.weight", 2);
  // The decoder's input channels: face_quan_num·zquant_dim (BIWI: through decoder_linear_embedding_pre;
  // vocaset: straight into the expander's Conv1d(hidden_size, ...), so it must equal hidden_size).
  const int64_t F = biwi ? need(t, "decoder.decoder_linear_embedding_pre.net.weight", 2).shape[1] : H;
  e["quantize.embedding.weight"] = {code.shape[0], code.shape[1]};
  for (const char* side : {"encoder", "decoder"}) {
    const std::string s = side;
    const std::string conv = s == "encoder" ? "encoder.squasher.0.0." : "decoder.expander.0.0.";
    e[conv + "weight"] = {H, H, kConvK};
    e[conv + "bias"] = {H};
    const std::string in = s == "encoder" ? "encoder.squasher.0.2." : "decoder.expander.0.2.";
    if (t.tensors.count(in + "weight")) {  // INaffine: True
      e[in + "weight"] = {H};
      e[in + "bias"] = {H};
    }
    vq_transformer_tensors(s + "." + s + "_transformer.net.", layers, H, I, e);
    e[s + "." + s + "_pos_embedding.pe"] = {need(t, s + "." + s + "_pos_embedding.pe", 3).shape[0], 1, H};
    e[s + "." + s + "_linear_embedding.net.weight"] = {H, H};
    e[s + "." + s + "_linear_embedding.net.bias"] = {H};
  }
  e["encoder.vertice_mapping.0.weight"] = {H, V};
  e["encoder.vertice_mapping.0.bias"] = {H};
  e["decoder.vertice_map_reverse.weight"] = {V, H};
  if (biwi) {
    e["encoder.encoder_linear_embedding_post.net.weight"] = {F, H};
    e["encoder.encoder_linear_embedding_post.net.bias"] = {F};
    e["decoder.decoder_linear_embedding_pre.net.weight"] = {H, F};
    e["decoder.decoder_linear_embedding_pre.net.bias"] = {H};
  } else {
    e["decoder.vertice_map_reverse.bias"] = {V};  // nn.Linear(hidden_size, out_dim) with bias
  }
  return e;
}

std::string find_codetalker_vqvae(const std::string& model_path) {
  namespace fs = std::filesystem;
  const fs::path p(model_path);
  std::vector<std::string> tried;
  const std::string name = p.filename().string();
  const size_t k = name.rfind("stage2");
  if (k != std::string::npos) {
    std::string n1 = name;
    n1.replace(k, 6, "stage1");
    tried.push_back((p.parent_path() / n1).string());
  }
  // RUN/<ds>/<exp>_s2/model/model.pth.tar → RUN/<ds>/<exp>_s1/model/model.pth.tar
  const fs::path dir = p.parent_path(), exp = dir.parent_path();
  const std::string e = exp.filename().string();
  if (e.size() > 3 && e.compare(e.size() - 3, 3, "_s2") == 0)
    tried.push_back((exp.parent_path() / (e.substr(0, e.size() - 3) + "_s1") / dir.filename() / name).string());
  for (const std::string& c : tried) {
    std::error_code ec;
    if (fs::is_regular_file(c, ec)) return c;
  }
  std::string list;
  for (const std::string& c : tried) list += (list.empty() ? "" : ", ") + c;
  throw NotFoundError(model_path, "CodeTalker needs its stage-1 VQ-VAE checkpoint: give it with " + option_ref("vqvae") + " FILE" +
                                      (list.empty() ? std::string(" (no file name with 'stage2' to derive it from)")
                                                    : " (looked for " + list + ")"));
}

namespace {

struct S2Layer {
  const float *sa_w, *sa_b, *sa_ow, *sa_ob, *ca_w, *ca_b, *ca_ow, *ca_ob;
  const float *l1_w, *l1_b, *l2_w, *l2_b, *n1_w, *n1_b, *n2_w, *n2_b, *n3_w, *n3_b;
};
struct VqLayer {
  const float *an_w, *an_b, *qkv_w, *out_w, *out_b, *mn_w, *mn_b, *l1_w, *l1_b, *l2_w, *l2_b;
};

/// The tanh GELU of utils/base_model_util.py:81-94, op by op in float32:
/// x · (0.5 · (1 + tanh(√(2/π) · (x + 0.044715 · x³)))).
void gelu_tanh(float* x, size_t n) {
  const float c = static_cast<float>(std::sqrt(2.0 / 3.14159265358979323846)), a = 0.044715f;
  for (size_t i = 0; i < n; ++i) {
    const float v = x[i];
    const float cube = v * v * v;
    x[i] = v * (0.5f * (1.0f + std::tanh(c * (v + a * cube))));
  }
}

class CodeTalker final : public Model {
 public:
  std::string arch() const override { return "codetalker"; }
  std::string dataset() const override { return biwi_ ? "biwi" : "vocaset"; }
  double fps() const override { return biwi_ ? 25.0 : 30.0; }
  int vertice_dim() const override { return V_; }
  int num_conditions() const override { return nstyle_; }
  std::vector<std::string> train_subjects() const override { return {}; }
  int output_frames(size_t n) const override;
  std::vector<float> predict(const float* audio, size_t n, const float* template_xyz, int condition) const override;
  std::vector<std::string> files() const override { return files_; }

  void load(const TensorTable& s2, const TensorTable& s1, const LoadOptions& o);
  std::vector<float> predict_hidden(const float* hidden, int S, const float* template_xyz, int condition) const;

 private:
  const float* get(const TensorTable& t, const std::string& name);
  int frames_for_hidden(int S) const { return biwi_ ? S / 2 : S; }
  /// Nearest code of each zquant_dim chunk of z (F floats): z + (e − z) as the straight-through
  /// estimator writes it (lib/quantizer.py:42-58).
  void quantize(const float* z, float* q) const;
  /// The VQ decoder on n rows of codes (n × F). last_only: only the last output row (V floats),
  /// else all n rows. `conv` (n × H) holds the expander's output before the InstanceNorm for the
  /// first `conv_valid` rows (rows that no later frame changes), updated here.
  void vq_decode(const float* codes, int n, bool last_only, std::vector<float>& conv, int& conv_valid,
                 float* out) const;

  std::vector<std::string> files_;
  std::vector<std::shared_ptr<const void>> owners_;
  Wav2Vec2Encoder enc_;
  int audio_hidden_ = 0;
  WeightBinder weights_;  // the weights converted at load, and the NaN check
  bool biwi_ = false;
  int D_ = 0, V_ = 0, nstyle_ = 0, F_ = 0, period_ = 0, H_ = 0, I_ = 0, zd_ = 0, ncode_ = 0;
  // Stage 2.
  const float *afm_w_ = nullptr, *afm_b_ = nullptr, *vm_w_ = nullptr, *vm_b_ = nullptr, *pe_ = nullptr;
  const float *fm_w_ = nullptr, *style_ = nullptr;
  std::vector<S2Layer> s2_;
  // Stage 1 decoder.
  const float *pre_w_ = nullptr, *pre_b_ = nullptr, *conv_b_ = nullptr, *in_w_ = nullptr, *in_b_ = nullptr;
  std::vector<float> conv_wp_;  // [H, 5·Cin] (permute_conv_weight)
  const float *emb_w_ = nullptr, *emb_b_ = nullptr, *rev_w_ = nullptr, *rev_b_ = nullptr, *code_ = nullptr;
  std::vector<float> code_sq_;  // Σ e², per code
  std::vector<VqLayer> vq_;
  std::string path2_, path1_;
};

const float* CodeTalker::get(const TensorTable& t, const std::string& name) { return weights_.get(t, name); }

void CodeTalker::load(const TensorTable& s2, const TensorTable& s1, const LoadOptions& o) {
  if (!o.dataset.empty() && o.dataset != "vocaset" && o.dataset != "biwi")
    throw InputError(s2.path, "dataset '" + o.dataset + "' is not one of vocaset, biwi");
  path2_ = s2.path;
  path1_ = s1.path;
  files_ = {s2.path, s1.path};
  owners_ = {s2.owner, s1.owner};
  validate(s2, codetalker_expected_tensors(s2, o.dataset));
  validate(s1, codetalker_vqvae_expected_tensors(s1));
  const bool biwi_structure = s1.tensors.count("decoder.decoder_linear_embedding_pre.net.weight") != 0;
  biwi_ = o.dataset.empty() ? biwi_structure : o.dataset == "biwi";
  D_ = dim(s2.tensors.at("audio_feature_map.weight"), 0);
  V_ = dim(s2.tensors.at("vertice_map.weight"), 1);
  nstyle_ = dim(s2.tensors.at("learnable_style_emb.weight"), 0);
  F_ = dim(s2.tensors.at("feat_map.weight"), 0);
  period_ = pe_period(s2, s2.tensors.at("PPE.pe"));
  const io::TensorView& rev = s1.tensors.at("decoder.vertice_map_reverse.weight");
  H_ = dim(rev, 1);
  I_ = dim(s1.tensors.at("decoder.decoder_transformer.net.1.fn.fn.l1.weight"), 0);
  ncode_ = dim(s1.tensors.at("quantize.embedding.weight"), 0);
  zd_ = dim(s1.tensors.at("quantize.embedding.weight"), 1);
  if (D_ % kStage2Heads != 0)
    throw FormatError(s2.path, "feature_dim " + std::to_string(D_) + " is not a multiple of the decoder's 4 heads");
  if (H_ % kVqHeads != 0)
    throw FormatError(s1.path, "hidden_size " + std::to_string(H_) + " is not a multiple of the VQ-VAE's 8 heads");
  if (dim(rev, 0) != V_)
    throw FormatError(s1.path, "tensor 'decoder.vertice_map_reverse.weight' has " + std::to_string(dim(rev, 0)) +
                                   " outputs, but the stage-2 model " + s2.path + " has vertice_dim " + std::to_string(V_) +
                                   " (not its VQ-VAE?)");
  const int Fin = biwi_structure ? dim(s1.tensors.at("decoder.decoder_linear_embedding_pre.net.weight"), 1) : H_;
  if (F_ != Fin || F_ % zd_ != 0)
    throw FormatError(s1.path, "the VQ-VAE decodes " + std::to_string(Fin) + " channels of " + std::to_string(zd_) +
                                   "-wide codes, but the stage-2 model " + s2.path + " predicts " + std::to_string(F_) +
                                   " (tensor 'feat_map.weight'; not its VQ-VAE?)");

  afm_w_ = get(s2, "audio_feature_map.weight");
  afm_b_ = get(s2, "audio_feature_map.bias");
  vm_w_ = get(s2, "vertice_map.weight");
  vm_b_ = get(s2, "vertice_map.bias");
  pe_ = get(s2, "PPE.pe");
  fm_w_ = get(s2, "feat_map.weight");
  style_ = get(s2, "learnable_style_emb.weight");
  const int nl = count_layers(s2, "transformer_decoder.layers.", ".self_attn.in_proj_weight");
  for (int l = 0; l < nl; ++l) {
    const std::string p = "transformer_decoder.layers." + std::to_string(l) + ".";
    S2Layer d{};
    d.sa_w = get(s2, p + "self_attn.in_proj_weight");
    d.sa_b = get(s2, p + "self_attn.in_proj_bias");
    d.sa_ow = get(s2, p + "self_attn.out_proj.weight");
    d.sa_ob = get(s2, p + "self_attn.out_proj.bias");
    d.ca_w = get(s2, p + "multihead_attn.in_proj_weight");
    d.ca_b = get(s2, p + "multihead_attn.in_proj_bias");
    d.ca_ow = get(s2, p + "multihead_attn.out_proj.weight");
    d.ca_ob = get(s2, p + "multihead_attn.out_proj.bias");
    d.l1_w = get(s2, p + "linear1.weight");
    d.l1_b = get(s2, p + "linear1.bias");
    d.l2_w = get(s2, p + "linear2.weight");
    d.l2_b = get(s2, p + "linear2.bias");
    d.n1_w = get(s2, p + "norm1.weight");
    d.n1_b = get(s2, p + "norm1.bias");
    d.n2_w = get(s2, p + "norm2.weight");
    d.n2_b = get(s2, p + "norm2.bias");
    d.n3_w = get(s2, p + "norm3.weight");
    d.n3_b = get(s2, p + "norm3.bias");
    s2_.push_back(d);
  }
  bool param = false;
  const Wav2Vec2Config wc = wav2vec2_config(s2, param);
  audio_hidden_ = wc.hidden_size;
  enc_.bind(wc, "audio_encoder.", param, [&](const std::string& name) { return get(s2, name); });

  if (biwi_structure) {
    pre_w_ = get(s1, "decoder.decoder_linear_embedding_pre.net.weight");
    pre_b_ = get(s1, "decoder.decoder_linear_embedding_pre.net.bias");
  }
  const float* cw = get(s1, "decoder.expander.0.0.weight");
  conv_b_ = get(s1, "decoder.expander.0.0.bias");
  if (s1.tensors.count("decoder.expander.0.2.weight")) {
    in_w_ = get(s1, "decoder.expander.0.2.weight");
    in_b_ = get(s1, "decoder.expander.0.2.bias");
  }
  emb_w_ = get(s1, "decoder.decoder_linear_embedding.net.weight");
  emb_b_ = get(s1, "decoder.decoder_linear_embedding.net.bias");
  rev_w_ = get(s1, "decoder.vertice_map_reverse.weight");
  if (!biwi_structure) rev_b_ = get(s1, "decoder.vertice_map_reverse.bias");
  code_ = get(s1, "quantize.embedding.weight");
  const int vl = count_layers(s1, "decoder.decoder_transformer.net.", ".fn.fn.to_qkv.weight", 2);
  for (int l = 0; l < vl; ++l) {
    const std::string a = "decoder.decoder_transformer.net." + std::to_string(2 * l) + ".fn.";
    const std::string m = "decoder.decoder_transformer.net." + std::to_string(2 * l + 1) + ".fn.";
    VqLayer q{};
    q.an_w = get(s1, a + "norm.weight");
    q.an_b = get(s1, a + "norm.bias");
    q.qkv_w = get(s1, a + "fn.to_qkv.weight");
    q.out_w = get(s1, a + "fn.to_out.weight");
    q.out_b = get(s1, a + "fn.to_out.bias");
    q.mn_w = get(s1, m + "norm.weight");
    q.mn_b = get(s1, m + "norm.bias");
    q.l1_w = get(s1, m + "fn.l1.weight");
    q.l1_b = get(s1, m + "fn.l1.bias");
    q.l2_w = get(s1, m + "fn.l2.weight");
    q.l2_b = get(s1, m + "fn.l2.bias");
    vq_.push_back(q);
  }
  weights_.check_finite();  // names the file of the first bad tensor (the model or the VQ-VAE)
  enc_.finalize(s2.path);
  conv_wp_ = permute_conv_weight(cw, H_, H_, kConvK);
  code_sq_.resize(static_cast<size_t>(ncode_));
  for (int k = 0; k < ncode_; ++k) {
    // torch.sum(self.embedding.weight**2, dim=1): float squares, float sum.
    float s = 0.0f;
    for (int j = 0; j < zd_; ++j) s += code_[sz(k, zd_) + j] * code_[sz(k, zd_) + j];
    code_sq_[static_cast<size_t>(k)] = s;
  }
}

void CodeTalker::quantize(const float* z, float* q) const {
  for (int c = 0; c < F_ / zd_; ++c) {
    const float* zc = z + sz(c, zd_);
    float zz = 0.0f;
    for (int j = 0; j < zd_; ++j) zz += zc[j] * zc[j];
    int best = 0;
    float bestd = std::numeric_limits<float>::infinity();
    for (int k = 0; k < ncode_; ++k) {
      const float* e = code_ + sz(k, zd_);
      float dot = 0.0f;
      for (int j = 0; j < zd_; ++j) dot += zc[j] * e[j];
      const float d = (zz + code_sq_[static_cast<size_t>(k)]) - 2.0f * dot;
      if (d < bestd) {  // torch.argmin: the first minimum
        bestd = d;
        best = k;
      }
    }
    const float* e = code_ + sz(best, zd_);
    for (int j = 0; j < zd_; ++j) q[sz(c, zd_) + j] = zc[j] + (e[j] - zc[j]);
  }
}

void CodeTalker::vq_decode(const float* codes, int n, bool last_only, std::vector<float>& conv, int& conv_valid,
                           float* out) const {
  const int H = H_, I = I_, nh = kVqHeads;
  // decoder_linear_embedding_pre (BIWI) and the expander's Conv1d (replicate padding 2) + LeakyReLU:
  // output row j reads input rows j−2..j+2 clamped to the prefix, so rows j ≤ n−3 are final.
  const int first = std::max(0, std::min(conv_valid, n - 3));
  const int lo = std::max(0, first - 2);  // input rows read
  const int rows_in = n - lo;
  std::vector<float> pre(sz(rows_in, H));
  if (pre_w_) {
    linear(codes + sz(lo, F_), rows_in, F_, pre_w_, pre_b_, H, pre.data());
  } else {
    std::memcpy(pre.data(), codes + sz(lo, F_), sizeof(float) * sz(rows_in, H));
  }
  // Padded window: padded row r ↔ input row clamp(first − 2 + r, 0, n − 1).
  const int nout = n - first;
  std::vector<float> padded(sz(nout + 4, H));
  for (int r = 0; r < nout + 4; ++r) {
    const int src = std::clamp(first - 2 + r, 0, n - 1) - lo;
    std::memcpy(padded.data() + sz(r, H), pre.data() + sz(src, H), sizeof(float) * static_cast<size_t>(H));
  }
  conv.resize(sz(n, H));
  float* cv = conv.data() + sz(first, H);
  conv1d_valid(padded.data(), nout + 4, H, conv_wp_.data(), H, kConvK, 1, cv);
  for (int r = 0; r < nout; ++r) {
    float* row = cv + sz(r, H);
    for (int c = 0; c < H; ++c) row[c] += conv_b_[c];
  }
  leaky_relu(cv, sz(nout, H), kLeaky);
  conv_valid = std::max(0, n - 2);
  // InstanceNorm1d (affine only with INaffine) over the n frames, as torch's batch_norm CPU kernel
  // computes it: mean and the sum of squares in double, invstd rounded to float, then
  // y = fma(x, α, β) with α = invstd·w, β = b − mean·α.
  // Row-major passes; every channel's sums still run over t in order.
  std::vector<float> x(sz(n, H)), mean(static_cast<size_t>(H)), alpha(static_cast<size_t>(H)), beta(static_cast<size_t>(H));
  std::vector<double> acc(static_cast<size_t>(H), 0.0);
  for (int t = 0; t < n; ++t)
    for (int c = 0; c < H; ++c) acc[static_cast<size_t>(c)] += conv[sz(t, H) + c];
  for (int c = 0; c < H; ++c) mean[static_cast<size_t>(c)] = static_cast<float>(acc[static_cast<size_t>(c)] / n);
  std::fill(acc.begin(), acc.end(), 0.0);
  for (int t = 0; t < n; ++t)
    for (int c = 0; c < H; ++c) {
      const float d = conv[sz(t, H) + c] - mean[static_cast<size_t>(c)];
      acc[static_cast<size_t>(c)] += d * d;
    }
  for (int c = 0; c < H; ++c) {
    const float var = static_cast<float>(acc[static_cast<size_t>(c)]) / static_cast<float>(n);
    const float invstd = static_cast<float>(1.0 / std::sqrt(static_cast<double>(var) + static_cast<double>(kEps)));
    alpha[static_cast<size_t>(c)] = invstd * (in_w_ ? in_w_[c] : 1.0f);
    beta[static_cast<size_t>(c)] = std::fma(-mean[static_cast<size_t>(c)], alpha[static_cast<size_t>(c)], in_b_ ? in_b_[c] : 0.0f);
  }
  for (int t = 0; t < n; ++t)
    for (int c = 0; c < H; ++c)
      x[sz(t, H) + c] = std::fma(conv[sz(t, H) + c], alpha[static_cast<size_t>(c)], beta[static_cast<size_t>(c)]);
  // decoder_linear_embedding, then PositionalEncoding: x + pe[:x.size(0)] with x batch-first adds
  // pe[0] = (sin 0, cos 0, ...) = (0, 1, 0, 1, ...) to every frame (base_models.py:305-307).
  std::vector<float> h(sz(n, H)), qkv(sz(n, 3 * H)), q(sz(n, H)), k(sz(n, H)), v(sz(n, H)), a(sz(n, H)),
      ff(sz(n, I));
  linear(x.data(), n, H, emb_w_, emb_b_, H, h.data());
  for (int t = 0; t < n; ++t)
    for (int c = 1; c < H; c += 2) h[sz(t, H) + c] += 1.0f;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(H)));  // dim**-0.5, dim = hidden_size
  for (size_t l = 0; l < vq_.size(); ++l) {
    const VqLayer& L = vq_[l];
    const bool last = last_only && l + 1 == vq_.size();
    // Residual(Norm(Attention)): x + to_out(attn(LN(x))); to_qkv without bias.
    layer_norm_rows(h.data(), n, H, L.an_w, L.an_b, kEps, x.data());
    linear(x.data(), n, H, L.qkv_w, nullptr, 3 * H, qkv.data());
    const int r0 = last ? n - 1 : 0, nr = n - r0;
    for (int t = 0; t < n; ++t) {
      const float* src = qkv.data() + sz(t, 3 * H);
      for (int c = 0; c < H; ++c) {
        q[sz(t, H) + c] = src[c] * scale;  // (q·k)·scale with scale a power of two for H = 4^m
        k[sz(t, H) + c] = src[H + c];
        v[sz(t, H) + c] = src[2 * H + c];
      }
    }
    if (last) {
      // One query row against every key.
      const int hd = H / nh;
      std::vector<float> sc(static_cast<size_t>(n));
      const float* qr = q.data() + sz(n - 1, H);
      for (int hh = 0; hh < nh; ++hh) {
        for (int j = 0; j < n; ++j) {
          float s = 0.0f;
          for (int e = 0; e < hd; ++e) s += qr[hh * hd + e] * k[sz(j, H) + hh * hd + e];
          sc[static_cast<size_t>(j)] = s;
        }
        softmax_row(sc.data(), n);
        for (int e = 0; e < hd; ++e) {
          float s = 0.0f;
          for (int j = 0; j < n; ++j) s += sc[static_cast<size_t>(j)] * v[sz(j, H) + hh * hd + e];
          a[hh * hd + e] = s;
        }
      }
    } else {
      attention(q.data(), k.data(), v.data(), n, H, nh, a.data());
    }
    float* hr = h.data() + sz(r0, H);
    const float* ar = last ? a.data() : a.data() + sz(r0, H);
    linear(ar, nr, H, L.out_w, L.out_b, H, x.data());
    add_inplace(hr, x.data(), sz(nr, H));
    // Residual(Norm(MLP)): x + l2(gelu(l1(LN(x)))).
    layer_norm_rows(hr, nr, H, L.mn_w, L.mn_b, kEps, x.data());
    linear(x.data(), nr, H, L.l1_w, L.l1_b, I, ff.data());
    gelu_tanh(ff.data(), sz(nr, I));
    linear(ff.data(), nr, I, L.l2_w, L.l2_b, H, x.data());
    add_inplace(hr, x.data(), sz(nr, H));
  }
  const int r0 = last_only ? n - 1 : 0;
  linear(h.data() + sz(r0, H), n - r0, H, rev_w_, rev_b_, V_, out);
}

std::vector<float> CodeTalker::predict_hidden(const float* hidden, int S, const float* template_xyz,
                                              int condition) const {
  if (condition < 0 || condition >= nstyle_)
    throw InputError(path2_, "condition " + std::to_string(condition) + " is outside [0, " + std::to_string(nstyle_) +
                                 ") (the model has " + std::to_string(nstyle_) + " training subjects)");
  const int T = frames_for_hidden(S);
  if (T < 2)
    throw InputError(path2_, "the audio gives " + std::to_string(T) +
                                 " output frame(s): CodeTalker needs at least 2 (the VQ decoder's InstanceNorm fails on one)");
  const int D = D_, nl = static_cast<int>(s2_.size()), hd = D / kStage2Heads, F = F_;
  // hidden_states = self.audio_feature_map(hidden_states): S × D.
  std::vector<float> mem(sz(S, D));
  linear(hidden, S, audio_hidden_, afm_w_, afm_b_, D, mem.data());
  // Cross-attention keys and values of the memory, constant over the loop: per layer S × D each.
  std::vector<std::vector<float>> mk(static_cast<size_t>(nl)), mv(static_cast<size_t>(nl));
  for (int l = 0; l < nl; ++l) {
    const S2Layer& d = s2_[static_cast<size_t>(l)];
    mv[static_cast<size_t>(l)].resize(sz(S, D));
    linear(mem.data(), S, D, d.ca_w + sz(2 * D, D), d.ca_b + 2 * D, D, mv[static_cast<size_t>(l)].data());
    if (biwi_) {
      mk[static_cast<size_t>(l)].resize(sz(S, D));
      linear(mem.data(), S, D, d.ca_w + sz(D, D), d.ca_b + D, D, mk[static_cast<size_t>(l)].data());
    }
  }
  const float* style = style_ + sz(condition, D);
  const float qdiv = static_cast<float>(std::sqrt(static_cast<double>(hd)));
  // ALiBi slopes of init_biased_mask(n_head=4): 2^-2, 2^-4, 2^-6, 2^-8 (models/utils.py:8-13).
  const float slopes[kStage2Heads] = {0.25f, 0.0625f, 0.015625f, 0.00390625f};
  std::vector<std::vector<float>> kc(static_cast<size_t>(nl), std::vector<float>(sz(T, D))),
      vc(static_cast<size_t>(nl), std::vector<float>(sz(T, D)));
  std::vector<float> codes(sz(T, F)), x(static_cast<size_t>(D)), qkv(static_cast<size_t>(3 * D)),
      att(static_cast<size_t>(D)), tmp(static_cast<size_t>(D)), hid(static_cast<size_t>(2 * D)),
      sc(static_cast<size_t>(T)), qs(static_cast<size_t>(D)), feat(static_cast<size_t>(F)), last(static_cast<size_t>(V_)), token(static_cast<size_t>(D));
  std::vector<float> conv;
  int conv_valid = 0;
  std::memcpy(token.data(), style, sizeof(float) * static_cast<size_t>(D));  // step 0: vertice_emb = obj_embedding
  for (int i = 0; i < T; ++i) {
    // vertice_input row i = vertice_emb[i] + PPE.pe[0, i] (one period repeated; past the stored
    // rows the period continues).
    const float* pe = pe_ + sz(i % period_, D);
    for (int c = 0; c < D; ++c) x[static_cast<size_t>(c)] = token[static_cast<size_t>(c)] + pe[c];
    for (int l = 0; l < nl; ++l) {
      const S2Layer& d = s2_[static_cast<size_t>(l)];
      linear(x.data(), 1, D, d.sa_w, d.sa_b, 3 * D, qkv.data());
      std::memcpy(kc[static_cast<size_t>(l)].data() + sz(i, D), qkv.data() + D, sizeof(float) * static_cast<size_t>(D));
      std::memcpy(vc[static_cast<size_t>(l)].data() + sz(i, D), qkv.data() + 2 * D, sizeof(float) * static_cast<size_t>(D));
      // q / sqrt(head_dim) as torch's _scaled_dot_product_attention divides it, once per row.
      for (int c = 0; c < D; ++c) qs[static_cast<size_t>(c)] = qkv[static_cast<size_t>(c)] / qdiv;
      const float* K = kc[static_cast<size_t>(l)].data();
      const float* Vv = vc[static_cast<size_t>(l)].data();
      for (int h = 0; h < kStage2Heads; ++h) {
        // softmax(q/√hd · k + biased_mask[h, i, j]), biased_mask = −slope·⌊(i − j)/period⌋ for j ≤ i.
        for (int j = 0; j <= i; ++j) {
          float s = 0.0f;
          for (int e = 0; e < hd; ++e) s += qs[static_cast<size_t>(h * hd + e)] * K[sz(j, D) + h * hd + e];
          sc[static_cast<size_t>(j)] = s + (-slopes[h] * static_cast<float>((i - j) / period_));
        }
        softmax_row(sc.data(), i + 1);
        for (int e = 0; e < hd; ++e) {
          float s = 0.0f;
          for (int j = 0; j <= i; ++j) s += sc[static_cast<size_t>(j)] * Vv[sz(j, D) + h * hd + e];
          att[static_cast<size_t>(h * hd + e)] = s;
        }
      }
      linear(att.data(), 1, D, d.sa_ow, d.sa_ob, D, tmp.data());
      for (int c = 0; c < D; ++c) x[static_cast<size_t>(c)] += tmp[static_cast<size_t>(c)];
      layer_norm_rows(x.data(), 1, D, d.n1_w, d.n1_b, kEps, x.data());
      // Cross-attention under enc_dec_mask (models/utils.py:43-52): vocaset row i sees memory row i
      // alone (weight exactly 1), BIWI rows 2i and 2i+1.
      if (biwi_) {
        linear(x.data(), 1, D, d.ca_w, d.ca_b, D, tmp.data());
        for (int c = 0; c < D; ++c) qs[static_cast<size_t>(c)] = tmp[static_cast<size_t>(c)] / qdiv;
        const float* K2 = mk[static_cast<size_t>(l)].data();
        const float* V2 = mv[static_cast<size_t>(l)].data();
        for (int h = 0; h < kStage2Heads; ++h) {
          float s2[2];
          for (int j = 0; j < 2; ++j) {
            float s = 0.0f;
            for (int e = 0; e < hd; ++e) s += qs[static_cast<size_t>(h * hd + e)] * K2[sz(2 * i + j, D) + h * hd + e];
            s2[j] = s;
          }
          softmax_row(s2, 2);
          for (int e = 0; e < hd; ++e)
            att[static_cast<size_t>(h * hd + e)] =
                s2[0] * V2[sz(2 * i, D) + h * hd + e] + s2[1] * V2[sz(2 * i + 1, D) + h * hd + e];
        }
      } else {
        std::memcpy(att.data(), mv[static_cast<size_t>(l)].data() + sz(i, D), sizeof(float) * static_cast<size_t>(D));
      }
      linear(att.data(), 1, D, d.ca_ow, d.ca_ob, D, tmp.data());
      for (int c = 0; c < D; ++c) x[static_cast<size_t>(c)] += tmp[static_cast<size_t>(c)];
      layer_norm_rows(x.data(), 1, D, d.n2_w, d.n2_b, kEps, x.data());
      linear(x.data(), 1, D, d.l1_w, d.l1_b, 2 * D, hid.data());
      relu(hid.data(), hid.size());
      linear(hid.data(), 1, 2 * D, d.l2_w, d.l2_b, D, tmp.data());
      for (int c = 0; c < D; ++c) x[static_cast<size_t>(c)] += tmp[static_cast<size_t>(c)];
      layer_norm_rows(x.data(), 1, D, d.n3_w, d.n3_b, kEps, x.data());
    }
    // feat_map (no bias), then the nearest code of each zquant_dim chunk.
    linear(x.data(), 1, D, fm_w_, nullptr, F, feat.data());
    quantize(feat.data(), codes.data() + sz(i, F));
    if (i == T - 1) break;  // the official loop's last decode is not fed back; the final decode follows
    if (i == 0) {
      // Step 0: decode(torch.cat([feat_out_q, feat_out_q], dim=-1)), two copies of frame 0, row 0.
      std::vector<float> two(sz(2, F)), conv0;
      std::memcpy(two.data(), codes.data(), sizeof(float) * static_cast<size_t>(F));
      std::memcpy(two.data() + F, codes.data(), sizeof(float) * static_cast<size_t>(F));
      int valid0 = 0;
      std::vector<float> both(sz(2, V_));
      vq_decode(two.data(), 2, false, conv0, valid0, both.data());
      std::memcpy(last.data(), both.data(), sizeof(float) * static_cast<size_t>(V_));
    } else {
      vq_decode(codes.data(), i + 1, true, conv, conv_valid, last.data());
    }
    // new_output = vertice_map(vertice_out_q[:, -1]) + style_emb.
    linear(last.data(), 1, V_, vm_w_, vm_b_, D, token.data());
    for (int c = 0; c < D; ++c) token[static_cast<size_t>(c)] += style[c];
    if ((i & 15) == 0) check_interrupted();
  }
  // Final: quantize(feat_out) of the last step (the same codes) and decode all frames, + template.
  std::vector<float> out(sz(T, V_));
  vq_decode(codes.data(), T, false, conv, conv_valid, out.data());
  for (int t = 0; t < T; ++t)
    for (int c = 0; c < V_; ++c) out[sz(t, V_) + c] += template_xyz[c];
  if (any_nonfinite(out.data(), out.size()))
    throw FormatError(path2_, "the model produced NaN or Inf vertices for this audio");
  return out;
}

int CodeTalker::output_frames(size_t n) const {
  const int t50 = enc_.cnn_frames(n);
  // vocaset: linear_interpolation(..., 50, 30) to int(T50 / 50 · 30) frames (lib/wav2vec.py:63-69);
  // BIWI: the features cut to an even count, frame_num = T50 // 2 (lib/wav2vec.py:88-90, stage2.py:109-110).
  const int T = biwi_ ? t50 / 2 : static_cast<int>(static_cast<double>(t50) / 50.0 * 30.0);
  return T >= 2 ? T : 0;
}

std::vector<float> CodeTalker::predict(const float* audio, size_t n, const float* template_xyz, int condition) const {
  if (condition < 0 || condition >= nstyle_)
    throw InputError(path2_, "condition " + std::to_string(condition) + " is outside [0, " + std::to_string(nstyle_) +
                                 ") (the model has " + std::to_string(nstyle_) + " training subjects)");
  const int T = output_frames(n);
  if (T < 2)
    throw InputError(path2_, "audio of " + std::to_string(n) + " samples (" + std::to_string(static_cast<double>(n) / 16000.0) +
                                 " s at 16 kHz) is too short: CodeTalker needs at least 2 output frames "
                                 "(the official VQ decoder's InstanceNorm fails on one)");
  const int t50 = enc_.cnn_frames(n);
  FloatBuffer f = enc_.features(audio, n);
  const int C = enc_.config().conv_dim.back();
  int S = 0;
  FloatBuffer x;
  if (biwi_) {
    S = t50 - t50 % 2;  // hidden_states[:, :-1] when odd
    x = FloatBuffer(sz(S, C));
    std::memcpy(x.data(), f.data(), sizeof(float) * sz(S, C));
  } else {
    S = T;
    x = FloatBuffer(sz(S, C));
    interpolate_linear(f.data(), t50, C, S, x.data());
  }
  f = FloatBuffer();
  check_interrupted();
  FloatBuffer h = enc_.encode(std::move(x), S);
  return predict_hidden(h.data(), S, template_xyz, condition);
}

}  // namespace

std::unique_ptr<Model> load_codetalker(const TensorTable& stage2, const TensorTable& vqvae, const LoadOptions& o) {
  auto m = std::make_unique<CodeTalker>();
  m->load(stage2, vqvae, o);
  return m;
}

std::vector<float> codetalker_predict_hidden(const Model& m, const float* hidden, int S, const float* template_xyz,
                                             int condition) {
  const auto* c = dynamic_cast<const CodeTalker*>(&m);
  if (!c) throw InputError("codetalker", "not a CodeTalker model (arch " + m.arch() + ")");
  return c->predict_hidden(hidden, S, template_xyz, condition);
}

}  // namespace lipbench::runner
