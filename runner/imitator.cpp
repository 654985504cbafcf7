#include "runner/imitator.hpp"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <cstring>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/finite.hpp"
#include "core/rng.hpp"
#include "io/safetensors.hpp"
#include "runner/kernels.hpp"
#include "runner/model.hpp"
#include "runner/wav2vec2.hpp"
#include "runner/weight_binder.hpp"

namespace lipbench::runner {
namespace {

constexpr float kEps = 1e-5f;

struct DecoderLayer {
  const float *sa_w, *sa_b, *sa_ow, *sa_ob;  // packed in_proj [3D, D] (q, k, v rows), out_proj
  const float *ca_w, *ca_b, *ca_ow, *ca_ob;
  const float *l1_w, *l1_b, *l2_w, *l2_b;
  const float *n1_w, *n1_b, *n2_w, *n2_b, *n3_w, *n3_b;
};

size_t sz(int a, int b) { return static_cast<size_t>(a) * static_cast<size_t>(b); }

}  // namespace

struct ImitatorModel::Impl {
  ImitatorConfig config;
  std::string path;
  TensorTable table;  // the weights (a lipbench model file or a released checkpoint), names as MODEL.md
  MotionDecoder motion;
  Wav2Vec2Encoder w2v;                     // audio_encoder.* (runner/wav2vec2.hpp)
  const float *afm_w = nullptr, *afm_b = nullptr;
  std::vector<DecoderLayer> dec;

  // Every weight is checked for NaN/Inf once, after all are looked up (check_finite: one parallel
  // pass over the 380 MB of a full-size model instead of one serial pass per tensor).
  WeightBinder weights;
  const float* get(const std::string& name) { return weights.get(table, name); }
  void check_finite() { weights.check_finite(); }
  std::vector<float> copy(const std::string& name) { return weights.copy(table, name); }

