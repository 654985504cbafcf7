#include "preprocess/flame.hpp"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cmath>
#include <string>
#include <thread>

#include "core/error.hpp"
#include "preprocess/flame_kernels.hpp"

namespace lipbench::preprocess {
namespace {

using Mat3 = std::array<double, 9>;   // row-major 3 × 3
using Affine = std::array<double, 12>;  // row-major 3 × 4: [R | t]

using flame_kernels::kJoints;

void check_block(const std::vector<float>& v, int64_t frames, int64_t width, const char* name) {
  if (v.empty()) return;
  if (static_cast<int64_t>(v.size()) != frames * width)
    throw InputError(InputName("FLAME parameters"), std::string(name) + " holds " + std::to_string(v.size()) +
                                                        " values, expected " + std::to_string(frames) + " frames x " +
                                                        std::to_string(width));
  for (size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i]))
      throw InputError(InputName("FLAME parameters"), std::string(name) + " of frame " +
                                                          std::to_string(static_cast<int64_t>(i) / width) +
                                                          " is not finite (NaN or Inf)");
}

/// smplx's batch_rodrigues: angle = ‖r + 1e-8‖ (ε added to each component), direction r / angle,
/// R = I + sin θ K + (1 − cos θ) K².
Mat3 rodrigues(const float* r) {
  const double x = r[0], y = r[1], z = r[2];
  const double ex = x + 1e-8, ey = y + 1e-8, ez = z + 1e-8;
  const double angle = std::sqrt(ex * ex + ey * ey + ez * ez);
  const double rx = x / angle, ry = y / angle, rz = z / angle;
  const double s = std::sin(angle), c1 = 1.0 - std::cos(angle);
  // K = [[0, -rz, ry], [rz, 0, -rx], [-ry, rx, 0]]; K² = r rᵀ − ‖r‖² I
  const Mat3 K = {0, -rz, ry, rz, 0, -rx, -ry, rx, 0};
  Mat3 R{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double kk = 0;
      for (int m = 0; m < 3; ++m) kk += K[static_cast<size_t>(3 * i + m)] * K[static_cast<size_t>(3 * m + j)];
      R[static_cast<size_t>(3 * i + j)] = (i == j ? 1.0 : 0.0) + s * K[static_cast<size_t>(3 * i + j)] + c1 * kk;
    }
  return R;
}

/// a · b for [R | t] transforms (the implicit last row 0 0 0 1).
Affine compose(const Affine& a, const Affine& b) {
  Affine out{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) {
      double v = 0;
      for (int m = 0; m < 3; ++m) v += a[static_cast<size_t>(4 * i + m)] * b[static_cast<size_t>(4 * m + j)];
      if (j == 3) v += a[static_cast<size_t>(4 * i + 3)];
      out[static_cast<size_t>(4 * i + j)] = v;
    }
  }
  return out;
}

/// \throw FormatError(m.source, ...) for a model with fewer than FLAME's 300 identity directions
void require_identity_space(const io::FlameModel& m) {
  if (m.shape_dirs < kFlameShapeSpace)
    throw FormatError(m.source, "has " + std::to_string(m.shape_dirs) + " shape directions, fewer than FLAME's " +
                                    std::to_string(kFlameShapeSpace) + " identity directions");
}

/// The width of the column tiles the blend runs through (12 strips of the AVX-512 kernel): a
/// tile's directions and the block's frames stay in the core's cache.
constexpr int64_t kTile = 576;

/// dst[i] (holding the template) + Σ_k coef[i][k] · shapedirs_k over the first S directions, n
/// frames in one pass through the directions, tile by tile.
void identity_sums(const io::FlameModel& m, float* const* dst, const float* const* coef, int n, int64_t S) {
  const int64_t N = m.vertices * 3;
  std::vector<float*> d(static_cast<size_t>(n));
  for (int64_t x0 = 0; x0 < N; x0 += kTile) {
    for (int i = 0; i < n; ++i) d[static_cast<size_t>(i)] = dst[i] + x0;
    flame_kernels::blend(d.data(), coef, n, m.shapedirs.data() + x0, N, S, std::min<int64_t>(kTile, N - x0));
  }
}

