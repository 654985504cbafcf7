// Imitator's motion decoder: style addition, 4 × Linear+LeakyReLU, final_out_layer through sgemm.
#include "runner/motion_decoder.hpp"

#include <cblas.h>

#include <string>

#include "core/error.hpp"
#include "io/safetensors.hpp"
#include "runner/block_pool.hpp"
#include "runner/kernels.hpp"

namespace lipbench::runner {
namespace {

std::string shape_str(const std::vector<int64_t>& s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

void check_sizes(const MotionDecoder& m) {
  const auto fd = static_cast<size_t>(m.feature_dim);
  bool ok = m.feature_dim > 0 && m.num_classes > 0 && m.vertice_dim > 0 &&
            m.obj_vector.size() == fd * static_cast<size_t>(m.num_classes) &&
            m.final_weight.size() == static_cast<size_t>(m.vertice_dim) * fd &&
            m.final_bias.size() == static_cast<size_t>(m.vertice_dim);
  for (int l = 0; l < 4; ++l) ok = ok && m.weight[l].size() == fd * fd && m.bias[l].size() == fd;
  if (!ok) throw InputError(InputName("motion decoder"), "tensor sizes do not match feature_dim / vertice_dim");
}

}  // namespace

std::vector<float> MotionDecoder::style_for_condition(int condition) const {
  if (condition < 0 || condition >= num_classes)
    throw OptionError("condition", "condition " + std::to_string(condition) + " is outside [0, " +
                                        std::to_string(num_classes) + ")");
  std::vector<float> s(static_cast<size_t>(feature_dim));
  for (int i = 0; i < feature_dim; ++i)
    s[static_cast<size_t>(i)] = obj_vector[static_cast<size_t>(i) * static_cast<size_t>(num_classes) +
                                           static_cast<size_t>(condition)];
  return s;
}

std::vector<float> MotionDecoder::style_for_weights(const std::vector<float>& w) const {
  if (w.size() != static_cast<size_t>(num_classes))
    throw InputError(InputName("style weights"), "expected " + std::to_string(num_classes) + " values, got " +
                             std::to_string(w.size()));
  std::vector<float> s(static_cast<size_t>(feature_dim));
  for (int i = 0; i < feature_dim; ++i) {
    double acc = 0;
    for (int c = 0; c < num_classes; ++c)
      acc += double(obj_vector[static_cast<size_t>(i * num_classes + c)]) * double(w[static_cast<size_t>(c)]);
    s[static_cast<size_t>(i)] = static_cast<float>(acc);
  }
  return s;
}

void MotionDecoder::hidden(const float* features, int T, const float* style, float* H) const {
  check_sizes(*this);
  const int fd = feature_dim;
  std::vector<float> a(static_cast<size_t>(fd)), b(static_cast<size_t>(fd));
  for (int t = 0; t < T; ++t) {
    for (int i = 0; i < fd; ++i) a[static_cast<size_t>(i)] = features[static_cast<size_t>(t * fd + i)] + style[i];
    for (int l = 0; l < 4; ++l) {
      const float* W = weight[static_cast<size_t>(l)].data();
      for (int o = 0; o < fd; ++o) {
        float z = bias[static_cast<size_t>(l)][static_cast<size_t>(o)];
        for (int i = 0; i < fd; ++i) z += W[o * fd + i] * a[static_cast<size_t>(i)];
        b[static_cast<size_t>(o)] = z > 0.f ? z : z * leaky_slope;
      }
      a.swap(b);
    }
    for (int i = 0; i < fd; ++i) H[static_cast<size_t>(t * fd + i)] = a[static_cast<size_t>(i)];
  }
}

namespace {
// offsets (T × D, holding the bias) += H (T × fd) · final_weightᵀ (fd × D): one sgemm call (the
// column chunks of kernels.hpp's gemm_abt would round differently from the predictions of earlier
// versions).
void add_final_layer(const MotionDecoder& m, const float* features, int T, const float* style, float* offsets) {
  std::vector<float> H(static_cast<size_t>(T) * static_cast<size_t>(m.feature_dim));
  m.hidden(features, T, style, H.data());
  cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, T, m.vertice_dim, m.feature_dim, 1.0f, H.data(), m.feature_dim,
              m.final_weight.data(), m.feature_dim, 1.0f, offsets, m.vertice_dim);
}
}  // namespace

std::vector<float> MotionDecoder::vertices(const std::vector<float>& features, const float* style,
                                           const float* template_xyz) const {
  const int T = static_cast<int>(features.size() / static_cast<size_t>(feature_dim));
  const size_t vd = static_cast<size_t>(vertice_dim), n = static_cast<size_t>(T) * vd;
  if (T <= 0) return {};
  check_sizes(*this);
  // The output is the largest fresh block of a run (T × 15069 floats for VOCASET): advised as huge
  // pages before its first touch (which writes the bias: no zero-fill pass), it faults in 2 MiB at
  // a time instead of 4 KiB (bench/RESULTS.md, "Machine notes").
  std::vector<float> out;
  out.reserve(n);
  advise_huge_pages(out.data(), n * sizeof(float));
  for (int t = 0; t < T; ++t) out.insert(out.end(), final_bias.begin(), final_bias.end());
  add_final_layer(*this, features.data(), T, style, out.data());
  const int threads = kernel_threads();
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && n > (size_t{1} << 16))
  for (int t = 0; t < T; ++t) {
    float* row = out.data() + static_cast<size_t>(t) * vd;
    for (size_t i = 0; i < vd; ++i) row[i] += template_xyz[i];
  }
  return out;
}

