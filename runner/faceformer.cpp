#include "runner/faceformer.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/finite.hpp"
#include "runner/kernels.hpp"
#include "runner/wav2vec2.hpp"
#include "runner/weight_binder.hpp"

namespace lipbench::runner {
namespace {

constexpr float kEps = 1e-5f;
// What faceformer.py hard-codes (dfaea81): 4 decoder heads (line 80, 81), one decoder layer (line 82),
// dim_feedforward 2·feature_dim (line 81), max_seq_len 600 of the bias and the PPE (lines 46, 80).
constexpr int kHeads = 4;
constexpr int kMaxSeqLen = 600;
const std::vector<int> kBaseKernels{10, 3, 3, 3, 3, 2, 2};
const std::vector<int> kBaseStrides{5, 2, 2, 2, 2, 2, 2};
const char* const kVocasetSubjects[] = {"FaceTalk_170728_03272_TA", "FaceTalk_170904_00128_TA", "FaceTalk_170725_00137_TA",
                                        "FaceTalk_170915_00223_TA", "FaceTalk_170811_03274_TA", "FaceTalk_170913_03279_TA",
                                        "FaceTalk_170904_03276_TA", "FaceTalk_170912_03278_TA"};
const char* const kBiwiSubjects[] = {"F2", "F3", "F4", "M3", "M4", "M5"};

size_t sz(int a, int b) { return static_cast<size_t>(a) * static_cast<size_t>(b); }

/// The sizes of one checkpoint.
struct Sizes {
  Wav2Vec2Config w;
  bool parametrized = false;
  std::string dataset;  // "vocaset" or "biwi"
  int period = 30, D = 64, V = 15069, subjects = 8;
};

const std::vector<int64_t>* shape_of(const TensorTable& t, const std::string& name) {
  auto it = t.tensors.find(name);
  return it == t.tensors.end() ? nullptr : &it->second.shape;
}

int dim(const TensorTable& t, const std::string& name, size_t axis, size_t rank, int def) {
  const auto* s = shape_of(t, name);
  if (!s || s->size() != rank || (*s)[axis] <= 0 || (*s)[axis] > (1LL << 24)) return def;
  return static_cast<int>((*s)[axis]);
}

std::string normalise_dataset(const std::string& d, const std::string& path) {
  std::string l = d;
  std::transform(l.begin(), l.end(), l.begin(), [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
  if (l == "vocaset" || l == "biwi") return l;
  throw InputError(path, "dataset '" + d + "' is not vocaset or biwi (the two set-ups of the official FaceFormer code)");
}

Sizes infer(const TensorTable& t, const std::string& dataset, bool strict) {
  Sizes s;
  // wav2vec 2.0: layer counts from the names, widths from the shapes.
  const std::string fe = "audio_encoder.feature_extractor.conv_layers.";
  std::vector<int> dims, kernels;
  for (int l = 0; l < 64; ++l) {
    const auto* c = shape_of(t, fe + std::to_string(l) + ".conv.weight");
    if (!c || c->size() != 3) break;
    dims.push_back(static_cast<int>((*c)[0]));
    kernels.push_back(static_cast<int>((*c)[2]));
  }
  if (!dims.empty()) {
    s.w.conv_dim = dims;
    s.w.conv_kernel = kernels;
    // Strides are not in the shapes: wav2vec 2.0's (every released variant has the base CNN).
    s.w.conv_stride = kBaseStrides;
    s.w.conv_stride.resize(dims.size(), 2);
  }
  s.w.hidden_size = dim(t, "audio_encoder.feature_projection.projection.weight", 0, 2, s.w.hidden_size);
  int layers = 0;
  while (shape_of(t, "audio_encoder.encoder.layers." + std::to_string(layers) + ".attention.q_proj.weight")) ++layers;
  if (layers > 0 || shape_of(t, "audio_encoder.encoder.layer_norm.weight")) s.w.num_layers = layers;
  // Heads are not in the shapes either: head width 64, as in wav2vec 2.0 base (768/12) and large (1024/16).
  s.w.num_heads = std::max(1, s.w.hidden_size / 64);
  s.w.intermediate_size =
      dim(t, "audio_encoder.encoder.layers.0.feed_forward.intermediate_dense.weight", 0, 2, s.w.intermediate_size);
  const std::string pc = "audio_encoder.encoder.pos_conv_embed.conv.";
  s.parametrized = shape_of(t, pc + "parametrizations.weight.original0") || shape_of(t, pc + "parametrizations.weight.original1");
  const std::string v = pc + (s.parametrized ? "parametrizations.weight.original1" : "weight_v");
  s.w.pos_conv_kernel = dim(t, v, 2, 3, s.w.pos_conv_kernel);
  const int per_group = dim(t, v, 1, 3, 0);
  if (per_group > 0 && s.w.hidden_size % per_group == 0) s.w.pos_conv_groups = s.w.hidden_size / per_group;

  // The set-up: the option, else PPE.pe's length ((600 // period + 1)·period rows), else feature_dim.
  const int pe_rows = dim(t, "PPE.pe", 1, 3, 0);
  const int D = dim(t, "audio_feature_map.weight", 0, 2, dim(t, "vertice_map.weight", 0, 2, 0));
  if (!dataset.empty()) {
    s.dataset = normalise_dataset(dataset, t.path);
  } else if (pe_rows == (kMaxSeqLen / 30 + 1) * 30) {
    s.dataset = "vocaset";
  } else if (pe_rows == (kMaxSeqLen / 25 + 1) * 25) {
    s.dataset = "biwi";
  } else if (D == 64) {
    s.dataset = "vocaset";
  } else if (D == 128) {
    s.dataset = "biwi";
  } else if (!strict) {
    s.dataset = "vocaset";  // the table to compare against; load_faceformer asks for the dataset instead
  } else {
    throw FormatError(t.path, "cannot tell whether this FaceFormer checkpoint is for vocaset or BIWI (PPE.pe has " +
                                  std::to_string(pe_rows) + " rows, feature_dim is " + std::to_string(D) +
                                  "); give the dataset (" + option_ref("dataset") + " vocaset|biwi)");
  }
  const bool biwi = s.dataset == "biwi";
  s.period = biwi ? 25 : 30;
  s.D = D > 0 ? D : (biwi ? 128 : 64);
  s.V = dim(t, "vertice_map.weight", 1, 2, dim(t, "vertice_map_r.weight", 0, 2, biwi ? 70110 : 15069));
  s.subjects = dim(t, "obj_vector.weight", 1, 2, biwi ? 6 : 8);
  return s;
}

std::map<std::string, std::vector<int64_t>> table_for(const Sizes& s) {
  auto t = wav2vec2_expected_tensors(s.w, "audio_encoder.", s.parametrized);
  const int64_t H = s.w.hidden_size, D = s.D, V = s.V;
  t["audio_feature_map.weight"] = {D, H};
  t["audio_feature_map.bias"] = {D};
  t["vertice_map.weight"] = {D, V};
  t["vertice_map.bias"] = {D};
  t["PPE.pe"] = {1, (kMaxSeqLen / s.period + 1) * s.period, D};
  const std::string p = "transformer_decoder.layers.0.";
  for (const char* a : {"self_attn", "multihead_attn"}) {
    t[p + a + ".in_proj_weight"] = {3 * D, D};
    t[p + a + ".in_proj_bias"] = {3 * D};
    t[p + a + ".out_proj.weight"] = {D, D};
    t[p + a + ".out_proj.bias"] = {D};
  }
  t[p + "linear1.weight"] = {2 * D, D};
  t[p + "linear1.bias"] = {2 * D};
  t[p + "linear2.weight"] = {D, 2 * D};
  t[p + "linear2.bias"] = {D};
  for (const char* n : {"norm1", "norm2", "norm3"}) {
    t[p + n + ".weight"] = {D};
    t[p + n + ".bias"] = {D};
  }
  t["vertice_map_r.weight"] = {V, D};
  t["vertice_map_r.bias"] = {V};
  t["obj_vector.weight"] = {D, s.subjects};
  return t;
}

bool ignored(const std::string& name) { return name == "audio_encoder.masked_spec_embed"; }

/// ALiBi slopes of init_biased_mask's get_slopes (faceformer.py:11-20), in float32 as torch.Tensor holds them.
std::vector<float> alibi_slopes(int n) {
  auto pow2 = [](int m) {
    const double start = std::pow(2.0, -std::pow(2.0, -(std::log2(static_cast<double>(m)) - 3)));
    std::vector<double> r;
    for (int i = 0; i < m; ++i) r.push_back(start * std::pow(start, i));
    return r;
  };
  std::vector<double> r;
  const double l = std::log2(static_cast<double>(n));
  if (l == std::floor(l)) {
    r = pow2(n);
  } else {
    const int c = 1 << static_cast<int>(std::floor(l));
    r = pow2(c);
    std::vector<double> extra = pow2(2 * c);
    for (int i = 0; i < n - c; ++i) r.push_back(extra[static_cast<size_t>(2 * i)]);
  }
  return std::vector<float>(r.begin(), r.end());
}

/// y (n) = W (n × m) · x (m) + b, float accumulation in a fixed order.
void matvec(const float* W, const float* b, const float* x, int n, int m, float* y) {
  for (int i = 0; i < n; ++i) {
    const float* w = W + sz(i, m);
    float s = 0.0f;
    for (int j = 0; j < m; ++j) s += w[j] * x[j];
    y[i] = s + b[i];
  }
}

/// F.interpolate(mode="linear", align_corners=True) with PyTorch's index arithmetic (x: Tin × C →
/// y: Tout × C, time-major): the scale (Tin − 1)/(Tout − 1) is rounded to float32 first, and the
/// source position is scale·i from that float. Measured on torch 1.13 (tools/fixtures/faceformer_official.py's
/// torch): outputs within one float32 rounding of torch's for 1252 → 751 frames, where the scale
/// in double (runner::interpolate_linear, Imitator's) moves the weights by up to 1e-5 at 25 s.
void interpolate_linear_torch(const float* x, int Tin, int C, int Tout, float* y) {
  const float scale = Tout > 1 ? static_cast<float>(Tin - 1) / static_cast<float>(Tout - 1) : 0.0f;
  for (int i = 0; i < Tout; ++i) {
    const double src = static_cast<double>(scale) * i;
    const int i0 = std::min(static_cast<int>(src), Tin - 1);
    const int i1 = std::min(i0 + 1, Tin - 1);
    const float w1 = static_cast<float>(src - i0);
    const float w0 = 1.0f - w1;
    const float* a = x + sz(i0, C);
    const float* b = x + sz(i1, C);
    float* o = y + sz(i, C);
    for (int c = 0; c < C; ++c) o[c] = w0 * a[c] + w1 * b[c];
  }
}

class FaceFormer final : public Model {
 public:
  FaceFormer(const TensorTable& t, const Sizes& s) : table_(t), s_(s), slopes_(alibi_slopes(kHeads)) {}

  void bind() {
    auto get = [this](const std::string& name) { return this->get(name); };
    w2v_.bind(s_.w, "audio_encoder.", s_.parametrized, get);
    afm_w_ = get("audio_feature_map.weight");
    afm_b_ = get("audio_feature_map.bias");
    vm_w_ = get("vertice_map.weight");
    vm_b_ = get("vertice_map.bias");
    pe_ = get("PPE.pe");
    const std::string p = "transformer_decoder.layers.0.";
    sa_w_ = get(p + "self_attn.in_proj_weight");
    sa_b_ = get(p + "self_attn.in_proj_bias");
    sa_ow_ = get(p + "self_attn.out_proj.weight");
    sa_ob_ = get(p + "self_attn.out_proj.bias");
    ca_w_ = get(p + "multihead_attn.in_proj_weight");
    ca_b_ = get(p + "multihead_attn.in_proj_bias");
    ca_ow_ = get(p + "multihead_attn.out_proj.weight");
    ca_ob_ = get(p + "multihead_attn.out_proj.bias");
    l1_w_ = get(p + "linear1.weight");
    l1_b_ = get(p + "linear1.bias");
    l2_w_ = get(p + "linear2.weight");
    l2_b_ = get(p + "linear2.bias");
    for (int k = 0; k < 3; ++k) {
      n_w_[k] = get(p + "norm" + std::to_string(k + 1) + ".weight");
      n_b_[k] = get(p + "norm" + std::to_string(k + 1) + ".bias");
    }
    vr_w_ = get("vertice_map_r.weight");
    vr_b_ = get("vertice_map_r.bias");
    obj_ = get("obj_vector.weight");
    weights_.check_finite();
    w2v_.finalize(table_.path);
    // fold = vertice_map.weight · vertice_map_r.weight (D × D), fold_bias = vertice_map(vertice_map_r.bias).
    fold_.resize(sz(s_.D, s_.D));
    gemm_ab(s_.D, s_.D, s_.V, vm_w_, s_.V, vr_w_, s_.D, fold_.data(), s_.D);
    fold_b_.resize(static_cast<size_t>(s_.D));
    linear(vr_b_, 1, s_.V, vm_w_, vm_b_, s_.D, fold_b_.data());
  }

  std::string arch() const override { return "faceformer"; }
  std::string dataset() const override { return s_.dataset; }
  double fps() const override { return biwi() ? 25.0 : 30.0; }
  int vertice_dim() const override { return s_.V; }
  int num_conditions() const override { return s_.subjects; }
  std::vector<std::string> train_subjects() const override {
    // The official defaults (main.py's --train_subjects; README's BIWI command), when the count fits.
    if (!biwi() && s_.subjects == 8) return std::vector<std::string>(std::begin(kVocasetSubjects), std::end(kVocasetSubjects));
    if (biwi() && s_.subjects == 6) return std::vector<std::string>(std::begin(kBiwiSubjects), std::end(kBiwiSubjects));
    return {};
  }
  int output_frames(size_t n) const override { return frames_for(w2v_.cnn_frames(n)); }
  std::vector<float> predict(const float* audio, size_t n, const float* template_xyz, int condition) const override;
  std::vector<std::string> files() const override { return {table_.path}; }

 private:
  bool biwi() const noexcept { return s_.dataset == "biwi"; }
  /// predict()'s frame_num from the CNN frame count (wav2vec.py:95-102, faceformer.py:141-144).
  int frames_for(int t50) const noexcept {
    if (t50 < 1) return 0;
    if (biwi()) return (t50 - t50 % 2) / 2;  // the odd last feature is cut, two features per frame
    // linear_interpolation: int(T50 / 50.0 · 30) in double precision.
    return static_cast<int>(static_cast<double>(t50) / 50.0 * 30.0);
  }
  const float* get(const std::string& name) { return weights_.get(table_, name); }

  TensorTable table_;  // keeps the data alive
  Sizes s_;
  std::vector<float> slopes_;
  WeightBinder weights_;  // the weights converted at load, and the NaN check
  Wav2Vec2Encoder w2v_;
  const float *afm_w_ = nullptr, *afm_b_ = nullptr, *vm_w_ = nullptr, *vm_b_ = nullptr, *pe_ = nullptr;
  const float *sa_w_ = nullptr, *sa_b_ = nullptr, *sa_ow_ = nullptr, *sa_ob_ = nullptr;
  const float *ca_w_ = nullptr, *ca_b_ = nullptr, *ca_ow_ = nullptr, *ca_ob_ = nullptr;
  const float *l1_w_ = nullptr, *l1_b_ = nullptr, *l2_w_ = nullptr, *l2_b_ = nullptr;
  const float* n_w_[3] = {nullptr, nullptr, nullptr};
  const float* n_b_[3] = {nullptr, nullptr, nullptr};
  const float *vr_w_ = nullptr, *vr_b_ = nullptr, *obj_ = nullptr;
  std::vector<float> fold_, fold_b_;
};

std::vector<float> FaceFormer::predict(const float* audio, size_t n, const float* template_xyz, int condition) const {
  const std::string& path = table_.path;
  if (condition < 0 || condition >= s_.subjects)
    throw InputError(path, "condition " + std::to_string(condition) + " is outside the model's " + std::to_string(s_.subjects) +
                               " training subjects (0.." + std::to_string(s_.subjects - 1) + ")");
  const int t50 = w2v_.cnn_frames(n);
  const int T = frames_for(t50);
  if (T < 1)
    throw InputError(path, "audio of " + std::to_string(n) + " samples (" + std::to_string(static_cast<double>(n) / 16000.0) +
                               " s at 16 kHz) is too short: the model needs at least one output frame");
  StageClock clock;
  // (1) normalisation and CNN.
  FloatBuffer feats = w2v_.features(audio, n);
  clock.lap("feature extractor");
  check_interrupted();
  // (2) the set-up's frame-rate rule on the CNN output (wav2vec.py:95-102).
  const int C = s_.w.conv_dim.back(), H = s_.w.hidden_size;
  int S = 0;  // memory frames
  FloatBuffer x;
  if (biwi()) {
    S = 2 * T;  // the even cut: the first 2T rows (an odd last feature is dropped)
    x = FloatBuffer(sz(S, C));
    std::memcpy(x.data(), feats.data(), sizeof(float) * sz(S, C));
  } else {
    S = T;
    x = FloatBuffer(sz(T, C));
    interpolate_linear_torch(feats.data(), t50, C, T, x.data());
  }
  feats = FloatBuffer();
  // (3) the encoder, then audio_feature_map.
  FloatBuffer hidden = w2v_.encode(std::move(x), S);
  const int D = s_.D, V = s_.V, hd = D / kHeads, F = 2 * D;
  std::vector<float> memory(sz(S, D));
  linear(hidden.data(), S, H, afm_w_, afm_b_, D, memory.data());
  hidden = FloatBuffer();
  // Cross-attention keys and values of every memory frame (in_proj rows [D, 2D) and [2D, 3D)).
  std::vector<float> mk(biwi() ? sz(S, D) : 0), mv(sz(S, D));
  if (biwi()) linear(memory.data(), S, D, ca_w_ + sz(D, D), ca_b_ + D, D, mk.data());
  linear(memory.data(), S, D, ca_w_ + sz(2 * D, D), ca_b_ + 2 * D, D, mv.data());
  // vocaset: row t sees memory frame t alone (softmax weight exactly 1): out_proj(v_t) for all t at once.
  std::vector<float> cross;
  if (!biwi()) {
    cross.resize(sz(T, D));
    linear(mv.data(), T, D, ca_ow_, ca_ob_, D, cross.data());
  }
  clock.lap("encoder+memory");

  // style = obj_vector(one_hot) = column `condition` of obj_vector.weight [D, subjects].
  std::vector<float> style(static_cast<size_t>(D));
  for (int d = 0; d < D; ++d) style[static_cast<size_t>(d)] = obj_[sz(d, s_.subjects) + static_cast<size_t>(condition)];
  const float qscale = 1.0f / std::sqrt(static_cast<float>(hd));
  std::vector<float> kc(sz(T, D)), vc(sz(T, D)), y(sz(T, D)), out(sz(T, V));
  std::vector<float> token = style, xv(static_cast<size_t>(D)), qkv(static_cast<size_t>(3 * D)), att(static_cast<size_t>(D)),
                     tmp(static_cast<size_t>(D)), hid(static_cast<size_t>(F)), scores(static_cast<size_t>(T)),
                     q(static_cast<size_t>(D));
  for (int t = 0; t < T; ++t) {
    // PPE: pe[t mod period] (the buffer repeats one period; past 600 frames the same rows continue).
    const float* pe = pe_ + sz(t % s_.period, D);
    for (int i = 0; i < D; ++i) xv[static_cast<size_t>(i)] = token[static_cast<size_t>(i)] + pe[i];
    // Self-attention of the new row against the cached rows 0..t, with the temporal bias
    // slope_h · −floor((t − j)/period) (init_biased_mask, faceformer.py:21-28).
    matvec(sa_w_, sa_b_, xv.data(), 3 * D, D, qkv.data());
    std::memcpy(kc.data() + sz(t, D), qkv.data() + D, sizeof(float) * static_cast<size_t>(D));
    std::memcpy(vc.data() + sz(t, D), qkv.data() + 2 * D, sizeof(float) * static_cast<size_t>(D));
    for (int h = 0; h < kHeads; ++h) {
      const float* qh = qkv.data() + h * hd;
      const float slope = slopes_[static_cast<size_t>(h)];
      for (int j = 0; j <= t; ++j) {
        const float* kj = kc.data() + sz(j, D) + h * hd;
        float sc = 0.0f;
        for (int e = 0; e < hd; ++e) sc += (qh[e] * qscale) * kj[e];
        scores[static_cast<size_t>(j)] = sc + slope * static_cast<float>(-((t - j) / s_.period));
      }
      softmax_row(scores.data(), t + 1);
      for (int e = 0; e < hd; ++e) {
        float sc = 0.0f;
        for (int j = 0; j <= t; ++j) sc += scores[static_cast<size_t>(j)] * vc[sz(j, D) + h * hd + e];
        att[static_cast<size_t>(h * hd + e)] = sc;
      }
    }
    matvec(sa_ow_, sa_ob_, att.data(), D, D, tmp.data());
    for (int i = 0; i < D; ++i) xv[static_cast<size_t>(i)] += tmp[static_cast<size_t>(i)];
    layer_norm_rows(xv.data(), 1, D, n_w_[0], n_b_[0], kEps, xv.data());
    // Cross-attention under the alignment mask (enc_dec_mask, faceformer.py:31-39).
    if (biwi()) {
      matvec(ca_w_, ca_b_, xv.data(), D, D, q.data());
      for (int h = 0; h < kHeads; ++h) {
        float sc[2];
        for (int j = 0; j < 2; ++j) {
          const float* kj = mk.data() + sz(2 * t + j, D) + h * hd;
          float a = 0.0f;
          for (int e = 0; e < hd; ++e) a += (q[static_cast<size_t>(h * hd + e)] * qscale) * kj[e];
          sc[j] = a;
        }
        softmax_row(sc, 2);
        const float* v0 = mv.data() + sz(2 * t, D) + h * hd;
        const float* v1 = v0 + D;
        for (int e = 0; e < hd; ++e) att[static_cast<size_t>(h * hd + e)] = sc[0] * v0[e] + sc[1] * v1[e];
      }
      matvec(ca_ow_, ca_ob_, att.data(), D, D, tmp.data());
      for (int i = 0; i < D; ++i) xv[static_cast<size_t>(i)] += tmp[static_cast<size_t>(i)];
    } else {
      const float* ca = cross.data() + sz(t, D);
      for (int i = 0; i < D; ++i) xv[static_cast<size_t>(i)] += ca[i];
    }
    layer_norm_rows(xv.data(), 1, D, n_w_[1], n_b_[1], kEps, xv.data());
    matvec(l1_w_, l1_b_, xv.data(), F, D, hid.data());
    relu(hid.data(), hid.size());
    matvec(l2_w_, l2_b_, hid.data(), D, F, tmp.data());
    for (int i = 0; i < D; ++i) xv[static_cast<size_t>(i)] += tmp[static_cast<size_t>(i)];
    layer_norm_rows(xv.data(), 1, D, n_w_[2], n_b_[2], kEps, xv.data());
    // The next token is vertice_map(vertice_map_r(y_t)) + style = fold·y_t + fold_bias + style
    // (both maps are affine, folded at load); the offsets of every frame are computed after the loop.
    std::memcpy(y.data() + sz(t, D), xv.data(), sizeof(float) * static_cast<size_t>(D));
    if (t + 1 < T) {
      matvec(fold_.data(), fold_b_.data(), xv.data(), D, D, token.data());
      for (int i = 0; i < D; ++i) token[static_cast<size_t>(i)] += style[static_cast<size_t>(i)];
    }
    if ((t & 255) == 0) check_interrupted();
  }
  clock.lap("decoder");
  release_cached_blocks();
  // vertice_map_r of every decoder output row at once, + template.
  linear(y.data(), T, D, vr_w_, vr_b_, V, out.data());
  for (int t = 0; t < T; ++t) {
    float* row = out.data() + sz(t, V);
    for (int i = 0; i < V; ++i) row[i] += template_xyz[i];
  }
  if (any_nonfinite(out.data(), out.size())) throw FormatError(path, "the model produced NaN or Inf vertices for this audio");
  return out;
}

}  // namespace

std::map<std::string, std::vector<int64_t>> faceformer_expected_tensors(const TensorTable& t, const std::string& dataset) {
  return table_for(infer(t, dataset, false));
}

std::unique_ptr<Model> load_faceformer(const TensorTable& t, const LoadOptions& o) {
  const Sizes s = infer(t, o.dataset, true);
  const auto expected = table_for(s);
  // Whisper-style: the first problem in name order.
  validate_weights(t, expected, ignored, [&](const std::string&, const std::vector<int64_t>& shape) {
    return " " + shape_text(shape) + " for a FaceFormer " + s.dataset + " checkpoint";
  });
  if (s.w.conv_kernel != kBaseKernels)
    throw FormatError(t.path, "the audio encoder's feature extractor is not wav2vec 2.0's (7 convolutions of kernels 10,3,3,3,3,2,2)");
  if (s.w.hidden_size % 64)
    throw FormatError(t.path, "audio encoder hidden size " + std::to_string(s.w.hidden_size) +
                                  " is not a multiple of 64 (wav2vec 2.0's head width)");
  if (s.D % kHeads)
    throw FormatError(t.path, "feature_dim " + std::to_string(s.D) + " is not divisible by the decoder's 4 heads");
  if (s.V % 3) throw FormatError(t.path, "vertice_dim " + std::to_string(s.V) + " is not a multiple of 3");
  auto m = std::make_unique<FaceFormer>(t, s);
  m->bind();
  return m;
}

}  // namespace lipbench::runner
