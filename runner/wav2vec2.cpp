#include "runner/wav2vec2.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "core/atomic_file.hpp"
#include "core/error.hpp"

namespace lipbench::runner {
namespace {

constexpr float kEps = 1e-5f;

size_t sz(int a, int b) { return static_cast<size_t>(a) * static_cast<size_t>(b); }

}  // namespace

StageClock::StageClock() : on_(std::getenv("LIPBENCH_PROFILE") != nullptr), t_(std::chrono::steady_clock::now()) {}

void StageClock::lap(const char* stage) {
  if (!on_) return;
  auto now = std::chrono::steady_clock::now();
  std::fprintf(stderr, "lipbench profile: %-22s %8.1f ms\n", stage, std::chrono::duration<double, std::milli>(now - t_).count());
  t_ = now;
}

std::map<std::string, std::vector<int64_t>> wav2vec2_expected_tensors(const Wav2Vec2Config& c, const std::string& prefix,
                                                                      bool parametrized_pos_conv) {
  std::map<std::string, std::vector<int64_t>> t;
  const int64_t H = c.hidden_size;
  const std::string fe = prefix + "feature_extractor.conv_layers.";
  int64_t cin = 1;
  for (size_t l = 0; l < c.conv_dim.size(); ++l) {
    t[fe + std::to_string(l) + ".conv.weight"] = {c.conv_dim[l], cin, c.conv_kernel[l]};
    cin = c.conv_dim[l];
  }
  t[fe + "0.layer_norm.weight"] = {c.conv_dim[0]};
  t[fe + "0.layer_norm.bias"] = {c.conv_dim[0]};
  const std::string fp = prefix + "feature_projection.";
  t[fp + "layer_norm.weight"] = {cin};
  t[fp + "layer_norm.bias"] = {cin};
  t[fp + "projection.weight"] = {H, cin};
  t[fp + "projection.bias"] = {H};
  const std::string pc = prefix + "encoder.pos_conv_embed.conv.";
  if (parametrized_pos_conv) {
    t[pc + "parametrizations.weight.original0"] = {1, 1, c.pos_conv_kernel};
    t[pc + "parametrizations.weight.original1"] = {H, H / c.pos_conv_groups, c.pos_conv_kernel};
  } else {
    t[pc + "weight_g"] = {1, 1, c.pos_conv_kernel};
    t[pc + "weight_v"] = {H, H / c.pos_conv_groups, c.pos_conv_kernel};
  }
  t[pc + "bias"] = {H};
  t[prefix + "encoder.layer_norm.weight"] = {H};
  t[prefix + "encoder.layer_norm.bias"] = {H};
  for (int l = 0; l < c.num_layers; ++l) {
    const std::string p = prefix + "encoder.layers." + std::to_string(l) + ".";
    for (const char* n : {"q_proj", "k_proj", "v_proj", "out_proj"}) {
      t[p + "attention." + n + ".weight"] = {H, H};
      t[p + "attention." + n + ".bias"] = {H};
    }
    for (const char* n : {"layer_norm", "final_layer_norm"}) {
      t[p + n + ".weight"] = {H};
      t[p + n + ".bias"] = {H};
    }
    t[p + "feed_forward.intermediate_dense.weight"] = {c.intermediate_size, H};
    t[p + "feed_forward.intermediate_dense.bias"] = {c.intermediate_size};
    t[p + "feed_forward.output_dense.weight"] = {H, c.intermediate_size};
    t[p + "feed_forward.output_dense.bias"] = {H};
  }
  return t;
}

void Wav2Vec2Encoder::bind(const Wav2Vec2Config& c, const std::string& prefix, bool parametrized, const Lookup& get) {
  c_ = c;
  // Feature extractor.
  const std::string fe = prefix + "feature_extractor.conv_layers.";
  int cin = 1;
  conv_w_.clear();
  for (size_t l = 0; l < c.conv_dim.size(); ++l) {
    const float* w = get(fe + std::to_string(l) + ".conv.weight");
    conv_w_.emplace_back(static_cast<size_t>(c.conv_dim[l]) * cin * c.conv_kernel[l]);
    permute_conv_weight(w, c.conv_dim[l], cin, c.conv_kernel[l], conv_w_.back().data());
    cin = c.conv_dim[l];
  }
  stack_ = ConvStack{};
  stack_.gn_gamma = get(fe + "0.layer_norm.weight");
  stack_.gn_beta = get(fe + "0.layer_norm.bias");
  for (const auto& w : conv_w_) stack_.weights.push_back(w.data());
  stack_.dims = c.conv_dim;
  stack_.kernels = c.conv_kernel;
  stack_.strides = c.conv_stride;
  stack_.eps = kEps;
  fp_ln_w_ = get(prefix + "feature_projection.layer_norm.weight");
  fp_ln_b_ = get(prefix + "feature_projection.layer_norm.bias");
  fp_w_ = get(prefix + "feature_projection.projection.weight");
  fp_b_ = get(prefix + "feature_projection.projection.bias");
  const std::string pc = prefix + "encoder.pos_conv_embed.conv.";
  pos_g_ = get(pc + (parametrized ? "parametrizations.weight.original0" : "weight_g"));
  pc_name_ = pc + (parametrized ? "parametrizations.weight.original1" : "weight_v");
  pos_v_ = get(pc_name_);
  pos_b_ = get(pc + "bias");
  enc_ln_w_ = get(prefix + "encoder.layer_norm.weight");
  enc_ln_b_ = get(prefix + "encoder.layer_norm.bias");
  layers_.clear();
  for (int l = 0; l < c.num_layers; ++l) {
    const std::string p = prefix + "encoder.layers." + std::to_string(l) + ".";
    Layer e{};
    e.qw = get(p + "attention.q_proj.weight");
    e.qb = get(p + "attention.q_proj.bias");
    e.kw = get(p + "attention.k_proj.weight");
    e.kb = get(p + "attention.k_proj.bias");
    e.vw = get(p + "attention.v_proj.weight");
    e.vb = get(p + "attention.v_proj.bias");
    e.ow = get(p + "attention.out_proj.weight");
    e.ob = get(p + "attention.out_proj.bias");
    e.ln_w = get(p + "layer_norm.weight");
    e.ln_b = get(p + "layer_norm.bias");
    e.ff1_w = get(p + "feed_forward.intermediate_dense.weight");
    e.ff1_b = get(p + "feed_forward.intermediate_dense.bias");
    e.ff2_w = get(p + "feed_forward.output_dense.weight");
    e.ff2_b = get(p + "feed_forward.output_dense.bias");
    e.fln_w = get(p + "final_layer_norm.weight");
    e.fln_b = get(p + "final_layer_norm.bias");
    layers_.push_back(e);
  }
}

void Wav2Vec2Encoder::finalize(const std::string& path) {
  // Positional conv with weight norm over dim 2 folded: W[o,i,k] = g[k]·v[o,i,k] / ‖v[:,:,k]‖.
  const int H = c_.hidden_size, K = c_.pos_conv_kernel, cg = c_.hidden_size / c_.pos_conv_groups;
  const float* g = pos_g_;
  const float* v = pos_v_;
  std::vector<double> norm(static_cast<size_t>(K), 0.0);
  const size_t rows = sz(H, cg);
  for (size_t r = 0; r < rows; ++r)
    for (int k = 0; k < K; ++k) norm[static_cast<size_t>(k)] += static_cast<double>(v[r * K + k]) * v[r * K + k];
  for (int k = 0; k < K; ++k) {
    if (!(norm[static_cast<size_t>(k)] > 0))
      throw FormatError(path, "tensor '" + pc_name_ + "' is all zero at kernel position " + std::to_string(k) +
                                  " (weight norm undefined)");
    norm[static_cast<size_t>(k)] = g[k] / std::sqrt(norm[static_cast<size_t>(k)]);
  }
  pos_scale_.resize(static_cast<size_t>(K));
  for (int k = 0; k < K; ++k) pos_scale_[static_cast<size_t>(k)] = static_cast<float>(norm[static_cast<size_t>(k)]);
}

int Wav2Vec2Encoder::cnn_frames(size_t n) const noexcept {
  if (n > static_cast<size_t>(1) << 40) return 0;
  long long L = static_cast<long long>(n);
  for (size_t l = 0; l < c_.conv_kernel.size(); ++l)
    L = L < c_.conv_kernel[l] ? 0 : (L - c_.conv_kernel[l]) / c_.conv_stride[l] + 1;
  return L > (1LL << 30) ? 0 : static_cast<int>(L);
}

FloatBuffer Wav2Vec2Encoder::features(const float* audio, size_t n) const {
  const int t50 = cnn_frames(n);
  // Per-utterance normalisation: (x − mean) / sqrt(var + 1e-7), population variance.
  FloatBuffer x(n);
  double s = 0;
  for (size_t i = 0; i < n; ++i) s += audio[i];
  const double mean = s / static_cast<double>(n);
  double v = 0;
  for (size_t i = 0; i < n; ++i) v += (audio[i] - mean) * (audio[i] - mean);
  const double inv = 1.0 / std::sqrt(v / static_cast<double>(n) + 1e-7);
  for (size_t i = 0; i < n; ++i) x[i] = static_cast<float>((audio[i] - mean) * inv);
  // Feature extractor, in chunks (memory O(chunk), not O(n · conv_dim[0])).
  FloatBuffer feats(sz(t50, c_.conv_dim.back()));
  conv_feature_extractor(x.data(), static_cast<long long>(n), stack_, feats.data());
  return feats;
}

FloatBuffer Wav2Vec2Encoder::encode(FloatBuffer&& xin, int T) const {
  StageClock clock;
  FloatBuffer xi = std::move(xin);
  const int C = c_.conv_dim.back(), H = c_.hidden_size;
  // Feature projection.
  layer_norm_rows(xi.data(), T, C, fp_ln_w_, fp_ln_b_, kEps, xi.data());
  FloatBuffer h(sz(T, H));
  linear(xi.data(), T, C, fp_w_, fp_b_, H, h.data());
  xi = FloatBuffer();
  // Positional conv embedding ("same" pad: the last frame is dropped for an even kernel).
  FloatBuffer pos(sz(T, H));
  conv1d_grouped_same(h.data(), T, H, pos_v_, pos_scale_.data(), pos_b_, c_.pos_conv_kernel, c_.pos_conv_groups,
                      c_.pos_conv_kernel / 2, T, pos.data());
  gelu(pos.data(), pos.size());
  add_inplace(h.data(), pos.data(), h.size());
  pos = FloatBuffer();
  clock.lap("proj+pos conv");
  layer_norm_rows(h.data(), T, H, enc_ln_w_, enc_ln_b_, kEps, h.data());
  // Post-LN transformer layers.
  const int nh = c_.num_heads, hd = H / nh, I = c_.intermediate_size;
  const float qscale = 1.0f / std::sqrt(static_cast<float>(hd));
  FloatBuffer q(sz(T, H)), k(sz(T, H)), vv(sz(T, H)), a(sz(T, H)), o(sz(T, H)), ff(sz(T, I));
  for (const Layer& e : layers_) {
    linear(h.data(), T, H, e.qw, e.qb, H, q.data());
    for (size_t i = 0; i < q.size(); ++i) q[i] *= qscale;
    linear(h.data(), T, H, e.kw, e.kb, H, k.data());
    linear(h.data(), T, H, e.vw, e.vb, H, vv.data());
    attention(q.data(), k.data(), vv.data(), T, H, nh, a.data());
    linear(a.data(), T, H, e.ow, e.ob, H, o.data());
    add_inplace(h.data(), o.data(), h.size());
    layer_norm_rows(h.data(), T, H, e.ln_w, e.ln_b, kEps, h.data());
    linear(h.data(), T, H, e.ff1_w, e.ff1_b, I, ff.data());
    gelu(ff.data(), ff.size());
    linear(ff.data(), T, I, e.ff2_w, e.ff2_b, H, o.data());
    add_inplace(h.data(), o.data(), h.size());
    layer_norm_rows(h.data(), T, H, e.fln_w, e.fln_b, kEps, h.data());
    clock.lap("encoder layer");
    check_interrupted();
  }
  return h;
}

}  // namespace lipbench::runner