void MotionDecoder::forward(const float* features, int T, const float* style, float* offsets) const {
  if (T <= 0) return;
  check_sizes(*this);
  const size_t D = static_cast<size_t>(vertice_dim);
  for (int t = 0; t < T; ++t)
    for (size_t j = 0; j < D; ++j) offsets[static_cast<size_t>(t) * D + j] = final_bias[j];
  add_final_layer(*this, features, T, style, offsets);
}

MotionDecoder read_motion_decoder(const io::SafeTensors& st, float leaky_slope) {
  auto get = [&](const std::string& name, int dims) -> const io::TensorView& {
    const io::TensorView& t = st.at(name);  // FormatError "tensor 'x' is missing"
    if (static_cast<int>(t.shape.size()) != dims)
      throw FormatError(st.path(), "tensor '" + name + "' has wrong shape: got " + shape_str(t.shape) + ", expected " +
                                       std::to_string(dims) + " dimensions");
    return t;
  };
  const io::TensorView& obj = get("obj_vector.weight", 2);
  const io::TensorView& fw = get("vertice_map_r.final_out_layer.weight", 2);
  MotionDecoder m;
  m.feature_dim = static_cast<int>(obj.shape[0]);
  m.num_classes = static_cast<int>(obj.shape[1]);
  m.vertice_dim = static_cast<int>(fw.shape[0]);
  m.leaky_slope = leaky_slope;
  const int64_t fd = obj.shape[0];
  if (fd <= 0 || fd > 65536 || obj.shape[1] <= 0 || obj.shape[1] > 65536 || fw.shape[0] <= 0 ||
      fw.shape[0] > (int64_t{1} << 28))
    throw FormatError(st.path(), "tensor 'obj_vector.weight' / final_out_layer has implausible shape");
  auto expect = [&](const std::string& name, std::vector<int64_t> shape) {
    const io::TensorView& t = get(name, static_cast<int>(shape.size()));
    if (t.shape != shape)
      throw FormatError(st.path(), "tensor '" + name + "' has wrong shape: got " + shape_str(t.shape) +
                                       ", expected " + shape_str(shape));
    return t.to_float();
  };
  m.obj_vector = obj.to_float();
  for (int l = 0; l < 4; ++l) {
    const std::string p = "vertice_map_r.decoder." + std::to_string(2 * l);
    m.weight[static_cast<size_t>(l)] = expect(p + ".weight", {fd, fd});
    m.bias[static_cast<size_t>(l)] = expect(p + ".bias", {fd});
  }
  m.final_weight = expect("vertice_map_r.final_out_layer.weight", {fw.shape[0], fd});
  m.final_bias = expect("vertice_map_r.final_out_layer.bias", {fw.shape[0]});
  return m;
}

}  // namespace lipbench::runner