const float* row(const std::vector<float>& v, int64_t t, int64_t width) {
  return v.empty() ? nullptr : v.data() + t * width;
}

}  // namespace

std::vector<float> flame_identity_key(const FlameParams& p, int64_t t) {
  std::vector<float> key(static_cast<size_t>(kFlameShapeSpace), 0.0f);
  if (t >= 0 && t < p.frames && !p.shape.empty() && static_cast<int64_t>(p.shape.size()) >= (t + 1) * p.shape_count)
    std::copy_n(p.shape.data() + t * p.shape_count, std::min(p.shape_count, kFlameShapeSpace), key.data());
  return key;
}

std::vector<FlameIdentity> flame_identities(const io::FlameModel& m, const std::vector<std::vector<float>>& shapes) {
  require_identity_space(m);
  std::vector<FlameIdentity> out(shapes.size());
  std::vector<float*> dst;
  std::vector<const float*> cf;
  for (size_t i = 0; i < shapes.size(); ++i) {
    if (static_cast<int64_t>(shapes[i].size()) != kFlameShapeSpace)
      throw InputError(InputName("FLAME parameters"), "an identity needs " + std::to_string(kFlameShapeSpace) +
                                                          " shape coefficients, not " + std::to_string(shapes[i].size()));
    for (const float c : shapes[i])
      if (!std::isfinite(c)) throw InputError(InputName("FLAME parameters"), "a shape coefficient is not finite (NaN or Inf)");
    out[i].shape = shapes[i];
    out[i].mesh = m.v_template;
    dst.push_back(out[i].mesh.data());
    cf.push_back(out[i].shape.data());
  }
  if (!dst.empty()) identity_sums(m, dst.data(), cf.data(), static_cast<int>(dst.size()), kFlameShapeSpace);
  return out;
}