  void encode_audio(const float* audio, size_t n, int frames, Trace* trace, std::vector<float>& memory, int& t30) const;
  void decode(const std::vector<float>& memory, int T, const float* style_token, std::vector<float>& viseme) const;
  void decode_dropout(const std::vector<float>& memory, int T, const float* style_token, double p, uint64_t seed,
                      std::vector<uint8_t>* keep_log, std::vector<float>& viseme) const;
};

ImitatorModel::ImitatorModel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ImitatorModel::ImitatorModel(ImitatorModel&&) noexcept = default;
ImitatorModel& ImitatorModel::operator=(ImitatorModel&&) noexcept = default;
ImitatorModel::~ImitatorModel() = default;

ImitatorModel ImitatorModel::load(const std::string& path) {
  io::SafeTensors st = io::SafeTensors::open(path);
  const auto& meta = st.metadata();
  auto fmt = meta.find("format");
  if (fmt == meta.end() || fmt->second != kImitatorFormat)
    throw FormatError(path, std::string("not a lipbench Imitator model (safetensors metadata 'format' is ") +
                                (fmt == meta.end() ? "missing" : "'" + fmt->second + "'") + ", expected '" +
                                kImitatorFormat + "'; convert a checkpoint with tools/export_imitator.py)");
  auto cfg = meta.find("config");
  if (cfg == meta.end()) throw FormatError(path, "safetensors metadata has no 'config'");
  const ImitatorConfig c = ImitatorConfig::from_json(cfg->second, path);
  return load(tensor_table(std::move(st)), c);
}

bool ImitatorModel::parametrized_pos_conv(const TensorTable& t) {
  const std::string pc = "audio_encoder.encoder.pos_conv_embed.conv.";
  return t.tensors.count(pc + "parametrizations.weight.original0") || t.tensors.count(pc + "parametrizations.weight.original1");
}

ImitatorModel ImitatorModel::load(const TensorTable& table, const ImitatorConfig& config) {
  auto m = std::make_unique<Impl>();
  const std::string& path = table.path;
  m->path = path;
  m->table = table;
  m->config = config;
  const ImitatorConfig& c = m->config;
  const bool parametrized = parametrized_pos_conv(m->table);
  io::validate_tensors(m->table.tensors, c.expected_tensors(parametrized), ImitatorConfig::ignored_tensor, path);
  prefetch_tensors(m->table);  // every weight is read below (NaN check) and in each forward pass

  Impl* raw = m.get();
  m->w2v.bind(c.wav2vec2(), "audio_encoder.", parametrized, [raw](const std::string& name) { return raw->get(name); });
  m->check_finite();  // before anything is computed from the weights
  m->w2v.finalize(path);
  m->afm_w = m->get("audio_feature_map.weight");
  m->afm_b = m->get("audio_feature_map.bias");
  for (int l = 0; l < c.decoder_layers; ++l) {
    const std::string p = "transformer_decoder.layers." + std::to_string(l) + ".";
    DecoderLayer d{};
    d.sa_w = m->get(p + "self_attn.in_proj_weight");
    d.sa_b = m->get(p + "self_attn.in_proj_bias");
    d.sa_ow = m->get(p + "self_attn.out_proj.weight");
    d.sa_ob = m->get(p + "self_attn.out_proj.bias");
    d.ca_w = m->get(p + "multihead_attn.in_proj_weight");
    d.ca_b = m->get(p + "multihead_attn.in_proj_bias");
    d.ca_ow = m->get(p + "multihead_attn.out_proj.weight");
    d.ca_ob = m->get(p + "multihead_attn.out_proj.bias");
    d.l1_w = m->get(p + "linear1.weight");
    d.l1_b = m->get(p + "linear1.bias");
    d.l2_w = m->get(p + "linear2.weight");
    d.l2_b = m->get(p + "linear2.bias");
    d.n1_w = m->get(p + "norm1.weight");
    d.n1_b = m->get(p + "norm1.bias");
    d.n2_w = m->get(p + "norm2.weight");
    d.n2_b = m->get(p + "norm2.bias");
    d.n3_w = m->get(p + "norm3.weight");
    d.n3_b = m->get(p + "norm3.bias");
    m->dec.push_back(d);
  }

  MotionDecoder& md = m->motion;
  md.feature_dim = c.feature_dim;
  md.num_classes = c.num_identity_classes;
  md.vertice_dim = c.vertice_dim;
  md.leaky_slope = static_cast<float>(c.leaky_slope);
  md.obj_vector = m->copy("obj_vector.weight");
  for (int k = 0; k < 4; ++k) {
    md.weight[static_cast<size_t>(k)] = m->copy("vertice_map_r.decoder." + std::to_string(2 * k) + ".weight");
    md.bias[static_cast<size_t>(k)] = m->copy("vertice_map_r.decoder." + std::to_string(2 * k) + ".bias");
  }
  md.final_weight = m->copy("vertice_map_r.final_out_layer.weight");
  md.final_bias = m->copy("vertice_map_r.final_out_layer.bias");
  m->check_finite();
  return ImitatorModel(std::move(m));
}

const ImitatorConfig& ImitatorModel::config() const noexcept { return impl_->config; }
const std::string& ImitatorModel::path() const noexcept { return impl_->path; }
const MotionDecoder& ImitatorModel::motion() const noexcept { return impl_->motion; }
MotionDecoder& ImitatorModel::motion() noexcept { return impl_->motion; }

namespace {

int motion_frames(const ImitatorConfig& c, int t50) {
  // int(T50 / input_fps * output_fps) in double precision, truncated (FaceFormer).
  return static_cast<int>(static_cast<double>(t50) / c.input_fps * c.output_fps);
}

}  // namespace

int ImitatorModel::output_frames(size_t n) const noexcept { return motion_frames(impl_->config, impl_->w2v.cnn_frames(n)); }

void ImitatorModel::Impl::encode_audio(const float* audio_samples, size_t n, int frames, Trace* trace,
                                       std::vector<float>& memory, int& t30) const {
  const ImitatorConfig& c = config;
  const int t50 = w2v.cnn_frames(n);
  // frames > 0: style_forward's linear_interpolation(..., output_len=frame_num), the same
  // F.interpolate(align_corners=True) to a given length instead of int(T50/50·30).
  t30 = frames > 0 && t50 >= 1 ? frames : motion_frames(c, t50);
  if (t50 < 1 || t30 < 1)
    throw InputError(path, "audio of " + std::to_string(n) + " samples (" + std::to_string(static_cast<double>(n) / 16000.0) +
                               " s at 16 kHz) is too short: the model needs at least one output frame");
  StageClock clock;
  // Normalisation and feature extractor (runner/wav2vec2.hpp, step 1).
  const int cin = c.conv_dim.back(), L = t50;
  FloatBuffer feats = w2v.features(audio_samples, n);
  clock.lap("feature extractor");
  check_interrupted();  // Ctrl-C: stop between stages (not inside a parallel region)
  if (trace) {
    trace->cnn = feats.to_vector();
    trace->t50 = t50;
    trace->t30 = t30;
  }
  // Interpolation to the motion rate, on the CNN output (FaceFormer's rule, step 2).
  const int T = t30, C = cin, H = c.hidden_size;
  FloatBuffer xi(sz(T, C));
  interpolate_linear(feats.data(), L, C, T, xi.data());
  feats = FloatBuffer();
  if (trace) trace->interp = xi.to_vector();
  // Projection, positional conv and encoder layers (step 3).
  FloatBuffer h = w2v.encode(std::move(xi), T);
  if (trace) trace->encoder = h.to_vector();
  memory.assign(sz(T, c.feature_dim), 0.0f);
  linear(h.data(), T, H, afm_w, afm_b, c.feature_dim, memory.data());
  if (trace) trace->memory = memory;
}

namespace {

/// y (n) = W (n × m) · x (m) + b, float accumulation in a fixed order.
void matvec(const float* W, const float* b, const float* x, int n, int m, float* y) {
  for (int i = 0; i < n; ++i) {
    const float* w = W + sz(i, m);
    float s = 0.0f;
    for (int j = 0; j < m; ++j) s += w[j] * x[j];
    y[i] = s + b[i];
  }
}

void layer_norm_vec(float* x, int n, const float* g, const float* b) { layer_norm_rows(x, 1, n, g, b, kEps, x); }

}  // namespace

void ImitatorModel::Impl::decode(const std::vector<float>& memory, int T, const float* style_token,
                                 std::vector<float>& viseme) const {
  const ImitatorConfig& c = config;
  const int D = c.feature_dim, nh = c.decoder_heads, hd = D / nh, F = c.decoder_ffn;
  const float qscale = 1.0f / std::sqrt(static_cast<float>(hd));
  const size_t nl = dec.size();
  // Cross-attention: the memory mask is open only at [i, i], so output i attends to audio frame i
  // alone and equals out_proj(v_proj(memory_i)), for every position at once.
  std::vector<std::vector<float>> cross(nl);
  {
    std::vector<float> vproj(sz(T, D));
    for (size_t l = 0; l < nl; ++l) {
      const DecoderLayer& d = dec[l];
      linear(memory.data(), T, D, d.ca_w + sz(2 * D, D), d.ca_b + 2 * D, D, vproj.data());
      cross[l].assign(sz(T, D), 0.0f);
      linear(vproj.data(), T, D, d.ca_ow, d.ca_ob, D, cross[l].data());
    }
  }
  // Positional term: the released code adds pe[0] = (sin 0, cos 0, …) to every token.
  auto pe = [&](int pos, float* out) {
    const int p = c.positional_encoding == "sinusoidal" ? pos : 0;
    for (int i = 0; i < D; i += 2) {
      const float div = std::exp(static_cast<float>(i) * (-std::log(10000.0f) / static_cast<float>(D)));
      const float arg = static_cast<float>(p) * div;
      out[i] = std::sin(arg);
      if (i + 1 < D) out[i + 1] = std::cos(arg);
    }
  };
  std::vector<std::vector<float>> kcache(nl, std::vector<float>(sz(T, D))), vcache(nl, std::vector<float>(sz(T, D)));
  viseme.assign(sz(T, D), 0.0f);
  std::vector<float> token(static_cast<size_t>(D), 0.0f), x(static_cast<size_t>(D)), qkv(static_cast<size_t>(3 * D)),
      att(static_cast<size_t>(D)), tmp(static_cast<size_t>(D)), hid(static_cast<size_t>(F)),
      scores(static_cast<size_t>(T)), pev(static_cast<size_t>(D));
  // One decoder step at position t for input token `tok`: writes the keys/values of position t
  // into the caches and returns the output in x.
  auto step = [&](int t, const float* tok) {
    pe(t, pev.data());
    for (int i = 0; i < D; ++i) x[static_cast<size_t>(i)] = tok[i] + pev[static_cast<size_t>(i)];
    for (size_t l = 0; l < nl; ++l) {
      const DecoderLayer& d = dec[l];
      matvec(d.sa_w, d.sa_b, x.data(), 3 * D, D, qkv.data());
      float* kc = kcache[l].data();
      float* vc = vcache[l].data();
      std::memcpy(kc + sz(t, D), qkv.data() + D, sizeof(float) * static_cast<size_t>(D));
      std::memcpy(vc + sz(t, D), qkv.data() + 2 * D, sizeof(float) * static_cast<size_t>(D));
      for (int h = 0; h < nh; ++h) {
        const float* qh = qkv.data() + h * hd;
        for (int j = 0; j <= t; ++j) {
          const float* kj = kc + sz(j, D) + h * hd;
          float s = 0.0f;
          for (int e = 0; e < hd; ++e) s += (qh[e] * qscale) * kj[e];
          scores[static_cast<size_t>(j)] = s;
        }
        softmax_row(scores.data(), t + 1);
        for (int e = 0; e < hd; ++e) {
          float s = 0.0f;
          for (int j = 0; j <= t; ++j) s += scores[static_cast<size_t>(j)] * vc[sz(j, D) + h * hd + e];
          att[static_cast<size_t>(h * hd + e)] = s;
        }
      }
      matvec(d.sa_ow, d.sa_ob, att.data(), D, D, tmp.data());
      for (int i = 0; i < D; ++i) x[static_cast<size_t>(i)] += tmp[static_cast<size_t>(i)];
      layer_norm_vec(x.data(), D, d.n1_w, d.n1_b);
      const float* ca = cross[l].data() + sz(t, D);
      for (int i = 0; i < D; ++i) x[static_cast<size_t>(i)] += ca[i];
      layer_norm_vec(x.data(), D, d.n2_w, d.n2_b);
      matvec(d.l1_w, d.l1_b, x.data(), F, D, hid.data());
      relu(hid.data(), hid.size());
      matvec(d.l2_w, d.l2_b, hid.data(), D, F, tmp.data());
      for (int i = 0; i < D; ++i) x[static_cast<size_t>(i)] += tmp[static_cast<size_t>(i)];
      layer_norm_vec(x.data(), D, d.n3_w, d.n3_b);
    }
  };
  // Step 0 on the zero token; its output is token 1 (raw, no projection).
  step(0, token.data());
  token = x;
  if (style_token && T > 1) {
    // The released code: from step 1 on token 0 is the style embedding, so position 0 is
    // recomputed with it (its keys/values replace the zero token's; its output is row 0).
    step(0, style_token);
  }
  std::memcpy(viseme.data(), x.data(), sizeof(float) * static_cast<size_t>(D));
  for (int t = 1; t < T; ++t) {
    step(t, token.data());
    std::memcpy(viseme.data() + sz(t, D), x.data(), sizeof(float) * static_cast<size_t>(D));
    token = x;  // the output at position t is token t+1
    if ((t & 255) == 0) check_interrupted();
  }
}

namespace {

/// Inverted dropout as PyTorch's: an element is kept with probability 1 − p (u ≥ p) and scaled
/// by 1/(1 − p), else zeroed. Every flag is appended to `log` when given.
struct Dropout {
  Rng rng;  // the masks' generator (core/rng.hpp)
  double p;
  float scale;
  std::vector<uint8_t>* log;
  bool keep() {
    const bool k = rng.uniform() >= p;
    if (log) log->push_back(k ? 1 : 0);
    return k;
  }
  /// x[i] *= keep ? scale : 0, for i in [0, n), in index order.
  void apply(float* x, size_t n) {
    for (size_t i = 0; i < n; ++i) x[i] = keep() ? x[i] * scale : 0.0f;
  }
};

}  // namespace

// Dropout mode: the official loop, not the key/value cache. At step i the decoder re-runs over
// the whole prefix of i + 1 tokens with fresh masks (so the keys and values of earlier positions
// change from step to step and cannot be cached); token i + 1 is the last row of step i's output,
// and the features are the whole output of the last step. Masks are drawn in the order PyTorch
// applies them (docs/MODEL.md "Draw order"); attention weights that are exactly zero (above the
// causal diagonal; every cross-attention column but [r, r]) get no draw, since any mask leaves them 0.
void ImitatorModel::Impl::decode_dropout(const std::vector<float>& memory, int T, const float* style_token, double p,
                                         uint64_t seed, std::vector<uint8_t>* keep_log,
                                         std::vector<float>& viseme) const {
  const ImitatorConfig& c = config;
  const int D = c.feature_dim, nh = c.decoder_heads, hd = D / nh, F = c.decoder_ffn;
  const float qscale = 1.0f / std::sqrt(static_cast<float>(hd));
  const size_t nl = dec.size();
  Dropout drop{Rng(seed), p, static_cast<float>(1.0 / (1.0 - p)), keep_log};
  // Cross-attention row r attends to memory row r alone (softmax weight exactly 1), so before its
  // dropout it is v_proj(memory_r); the weight's dropout scales each head's block by 0 or 1/(1 − p).
  std::vector<std::vector<float>> vproj(nl, std::vector<float>(sz(T, D)));
  for (size_t l = 0; l < nl; ++l)
    linear(memory.data(), T, D, dec[l].ca_w + sz(2 * D, D), dec[l].ca_b + 2 * D, D, vproj[l].data());
  const bool sinusoidal = c.positional_encoding == "sinusoidal";
  std::vector<float> tokens(sz(T, D), 0.0f);  // row r ≥ 1: the output row of step r − 1
  std::vector<float> x(sz(T, D)), qkv(sz(T, 3 * D)), att(sz(T, D)), tmp(sz(T, D)), hid(sz(T, F)),
      scores(static_cast<size_t>(T));
  for (int i = 0; i < T; ++i) {
    const int n = i + 1;
    // Token 0: zeros at step 0; the style token from step 1 on in first_token "style".
    const float* tok0 = style_token && i > 0 ? style_token : tokens.data();
    for (int r = 0; r < n; ++r) {
      const float* tok = r == 0 ? tok0 : tokens.data() + sz(r, D);
      float* xr = x.data() + sz(r, D);
      const int pos = sinusoidal ? r : 0;
      for (int e = 0; e < D; e += 2) {
        const float div = std::exp(static_cast<float>(e) * (-std::log(10000.0f) / static_cast<float>(D)));
        const float arg = static_cast<float>(pos) * div;
        xr[e] = tok[e] + std::sin(arg);
        if (e + 1 < D) xr[e + 1] = tok[e + 1] + std::cos(arg);
      }
    }
    drop.apply(x.data(), sz(n, D));  // PositionalEncoding's dropout
    for (size_t l = 0; l < nl; ++l) {
      const DecoderLayer& d = dec[l];
      linear(x.data(), n, D, d.sa_w, d.sa_b, 3 * D, qkv.data());
      for (int h = 0; h < nh; ++h)
        for (int r = 0; r < n; ++r) {
          const float* qh = qkv.data() + sz(r, 3 * D) + h * hd;
          for (int j = 0; j <= r; ++j) {
            const float* kj = qkv.data() + sz(j, 3 * D) + D + h * hd;
            float s = 0.0f;
            for (int e = 0; e < hd; ++e) s += (qh[e] * qscale) * kj[e];
            scores[static_cast<size_t>(j)] = s;
          }
          softmax_row(scores.data(), r + 1);
          drop.apply(scores.data(), static_cast<size_t>(r + 1));  // self-attention weights
          float* ar = att.data() + sz(r, D) + h * hd;
          for (int e = 0; e < hd; ++e) {
            float s = 0.0f;
            for (int j = 0; j <= r; ++j) s += scores[static_cast<size_t>(j)] * qkv[sz(j, 3 * D) + 2 * D + h * hd + e];
            ar[e] = s;
          }
        }
      linear(att.data(), n, D, d.sa_ow, d.sa_ob, D, tmp.data());
      drop.apply(tmp.data(), sz(n, D));  // dropout1
      add_inplace(x.data(), tmp.data(), sz(n, D));
      layer_norm_rows(x.data(), n, D, d.n1_w, d.n1_b, kEps, x.data());
      for (int h = 0; h < nh; ++h)
        for (int r = 0; r < n; ++r) {
          const float w = drop.keep() ? drop.scale : 0.0f;  // cross-attention weight [h, r, r]
          const float* v = vproj[l].data() + sz(r, D) + h * hd;
          float* ar = att.data() + sz(r, D) + h * hd;
          for (int e = 0; e < hd; ++e) ar[e] = w * v[e];
        }
      linear(att.data(), n, D, d.ca_ow, d.ca_ob, D, tmp.data());
      drop.apply(tmp.data(), sz(n, D));  // dropout2
      add_inplace(x.data(), tmp.data(), sz(n, D));
      layer_norm_rows(x.data(), n, D, d.n2_w, d.n2_b, kEps, x.data());
      linear(x.data(), n, D, d.l1_w, d.l1_b, F, hid.data());
      relu(hid.data(), sz(n, F));
      drop.apply(hid.data(), sz(n, F));  // dropout (between the feed-forward linears)
      linear(hid.data(), n, F, d.l2_w, d.l2_b, D, tmp.data());
      drop.apply(tmp.data(), sz(n, D));  // dropout3
      add_inplace(x.data(), tmp.data(), sz(n, D));
      layer_norm_rows(x.data(), n, D, d.n3_w, d.n3_b, kEps, x.data());
    }
    if (n < T) std::memcpy(tokens.data() + sz(n, D), x.data() + sz(i, D), sizeof(float) * static_cast<size_t>(D));
    if ((i & 15) == 0) check_interrupted();
  }
  viseme = std::move(x);
}

bool ImitatorModel::features_depend_on_style() const noexcept { return impl_->config.first_token == "style"; }

std::vector<float> ImitatorModel::viseme_features(const float* audio, size_t n, Trace* trace,
                                                  const float* style_token) const {
  FeatureOptions o;
  o.style_token = style_token;
  return viseme_features(audio, n, o, trace);
}

std::vector<float> ImitatorModel::viseme_features(const float* audio, size_t n, const FeatureOptions& o,
                                                  Trace* trace) const {
  if (o.frames < 0)
    throw InputError(impl_->path, "viseme features: option frames is " + std::to_string(o.frames) +
                                      " (must be 0 for int(T50/50·30) frames, or the number of 30 fps frames)");
  if (!(o.dropout >= 0.0 && o.dropout < 1.0))
    throw InputError(impl_->path, "viseme features: option dropout is " + std::to_string(o.dropout) +
                                      " (must be a probability in [0, 1); 0 = off)");
  const bool style = features_depend_on_style();
  if (style && !o.style_token)
    throw InputError(impl_->path, "this model's decoder starts from the style token (config first_token \"style\"): "
                                  "viseme features need the condition's style");
  std::vector<float> memory, viseme;
  int T = 0;
  impl_->encode_audio(audio, n, o.frames, trace, memory, T);
  StageClock clock;
  if (o.dropout > 0.0) {
    std::vector<uint8_t>* log = trace && trace->record_dropout ? &trace->dropout_keep : nullptr;
    if (log) log->clear();
    impl_->decode_dropout(memory, T, style ? o.style_token : nullptr, o.dropout, o.seed, log, viseme);
  } else {
    impl_->decode(memory, T, style ? o.style_token : nullptr, viseme);
  }
  clock.lap("viseme decoder");
  // The activation blocks are not needed again in this pass; the motion decoder's output (T·V·3
  // floats, 1 GB for 10 minutes at V = 5023) is a vector, so kept blocks would only add to the peak.
  release_cached_blocks();
  if (trace) trace->viseme = viseme;
  if (any_nonfinite(viseme.data(), viseme.size()))
    throw FormatError(impl_->path, "the model produced NaN or Inf viseme features for this audio");
  return viseme;
}

std::vector<float> ImitatorModel::predict(const float* audio, size_t n, const float* template_xyz, int condition,
                                          Trace* trace) const {
  const MotionDecoder& md = impl_->motion;
  std::vector<float> style = md.style_for_condition(condition);
  std::vector<float> out = md.vertices(viseme_features(audio, n, trace, style.data()), style.data(), template_xyz);
  if (any_nonfinite(out.data(), out.size()))
    throw FormatError(impl_->path, "the model produced NaN or Inf vertices for this audio");
  return out;
}

void set_runner_threads(int n) { set_kernel_threads(n); }

}  // namespace lipbench::runner