std::vector<float> flame_vertices(const io::FlameModel& m, const FlameParams& p, int threads, int64_t chunk,
                                  const FlameIdentity* known) {
  if (m.joints != kJoints)
    throw FormatError(m.source, "has " + std::to_string(m.joints) + " joints; the FLAME layer needs FLAME's 5 "
                                "(global, neck, jaw, left eye, right eye)");
  require_identity_space(m);
  const int64_t T = p.frames, V = m.vertices, K = m.shape_dirs, P = m.pose_dirs;
  if (T < 0) throw InputError(InputName("FLAME parameters"), "negative frame count");
  if (p.shape_count < 0 || p.shape_count > kFlameShapeSpace)
    throw InputError(InputName("FLAME parameters"), "shape has " + std::to_string(p.shape_count) +
                                                        " coefficients per frame, the model at most " +
                                                        std::to_string(kFlameShapeSpace));
  if (p.expression_count < 0 || p.expression_count > K - kFlameShapeSpace)
    throw InputError(InputName("FLAME parameters"), "expression has " + std::to_string(p.expression_count) +
                                                        " coefficients per frame, the model at most " +
                                                        std::to_string(K - kFlameShapeSpace));
  check_block(p.shape, T, p.shape_count, "shape");
  check_block(p.expression, T, p.expression_count, "expression");
  check_block(p.global_pose, T, 3, "global pose");
  check_block(p.neck_pose, T, 3, "neck pose");
  check_block(p.jaw_pose, T, 3, "jaw pose");
  check_block(p.eye_pose, T, 6, "eye pose");
  check_block(p.translation, T, 3, "translation");

  std::vector<float> out(static_cast<size_t>(T * V * 3));
  if (T == 0) return out;
  chunk = std::max<int64_t>(1, chunk);
  const int n_threads = std::max(1, threads);
  const int64_t N = V * 3;

  for (int64_t t0 = 0; t0 < T; t0 += chunk) {
    const int64_t n = std::min(chunk, T - t0);
    // Rotations and pose features per frame.
    std::vector<std::array<Mat3, kJoints>> rots(static_cast<size_t>(n));
    std::vector<float> feat(static_cast<size_t>(n * P));
    std::vector<float> coef(static_cast<size_t>(n * K), 0.0f);  // [shape 300 | expression K − 300]
    for (int64_t i = 0; i < n; ++i) {
      const int64_t t = t0 + i;
      for (int64_t k = 0; k < p.shape_count && !p.shape.empty(); ++k)
        coef[static_cast<size_t>(i * K + k)] = p.shape[static_cast<size_t>(t * p.shape_count + k)];
      for (int64_t k = 0; k < p.expression_count && !p.expression.empty(); ++k)
        coef[static_cast<size_t>(i * K + kFlameShapeSpace + k)] = p.expression[static_cast<size_t>(t * p.expression_count + k)];
      const float zero3[3] = {0, 0, 0};
      const float* g = row(p.global_pose, t, 3);
      const float* nk = row(p.neck_pose, t, 3);
      const float* jw = row(p.jaw_pose, t, 3);
      const float* ey = row(p.eye_pose, t, 6);
      const float* poses[kJoints] = {g ? g : zero3, nk ? nk : zero3, jw ? jw : zero3, ey ? ey : zero3, ey ? ey + 3 : zero3};
      for (int j = 0; j < kJoints; ++j) rots[static_cast<size_t>(i)][static_cast<size_t>(j)] = rodrigues(poses[j]);
      for (int j = 1; j < kJoints; ++j)
        for (int e = 0; e < 9; ++e)
          feat[static_cast<size_t>(i * P + (j - 1) * 9 + e)] =
              static_cast<float>(rots[static_cast<size_t>(i)][static_cast<size_t>(j)][static_cast<size_t>(e)] -
                                 (e % 4 == 0 ? 1.0 : 0.0));
    }
    // v_shaped = v_template + Σ_k coef_k · shapedirs_k and the pose offsets Σ_p feat_p · posedirs_p,
    // in float32, each element summed over k in order: a frame's result does not depend on the
    // chunk, the threads or the other frames. Blocks of kBlock frames share each direction's pass
    // through a tile of kTile elements (the tile of every frame stays in cache). A frame whose 300
    // shape coefficients are those of the frame before it (a sequence's constant identity) starts
    // from that frame's sum after the shape directions: the same additions in the same order, so
    // the same bits, done once.
    // Scratch kept between calls (eval converts one sequence after another on each thread): no
    // page faults and no zeroing of fresh memory per sequence. Every element is written before it
    // is read: `shaped` from its frame's identity, `offsets` from +0, tile by tile below.
    // (References, so that the worker threads below use the calling thread's buffers.)
    thread_local std::vector<float> shaped_kept, offsets_kept;
    std::vector<float>& shaped = shaped_kept;
    std::vector<float>& offsets = offsets_kept;
    if (shaped.size() < static_cast<size_t>(n * N)) shaped.resize(static_cast<size_t>(n * N));
    if (offsets.size() < static_cast<size_t>(n * N)) offsets.resize(static_cast<size_t>(n * N));
    auto blend = [&](int64_t begin, int64_t end) {
      constexpr int64_t kBlock = 128;
      const int64_t S = std::min<int64_t>(kFlameShapeSpace, K);
      // Identities: each distinct shape of a block summed once, into a buffer of its own, in one
      // pass through the identity directions; the last one is kept for the next block (or the
      // caller's `known` one is used) when its frames have the same shape.
      std::vector<std::vector<float>> ids;  // this block's new identities
      std::vector<float> cache_kept;        // the last block's last one
      const float* cache = nullptr;
      const float* cache_shape = nullptr;   // its S coefficients
      if (known && static_cast<int64_t>(known->shape.size()) == S && static_cast<int64_t>(known->mesh.size()) == N)
        cache = known->mesh.data(), cache_shape = known->shape.data();
      auto same_shape = [&](int64_t a, const float* b) { return std::equal(coef.begin() + a * K, coef.begin() + a * K + S, b); };
      for (int64_t b0 = begin; b0 < end; b0 += kBlock) {
        const int64_t nb = std::min<int64_t>(kBlock, end - b0);
        // base[i]: the identity frame b0 + i starts from
        std::array<const float*, kBlock> base{};
        std::vector<int64_t> leaders;  // the frames of the new identities, in order
        std::vector<size_t> id_of(static_cast<size_t>(nb));
        for (int64_t i = 0; i < nb; ++i) {
          const int64_t f = b0 + i;
          if (i > 0 && same_shape(f, coef.data() + (f - 1) * K)) id_of[static_cast<size_t>(i)] = id_of[static_cast<size_t>(i - 1)];
          else if (cache && same_shape(f, cache_shape)) id_of[static_cast<size_t>(i)] = SIZE_MAX;
          else id_of[static_cast<size_t>(i)] = leaders.size(), leaders.push_back(f);
        }
        if (ids.size() < leaders.size()) ids.resize(leaders.size());
        if (!leaders.empty()) {
          std::vector<float*> dst;
          std::vector<const float*> cf;
          for (size_t l = 0; l < leaders.size(); ++l) {
            ids[l] = m.v_template;
            dst.push_back(ids[l].data());
            cf.push_back(coef.data() + static_cast<size_t>(leaders[l] * K));
          }
          identity_sums(m, dst.data(), cf.data(), static_cast<int>(leaders.size()), S);
        }
        for (int64_t i = 0; i < nb; ++i) {
          const size_t id = id_of[static_cast<size_t>(i)];
          base[static_cast<size_t>(i)] = id == SIZE_MAX ? cache : ids[id].data();
        }
        for (int64_t x0 = 0; x0 < N; x0 += kTile) {
          const int64_t w = std::min<int64_t>(kTile, N - x0);
          std::array<float*, kBlock> dst{};
          std::array<const float*, kBlock> from{}, cf{};
          for (int64_t i = 0; i < nb; ++i) {  // the expression directions, every frame, from its identity
            dst[static_cast<size_t>(i)] = shaped.data() + static_cast<size_t>((b0 + i) * N + x0);
            from[static_cast<size_t>(i)] = base[static_cast<size_t>(i)] + x0;
            cf[static_cast<size_t>(i)] = coef.data() + static_cast<size_t>((b0 + i) * K + S);
          }
          flame_kernels::blend(dst.data(), from.data(), cf.data(), static_cast<int>(nb),
                               m.shapedirs.data() + static_cast<size_t>(S * N + x0), N, K - S, w);
          for (int64_t i = 0; i < nb; ++i) {  // the pose offsets, from +0
            dst[static_cast<size_t>(i)] = offsets.data() + static_cast<size_t>((b0 + i) * N + x0);
            from[static_cast<size_t>(i)] = nullptr;
            cf[static_cast<size_t>(i)] = feat.data() + static_cast<size_t>((b0 + i) * P);
          }
          flame_kernels::blend(dst.data(), from.data(), cf.data(), static_cast<int>(nb), m.posedirs.data() + x0, N, P, w);
        }
        if (!leaders.empty()) {
          cache_kept.swap(ids[leaders.size() - 1]);
          cache = cache_kept.data(), cache_shape = coef.data() + static_cast<size_t>(leaders.back() * K);
        }
      }
    };
    const int64_t nt = std::min<int64_t>(n_threads, n);
    auto on_threads = [&](const auto& fn) {
      if (nt <= 1) {
        fn(int64_t{0}, n);
        return;
      }
      std::vector<std::thread> pool;
      for (int64_t k = 0; k < nt; ++k) pool.emplace_back(fn, k * n / nt, (k + 1) * n / nt);
      for (auto& th : pool) th.join();
    };
    on_threads(blend);

    // J_regressor's non-zero entries per joint, in vertex order (the sums skip the zeros, as before).
    std::vector<size_t> regressor_start{0};
    std::vector<int64_t> regressor_vertex;
    std::vector<float> regressor_weight;
    for (int j = 0; j < kJoints; ++j) {
      const float* w = m.j_regressor.data() + static_cast<size_t>(j) * static_cast<size_t>(V);
      for (int64_t v = 0; v < V; ++v)
        if (w[v] != 0.0f) regressor_vertex.push_back(v), regressor_weight.push_back(w[v]);
      regressor_start.push_back(regressor_vertex.size());
    }
    std::vector<float> weights_jv(static_cast<size_t>(kJoints * V));  // the skinning weights, joint-major
    for (int64_t v = 0; v < V; ++v)
      for (int j = 0; j < kJoints; ++j)
        weights_jv[static_cast<size_t>(j * V + v)] = m.weights[static_cast<size_t>(v * kJoints + j)];
    auto frames_of = [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) {
        const int64_t t = t0 + i;
        const float* vs = shaped.data() + static_cast<size_t>(i * N);
        // Joints from the shaped mesh.
        std::array<std::array<double, 3>, kJoints> Jt{};
        for (int j = 0; j < kJoints; ++j) {
          double a = 0, b = 0, c = 0;
          for (size_t q = regressor_start[static_cast<size_t>(j)]; q < regressor_start[static_cast<size_t>(j) + 1]; ++q) {
            const int64_t v = regressor_vertex[q];
            const double wv = static_cast<double>(regressor_weight[q]);
            a += wv * vs[3 * v];
            b += wv * vs[3 * v + 1];
            c += wv * vs[3 * v + 2];
          }
          Jt[static_cast<size_t>(j)] = {a, b, c};
        }
        // The kinematic chain and the transforms relative to the rest joints.
        std::array<Affine, kJoints> G{}, A{};
        for (int j = 0; j < kJoints; ++j) {
          const Mat3& R = rots[static_cast<size_t>(i)][static_cast<size_t>(j)];
          const int par = m.parents[static_cast<size_t>(j)];
          Affine local{};
          for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) local[static_cast<size_t>(4 * r + c)] = R[static_cast<size_t>(3 * r + c)];
            local[static_cast<size_t>(4 * r + 3)] =
                Jt[static_cast<size_t>(j)][static_cast<size_t>(r)] - (par < 0 ? 0.0 : Jt[static_cast<size_t>(par)][static_cast<size_t>(r)]);
          }
          G[static_cast<size_t>(j)] = par < 0 ? local : compose(G[static_cast<size_t>(par)], local);
          A[static_cast<size_t>(j)] = G[static_cast<size_t>(j)];
          for (int r = 0; r < 3; ++r) {
            double d = 0;
            for (int c = 0; c < 3; ++c)
              d += G[static_cast<size_t>(j)][static_cast<size_t>(4 * r + c)] * Jt[static_cast<size_t>(j)][static_cast<size_t>(c)];
            A[static_cast<size_t>(j)][static_cast<size_t>(4 * r + 3)] -= d;
          }
        }
        const float* po = offsets.data() + static_cast<size_t>(i * N);
        const float* tr = row(p.translation, t, 3);
        float* dst = out.data() + static_cast<size_t>(t * V * 3);
        double flat[kJoints * 12];
        for (int j = 0; j < kJoints; ++j)
          for (int e = 0; e < 12; ++e) flat[j * 12 + e] = A[static_cast<size_t>(j)][static_cast<size_t>(e)];
        const double tz[3] = {tr ? tr[0] : 0.0f, tr ? tr[1] : 0.0f, tr ? tr[2] : 0.0f};
        flame_kernels::skin(weights_jv.data(), flat, vs, po, tz, V, dst);
      }
    };
    on_threads(frames_of);
  }
  return out;
}

}  // namespace lipbench::preprocess
