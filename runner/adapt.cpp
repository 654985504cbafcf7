// Style adaptation of the motion decoder: hand-derived gradients, Adam, the stage-1 Gram trick.
#include "runner/adapt.hpp"

#include <cblas.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <thread>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/rng.hpp"

namespace lipbench::runner {
namespace {

using Vec = std::vector<double>;

inline size_t zu(int64_t v) { return static_cast<size_t>(v); }

// Runs f(block) for block = 0..nblocks−1 on `threads` threads (static round-robin). Every block
// writes only its own outputs, so results do not depend on the thread count.
template <typename F>
void parallel_blocks(int nblocks, int threads, F&& f) {
  const int nt = std::max(1, std::min(threads, nblocks));
  if (nt == 1) {
    for (int b = 0; b < nblocks; ++b) f(b);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(zu(nt - 1));
  for (int k = 1; k < nt; ++k)
    pool.emplace_back([&, k] {
      for (int b = k; b < nblocks; b += nt) f(b);
    });
  for (int b = 0; b < nblocks; b += nt) f(b);
  for (auto& th : pool) th.join();
}

constexpr int kBlocks = 16;  // fixed column partition of the basis stage (independent of threads)

// Loss weights of one sequence: c_mse = λ/(T·D), c_vel = λ/((T−1)·D), c_lip = λ/(T·3·L).
struct Coef {
  double mse = 0, vel = 0, lip = 0;
  double n_mse = 1, n_vel = 1, n_lip = 1;  // element counts of the means
};

Coef coefficients(const AdaptSettings& s, int T, int D, size_t nlip) {
  Coef c;
  c.n_mse = double(T) * D;
  c.n_vel = double(T - 1) * D;
  c.n_lip = double(T) * 3.0 * double(nlip);
  c.mse = s.lambda_mse / c.n_mse;
  c.vel = s.lambda_vel / c.n_vel;
  c.lip = nlip > 0 ? s.lambda_lip / c.n_lip : 0.0;
  return c;
}

// The hidden part in double: z_l pre-activations of the 4 layers and H = leaky(z_3).
struct Hidden {
  int T = 0, fd = 0;
  std::array<Vec, 4> z;
  Vec H;
};

void hidden_forward(const MotionDecoder& m, const float* X, int T, const double* style, Hidden& h) {
  const int fd = m.feature_dim;
  h.T = T;
  h.fd = fd;
  Vec a(zu(T) * zu(fd));
  for (int t = 0; t < T; ++t)
    for (int i = 0; i < fd; ++i) a[zu(t * fd + i)] = double(X[zu(t * fd + i)]) + style[i];
  const double slope = m.leaky_slope;
  for (int l = 0; l < 4; ++l) {
    Vec& z = h.z[zu(l)];
    z.assign(zu(T) * zu(fd), 0.0);
    const float* W = m.weight[zu(l)].data();
    const float* b = m.bias[zu(l)].data();
    for (int t = 0; t < T; ++t) {
      const double* at = &a[zu(t * fd)];
      for (int o = 0; o < fd; ++o) {
        double acc = b[o];
        const float* w = W + o * fd;
        for (int i = 0; i < fd; ++i) acc += double(w[i]) * at[i];
        z[zu(t * fd + o)] = acc;
      }
    }
    for (size_t k = 0; k < a.size(); ++k) a[k] = z[k] > 0 ? z[k] : z[k] * slope;
  }
  h.H = std::move(a);
}

// dH (T × fd, overwritten) → d loss / d style (fd).
void hidden_backward(const MotionDecoder& m, const Hidden& h, Vec& dH, double* dstyle) {
  const int T = h.T, fd = h.fd;
  const double slope = m.leaky_slope;
  Vec da(zu(T) * zu(fd));
  for (int l = 3; l >= 0; --l) {
    const Vec& z = h.z[zu(l)];
    for (size_t k = 0; k < dH.size(); ++k) dH[k] *= z[k] > 0 ? 1.0 : slope;  // dz_l
    const float* W = m.weight[zu(l)].data();
    std::fill(da.begin(), da.end(), 0.0);
    for (int t = 0; t < T; ++t) {
      const double* dz = &dH[zu(t * fd)];
      double* out = &da[zu(t * fd)];
      for (int o = 0; o < fd; ++o) {
        const double g = dz[o];
        const float* w = W + o * fd;
        for (int i = 0; i < fd; ++i) out[i] += g * double(w[i]);
      }
    }
    dH.swap(da);
  }
  for (int i = 0; i < fd; ++i) {
    double acc = 0;
    for (int t = 0; t < T; ++t) acc += dH[zu(t * fd + i)];
    dstyle[i] = acc;
  }
}

// Per-column multiplicity of the lip coordinates (0 off the lips; duplicates count as PyTorch's
// indexing counts them).
std::vector<double> lip_column_weights(const std::vector<int32_t>& lip, int D) {
  std::vector<double> w;
  if (lip.empty()) return w;
  w.assign(zu(D), 0.0);
  for (int32_t v : lip)
    for (int k = 0; k < 3; ++k) w[zu(int64_t(v) * 3 + k)] += 1.0;
  return w;
}

void check_sequences(const MotionDecoder& m, const std::vector<AdaptSequence>& refs) {
  const int fd = m.feature_dim, D = m.vertice_dim;
  for (const AdaptSequence& r : refs) {
    const std::string name = r.id.empty() ? std::string("reference sequence") : r.id;
    if (r.frames < 2)
      throw InputError(name, "needs at least 2 aligned frames for the velocity loss, has " + std::to_string(r.frames));
    if (r.features.size() != zu(r.frames) * zu(fd))
      throw InputError(name, "features hold " + std::to_string(r.features.size()) + " values, expected " +
                                 std::to_string(r.frames) + " × " + std::to_string(fd));
    if (r.offsets.size() != zu(r.frames) * zu(D))
      throw InputError(name, "ground-truth offsets hold " + std::to_string(r.offsets.size()) + " values, expected " +
                                 std::to_string(r.frames) + " × " + std::to_string(D));
    for (float v : r.features)
      if (!std::isfinite(v)) throw InputError(name, "NaN/Inf in the viseme features");
    for (float v : r.offsets)
      if (!std::isfinite(v)) throw InputError(name, "NaN/Inf in the ground-truth offsets");
  }
}

void check_inputs(const MotionDecoder& m, const std::vector<AdaptSequence>& refs, const std::vector<int32_t>& lip,
                  const AdaptSettings& s) {
  s.validate();
  const int fd = m.feature_dim, D = m.vertice_dim;
  if (fd <= 0 || D <= 0 || m.final_weight.size() != zu(D) * zu(fd) || m.final_bias.size() != zu(D))
    throw InputError(InputName("motion decoder"), "final_out_layer does not match feature_dim / vertice_dim");
  for (int l = 0; l < 4; ++l)
    if (m.weight[zu(l)].size() != zu(fd) * zu(fd) || m.bias[zu(l)].size() != zu(fd))
      throw InputError(InputName("motion decoder"), "decoder layer " + std::to_string(l) + " does not match feature_dim");
  if (refs.empty()) throw InputError(InputName("reference sequences"), "none given (adaptation needs at least one)");
  check_sequences(m, refs);
  if (D % 3 != 0) throw InputError(InputName("motion decoder"), "vertice_dim " + std::to_string(D) + " is not a multiple of 3");
  for (int32_t v : lip)
    if (v < 0 || int64_t(v) * 3 >= D)
      throw InputError("lips", "lip vertex " + std::to_string(v) + " is outside [0, " + std::to_string(D / 3) + ")");
  if (s.lambda_lip > 0 && lip.empty()) throw OptionError("lambda_lip", "> 0 needs the lip vertices (a lips region)");
}

// ---- Stage "style": precomputation in double ----

struct StylePre {
  int T = 0;
  Vec G;       // fd × fd, WᵀW
  Vec c;       // fd, Wᵀb
  Vec A;       // T × fd, rows Wᵀy_t
  double C0 = 0;  // Σ_t ‖b − y_t‖²
  double C1 = 0;  // Σ_t ‖y_{t+1} − y_t‖²
  Vec GL, cL, AL;  // the same on the lip coordinates (weighted by multiplicity)
  double C0L = 0;
};

// Wd: D × fd final weight in double; wcol: optional per-row weights (lip multiplicities).
void gram_terms(const Vec& Wd, const std::vector<float>& bias, const float* Y, int T, int D, int fd,
                const double* wrow, Vec& G, Vec& c, Vec& A, double& C0) {
  Vec Yd(zu(T) * zu(D));
  Vec Ws;  // weighted W when rows carry weights
  const double* W = Wd.data();
  if (wrow) {
    Ws = Wd;
    for (int j = 0; j < D; ++j)
      for (int i = 0; i < fd; ++i) Ws[zu(j * fd + i)] *= wrow[j];
  }
  for (size_t k = 0; k < Yd.size(); ++k) Yd[k] = Y[k];
  G.assign(zu(fd) * zu(fd), 0.0);
  // G = Wᵀ diag(w) W
  cblas_dgemm(CblasRowMajor, CblasTrans, CblasNoTrans, fd, fd, D, 1.0, wrow ? Ws.data() : W, fd, W, fd, 0.0, G.data(),
              fd);
  A.assign(zu(T) * zu(fd), 0.0);
  // A = Y diag(w) W  (T × fd)
  cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, T, fd, D, 1.0, Yd.data(), D, wrow ? Ws.data() : W, fd, 0.0,
              A.data(), fd);
  c.assign(zu(fd), 0.0);
  for (int j = 0; j < D; ++j) {
    const double bj = bias[zu(j)] * (wrow ? wrow[j] : 1.0);
    if (bj == 0) continue;
    for (int i = 0; i < fd; ++i) c[zu(i)] += bj * W[zu(j * fd + i)];
  }
  C0 = 0;
  for (int t = 0; t < T; ++t)
    for (int j = 0; j < D; ++j) {
      const double r = double(bias[zu(j)]) - Yd[zu(t) * zu(D) + zu(j)];
      C0 += (wrow ? wrow[j] : 1.0) * r * r;
    }
}

StylePre style_precompute(const MotionDecoder& m, const Vec& Wd, const AdaptSequence& seq, const std::vector<double>& lipw) {
  const int T = seq.frames, D = m.vertice_dim, fd = m.feature_dim;
  StylePre p;
  p.T = T;
  gram_terms(Wd, m.final_bias, seq.offsets.data(), T, D, fd, nullptr, p.G, p.c, p.A, p.C0);
  p.C1 = 0;
  for (int t = 0; t + 1 < T; ++t)
    for (int j = 0; j < D; ++j) {
      const double d = double(seq.offsets[zu(t + 1) * zu(D) + zu(j)]) - double(seq.offsets[zu(t) * zu(D) + zu(j)]);
      p.C1 += d * d;
    }
  if (!lipw.empty()) gram_terms(Wd, m.final_bias, seq.offsets.data(), T, D, fd, lipw.data(), p.GL, p.cL, p.AL, p.C0L);
  return p;
}

AdaptLoss style_loss_fast(const MotionDecoder& m, const StylePre& p, const AdaptSequence& seq, const double* style,
                          const AdaptSettings& s, size_t nlip, double* grad_style) {
  const int T = seq.frames, fd = m.feature_dim;
  const Coef c = coefficients(s, T, m.vertice_dim, nlip);
  Hidden h;
  hidden_forward(m, seq.features.data(), T, style, h);
  const Vec& H = h.H;
  Vec g(zu(T) * zu(fd), 0.0);  // G h_t
  for (int t = 0; t < T; ++t)
    for (int o = 0; o < fd; ++o) {
      double acc = 0;
      for (int i = 0; i < fd; ++i) acc += p.G[zu(o * fd + i)] * H[zu(t * fd + i)];
      g[zu(t * fd + o)] = acc;
    }
  Vec dH(zu(T) * zu(fd), 0.0);
  double mse = p.C0, vel = p.C1, lip = p.C0L;
  for (int t = 0; t < T; ++t)
    for (int i = 0; i < fd; ++i) {
      const size_t k = zu(t * fd + i);
      const double lin = p.c[zu(i)] - p.A[k];
      mse += H[k] * (g[k] + 2.0 * lin);
      dH[k] += 2.0 * c.mse * (g[k] + lin);
    }
  for (int t = 0; t + 1 < T; ++t)
    for (int i = 0; i < fd; ++i) {
      const size_t k0 = zu(t * fd + i), k1 = zu((t + 1) * fd + i);
      const double d = H[k1] - H[k0];
      const double u = g[k1] - g[k0];  // G d_t
      const double dA = p.A[k1] - p.A[k0];
      vel += d * (u - 2.0 * dA);
      const double q = 2.0 * c.vel * (u - dA);
      dH[k1] += q;
      dH[k0] -= q;
    }
  if (nlip > 0 && c.lip > 0) {
    for (int t = 0; t < T; ++t) {
      const double* ht = &H[zu(t * fd)];
      for (int o = 0; o < fd; ++o) {
        double gl = 0;
        for (int i = 0; i < fd; ++i) gl += p.GL[zu(o * fd + i)] * ht[i];
        const size_t k = zu(t * fd + o);
        const double lin = p.cL[zu(o)] - p.AL[k];
        lip += ht[o] * (gl + 2.0 * lin);
        dH[k] += 2.0 * c.lip * (gl + lin);
      }
    }
  } else {
    lip = 0;
  }
  AdaptLoss L;
  L.mse = mse / c.n_mse;
  L.vel = vel / c.n_vel;
  L.lip = nlip > 0 && c.lip > 0 ? lip / c.n_lip : 0.0;
  L.total = s.lambda_mse * L.mse + s.lambda_vel * L.vel + (nlip > 0 ? s.lambda_lip * L.lip : 0.0);
  if (grad_style) hidden_backward(m, h, dH, grad_style);
  return L;
}

// ---- Stage "basis": the final layer through sgemm ----
//
// The D output columns are split into kBlocks fixed blocks (multiples of 16 columns). Everything
// of a step except the style backward is local to a block — P = b + H·Wᵀ, R = P − Y, the loss
// partials, E = dL/dP (the velocity term couples frames, not columns), db, dW = Eᵀ·H and the
// block's share E·W of dH — so a block is one task, run by one thread with single-threaded
// OpenBLAS. OpenBLAS's own threading is not bit-identical across thread counts (its partition
// changes which tiles take the edge kernels); this partition does not depend on the count.

struct BasisWork {
  std::vector<float> Hf, P, E, dW;
  std::vector<float> dHpart;  // kBlocks × T × fd
  Vec gb;
  Vec part;  // per block: mse, vel, lip
};

inline int block_begin(int D, int blk) {
  const int64_t j = (int64_t(D) * blk / kBlocks) / 16 * 16;
  return blk == 0 ? 0 : static_cast<int>(std::min<int64_t>(j, D));
}
inline int block_end(int D, int blk) { return blk + 1 == kBlocks ? D : block_begin(D, blk + 1); }

AdaptLoss basis_loss(const MotionDecoder& m, const AdaptSequence& seq, const double* style, const AdaptSettings& s,
                     const std::vector<double>& lipw, size_t nlip, int threads, BasisWork& w, double* grad_style,
                     bool want_grad) {
  const int T = seq.frames, fd = m.feature_dim, D = m.vertice_dim;
  const Coef c = coefficients(s, T, D, nlip);
  Hidden h;
  hidden_forward(m, seq.features.data(), T, style, h);
  w.Hf.resize(zu(T) * zu(fd));
  for (size_t k = 0; k < w.Hf.size(); ++k) w.Hf[k] = static_cast<float>(h.H[k]);
  const size_t TD = zu(T) * zu(D);
  w.P.resize(TD);
  w.E.resize(TD);
  w.gb.assign(zu(D), 0.0);
  w.part.assign(zu(kBlocks) * 3, 0.0);
  if (want_grad) {
    w.dW.resize(zu(D) * zu(fd));
    w.dHpart.assign(zu(kBlocks) * zu(T) * zu(fd), 0.0f);
  }
  const float* Y = seq.offsets.data();
  const float* W = m.final_weight.data();
  const bool use_lip = nlip > 0 && c.lip > 0;
  parallel_blocks(kBlocks, threads, [&](int blk) {
    const int j0 = block_begin(D, blk), j1 = block_end(D, blk), nj = j1 - j0;
    if (nj <= 0) return;
    float* P = w.P.data();
    for (int t = 0; t < T; ++t) std::copy(m.final_bias.begin() + j0, m.final_bias.begin() + j1, P + zu(t) * zu(D) + zu(j0));
    // P[:, j0:j1] (T × nj) += H (T × fd) · W[j0:j1, :]ᵀ
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, T, nj, fd, 1.0f, w.Hf.data(), fd, W + zu(j0) * zu(fd), fd,
                1.0f, P + j0, D);
    double mse = 0, vel = 0, lip = 0;
    for (int t = 0; t < T; ++t) {  // P ← R = P − Y, in place
      float* Rt = P + zu(t) * zu(D);
      const float* Yt = Y + zu(t) * zu(D);
      for (int j = j0; j < j1; ++j) {
        const double r = double(Rt[j]) - double(Yt[j]);
        Rt[j] = static_cast<float>(r);
        mse += r * r;
        if (use_lip) lip += lipw[zu(j)] * r * r;
        if (t > 0) {
          const double d = r - double(Rt[j - D]);
          vel += d * d;
        }
      }
    }
    w.part[zu(blk * 3)] = mse;
    w.part[zu(blk * 3 + 1)] = vel;
    w.part[zu(blk * 3 + 2)] = lip;
    if (!want_grad) return;
    for (int t = 0; t < T; ++t) {  // E = d loss / d P
      const float* Rt = P + zu(t) * zu(D);
      float* Et = w.E.data() + zu(t) * zu(D);
      for (int j = j0; j < j1; ++j) {
        const double r = Rt[j];
        double e = 2.0 * c.mse * r;
        if (t > 0) e += 2.0 * c.vel * (r - double(Rt[j - D]));
        if (t + 1 < T) e -= 2.0 * c.vel * (double(Rt[j + D]) - r);
        if (use_lip) e += 2.0 * c.lip * lipw[zu(j)] * r;
        Et[j] = static_cast<float>(e);
        w.gb[zu(j)] += e;
      }
    }
    // dW[j0:j1, :] (nj × fd) = E[:, j0:j1]ᵀ · H
    cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, nj, fd, T, 1.0f, w.E.data() + j0, D, w.Hf.data(), fd, 0.0f,
                w.dW.data() + zu(j0) * zu(fd), fd);
    // this block's share of dH (T × fd) = E[:, j0:j1] · W[j0:j1, :]
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, T, fd, nj, 1.0f, w.E.data() + j0, D, W + zu(j0) * zu(fd),
                fd, 0.0f, w.dHpart.data() + zu(blk) * zu(T) * zu(fd), fd);
  });
  double mse = 0, vel = 0, lip = 0;
  for (int b = 0; b < kBlocks; ++b) {
    mse += w.part[zu(b * 3)];
    vel += w.part[zu(b * 3 + 1)];
    lip += w.part[zu(b * 3 + 2)];
  }
  AdaptLoss L;
  L.mse = mse / c.n_mse;
  L.vel = vel / c.n_vel;
  L.lip = use_lip ? lip / c.n_lip : 0.0;
  L.total = s.lambda_mse * L.mse + s.lambda_vel * L.vel + (use_lip ? s.lambda_lip * L.lip : 0.0);
  if (!want_grad) return L;
  Vec dH(zu(T) * zu(fd), 0.0);
  for (int b = 0; b < kBlocks; ++b) {  // fixed order
    const float* part = w.dHpart.data() + zu(b) * zu(T) * zu(fd);
    for (size_t k = 0; k < dH.size(); ++k) dH[k] += double(part[k]);
  }
  hidden_backward(m, h, dH, grad_style);
  return L;
}

// OpenBLAS single-threaded for the duration of a scope (the engine threads itself).
struct BlasSingleThread {
  int saved = openblas_get_num_threads();
  BlasSingleThread() { openblas_set_num_threads(1); }
  ~BlasSingleThread() { openblas_set_num_threads(saved); }
};

// ---- Adam (PyTorch's single-tensor update; state in double) ----

struct Adam {
  Vec m, v;
  int64_t step = 0;
  void reset(size_t n) {
    m.assign(n, 0.0);
    v.assign(n, 0.0);
    step = 0;
  }
};

struct AdamCoef {
  double b1, b2, step_size, bc2_sqrt, eps;
};

AdamCoef adam_begin(Adam& a, const AdaptSettings& s, double lr) {
  ++a.step;
  const double bc1 = 1.0 - std::pow(s.beta1, double(a.step));
  const double bc2 = 1.0 - std::pow(s.beta2, double(a.step));
  return {s.beta1, s.beta2, lr / bc1, std::sqrt(bc2), s.eps};
}

template <typename G>
void adam_range(Adam& a, const AdamCoef& k, float* p, const G* g, size_t begin, size_t end) {
  for (size_t i = begin; i < end; ++i) {
    const double gi = double(g[i]);
    a.m[i] = k.b1 * a.m[i] + (1.0 - k.b1) * gi;
    a.v[i] = k.b2 * a.v[i] + (1.0 - k.b2) * gi * gi;
    const double denom = std::sqrt(a.v[i]) / k.bc2_sqrt + k.eps;
    p[i] = static_cast<float>(double(p[i]) - k.step_size * a.m[i] / denom);
  }
}


}  // namespace

void AdaptSettings::validate() const {
  if (stages.empty()) throw OptionError("stages", "no stages given (valid: style, basis)");
  std::set<std::string> seen;
  std::string list;
  for (const std::string& st : stages) {
    if (st != "style" && st != "basis") throw OptionError("stages", "unknown stage '" + st + "' (valid: style, basis)");
    if (!seen.insert(st).second) throw OptionError("stages", "stage '" + st + "' given twice");
    list += (list.empty() ? "" : ",") + st;
  }
  if (epochs.size() != stages.size())
    throw OptionError("epochs", std::to_string(epochs.size()) + " epoch counts for " + std::to_string(stages.size()) +
                                     " stages (" + list + "): give one per stage");
  for (int e : epochs)
    if (e < 0 || e > 10'000'000) throw OptionError("epochs", "epoch count " + std::to_string(e) + " is outside [0, 1e7]");
  if (!(lr > 0) || !std::isfinite(lr)) throw OptionError("lr", "learning rate must be > 0, got " + std::to_string(lr));
  if (!(basis_lr >= 0) || !std::isfinite(basis_lr))
    throw OptionError("basis_lr", "learning rate must be > 0 (or 0 for " + option_ref("lr") + "), got " + std::to_string(basis_lr));
  if (!(beta1 >= 0 && beta1 < 1) || !(beta2 >= 0 && beta2 < 1))
    throw InputError("adam", "betas must be in [0, 1)");
  if (!(eps > 0) || !std::isfinite(eps)) throw InputError("adam", "eps must be > 0");
  const std::pair<const char*, double> lambdas[] = {
      {"lambda_mse", lambda_mse}, {"lambda_vel", lambda_vel}, {"lambda_lip", lambda_lip}};
  for (const auto& [name, v] : lambdas)
    if (!(v >= 0) || !std::isfinite(v)) throw OptionError(name, "loss weight must be finite and ≥ 0, got " + std::to_string(v));
  if (lambda_mse == 0 && lambda_vel == 0 && lambda_lip == 0)
    throw OptionError("lambda_mse", "all loss weights are 0: nothing to optimise");
  if (order != "given" && order != "shuffle")
    throw OptionError("order", "unknown order '" + order + "' (valid: given, shuffle)");
  if (select != "last" && select != "best-val")
    throw OptionError("select", "unknown selection '" + select + "' (valid: best-val, last)");
  if (val_every < 1 || val_every > 10'000'000)
    throw OptionError("val_every", "must be ≥ 1, got " + std::to_string(val_every));
  if (patience < 0 || patience > 10'000'000)
    throw OptionError("patience", "must be ≥ 0 (0 = no early stopping), got " + std::to_string(patience));
  if (threads < 1 || threads > 1024) throw OptionError("threads", "must be in [1, 1024], got " + std::to_string(threads));
}

std::vector<std::vector<int>> epoch_orders(const AdaptSettings& s, int n) {
  std::vector<std::vector<int>> out;
  uint64_t state = s.seed;
  for (size_t st = 0; st < s.stages.size(); ++st)
    for (int e = 0; e < s.epochs[st]; ++e) {
      std::vector<int> p(zu(n));
      for (int i = 0; i < n; ++i) p[zu(i)] = i;
      if (s.order == "shuffle")
        for (int i = n - 1; i >= 1; --i) {
          const auto j = static_cast<int>(splitmix64(state) % static_cast<uint64_t>(i + 1));
          std::swap(p[zu(i)], p[zu(j)]);
        }
      out.push_back(std::move(p));
    }
  return out;
}

SelectionTracker::SelectionTracker(bool official, int patience, double start_loss, double min_delta)
    : official_(official),
      patience_(patience),
      min_delta_(min_delta),
      best_(official ? std::numeric_limits<double>::infinity() : start_loss),
      es_best_(best_),
      kept_epoch_(official ? -1 : 0) {}

SelectionTracker::Verdict SelectionTracker::observe(int epoch, double loss) {
  Verdict v;
  if (!official_) {
    // lipbench: one best for both; strictly lower (torch.lt), a NaN best is always beaten.
    if (loss < best_ || std::isnan(best_)) {
      best_ = loss;
      wait_ = 0;
      kept_epoch_ = epoch;
      v.kept = true;
    } else {
      ++wait_;
      v.stop = patience_ > 0 && wait_ >= patience_;
    }
    return v;
  }
  // ModelCheckpoint(save_top_k 1, mode min): the first validation always, then strictly lower;
  // a NaN is scored +inf.
  const double score = std::isnan(loss) ? std::numeric_limits<double>::infinity() : loss;
  if (kept_epoch_ < 0 || score < best_) {
    best_ = score;
    kept_epoch_ = epoch;
    v.kept = true;
  }
  // EarlyStopping(mode min): improvement when loss < best − min_delta, its own best from +inf.
  if (loss < es_best_ - min_delta_) {
    es_best_ = loss;
    wait_ = 0;
  } else {
    ++wait_;
    v.stop = patience_ > 0 && wait_ >= patience_;
  }
  return v;
}

AdaptLoss adapt_loss_reference(const MotionDecoder& m, const double* style, const double* weight, const double* bias,
                               const AdaptSequence& seq, const std::vector<int32_t>& lip_vertices,
                               const AdaptSettings& s, AdaptGradient* grad) {
  const int T = seq.frames, fd = m.feature_dim, D = m.vertice_dim;
  const bool use_lip = s.lambda_lip > 0 && !lip_vertices.empty();
  const Coef c = coefficients(s, T, D, use_lip ? lip_vertices.size() : 0);
  const std::vector<double> lipw = use_lip ? lip_column_weights(lip_vertices, D) : std::vector<double>{};
  Hidden h;
  hidden_forward(m, seq.features.data(), T, style, h);
  auto W = [&](int j, int i) { return weight ? weight[zu(j * fd + i)] : double(m.final_weight[zu(j * fd + i)]); };
  auto B = [&](int j) { return bias ? bias[zu(j)] : double(m.final_bias[zu(j)]); };
  Vec R(zu(T) * zu(D));
  for (int t = 0; t < T; ++t)
    for (int j = 0; j < D; ++j) {
      double p = B(j);
      for (int i = 0; i < fd; ++i) p += W(j, i) * h.H[zu(t * fd + i)];
      R[zu(t) * zu(D) + zu(j)] = p - double(seq.offsets[zu(t) * zu(D) + zu(j)]);
    }
  double mse = 0, vel = 0, lip = 0;
  Vec E(R.size(), 0.0);
  for (int t = 0; t < T; ++t)
    for (int j = 0; j < D; ++j) {
      const size_t k = zu(t) * zu(D) + zu(j);
      mse += R[k] * R[k];
      E[k] += 2.0 * c.mse * R[k];
      if (!lipw.empty()) {
        lip += lipw[zu(j)] * R[k] * R[k];
        E[k] += 2.0 * c.lip * lipw[zu(j)] * R[k];
      }
      if (t + 1 < T) {
        const double q = R[k + zu(D)] - R[k];
        vel += q * q;
        E[k + zu(D)] += 2.0 * c.vel * q;
        E[k] -= 2.0 * c.vel * q;
      }
    }
  AdaptLoss L;
  L.mse = mse / c.n_mse;
  L.vel = vel / c.n_vel;
  L.lip = lipw.empty() ? 0.0 : lip / c.n_lip;
  L.total = s.lambda_mse * L.mse + s.lambda_vel * L.vel + (lipw.empty() ? 0.0 : s.lambda_lip * L.lip);
  if (grad) {
    grad->weight.assign(zu(D) * zu(fd), 0.0);
    grad->bias.assign(zu(D), 0.0);
    grad->style.assign(zu(fd), 0.0);
    Vec dH(zu(T) * zu(fd), 0.0);
    for (int t = 0; t < T; ++t)
      for (int j = 0; j < D; ++j) {
        const double e = E[zu(t) * zu(D) + zu(j)];
        grad->bias[zu(j)] += e;
        for (int i = 0; i < fd; ++i) {
          grad->weight[zu(j * fd + i)] += e * h.H[zu(t * fd + i)];
          dH[zu(t * fd + i)] += e * W(j, i);
        }
      }
    hidden_backward(m, h, dH, grad->style.data());
  }
  return L;
}

AdaptLoss adapt_loss_style_fast(const MotionDecoder& m, const double* style, const AdaptSequence& seq,
                                const std::vector<int32_t>& lip_vertices, const AdaptSettings& s,
                                std::vector<double>* grad_style) {
  const Vec Wd(m.final_weight.begin(), m.final_weight.end());
  const std::vector<double> lipw = lip_column_weights(lip_vertices, m.vertice_dim);
  const StylePre p = style_precompute(m, Wd, seq, s.lambda_lip > 0 ? lipw : std::vector<double>{});
  if (grad_style) grad_style->assign(zu(m.feature_dim), 0.0);
  return style_loss_fast(m, p, seq, style, s, s.lambda_lip > 0 ? lip_vertices.size() : 0,
                         grad_style ? grad_style->data() : nullptr);
}

AdaptLoss adapt_loss_basis(const MotionDecoder& m, const double* style, const AdaptSequence& seq,
                           const std::vector<int32_t>& lip_vertices, const AdaptSettings& s, AdaptGradient* grad) {
  const BlasSingleThread blas_single;
  BasisWork w;
  const bool use_lip = s.lambda_lip > 0 && !lip_vertices.empty();
  const std::vector<double> lipw = use_lip ? lip_column_weights(lip_vertices, m.vertice_dim) : std::vector<double>{};
  Vec gs(zu(m.feature_dim), 0.0);
  const AdaptLoss L =
      basis_loss(m, seq, style, s, lipw, use_lip ? lip_vertices.size() : 0, s.threads, w, gs.data(), grad != nullptr);
  if (grad) {
    grad->style = gs;
    grad->weight.assign(w.dW.begin(), w.dW.end());
    grad->bias = w.gb;
  }
  return L;
}

AdaptResult adapt(const MotionDecoder& start, const std::vector<float>& style0, const std::vector<AdaptSequence>& refs_in,
                  const std::vector<int32_t>& lip_vertices, const AdaptSettings& s, const AdaptCallback& callback,
                  const std::vector<AdaptSequence>& val_in, const StageHook& before_stage,
                  const FirstVisitFeatures& first_visit) {
  check_inputs(start, refs_in, lip_vertices, s);
  check_sequences(start, val_in);
  if (s.select == "best-val" && val_in.empty())
    throw OptionError("val_sentences", "selection 'best-val' needs validation sequences (or pass " + option_ref("select") + " last)");
  const int fd = start.feature_dim, D = start.vertice_dim;
  if (style0.size() != zu(fd))
    throw InputError(InputName("start style"), "has " + std::to_string(style0.size()) + " values, expected " + std::to_string(fd));
  const BlasSingleThread blas_single;
  std::vector<AdaptSequence> refs = refs_in, val = val_in;  // the hook may replace their features
  MotionDecoder m = start;  // final_weight / final_bias are updated in place
  std::vector<float> style = style0;
  const bool use_lip = s.lambda_lip > 0;
  const std::vector<double> lipw = use_lip ? lip_column_weights(lip_vertices, D) : std::vector<double>{};
  const size_t nlip = use_lip ? lip_vertices.size() : 0;
  const int n = static_cast<int>(refs.size());
  const std::vector<std::vector<int>> orders = epoch_orders(s, n);
  size_t order_base = 0;  // epochs planned by the earlier stages: early stopping does not shift the orders
  const double nan = std::numeric_limits<double>::quiet_NaN();
  AdaptResult res;
  BasisWork work;
  Vec gs(zu(fd));
  Vec sd(zu(fd));
  for (size_t st = 0; st < s.stages.size(); ++st) {
    const std::string& name = s.stages[st];
    const int epochs = s.epochs[st];
    if (st > 0 && before_stage) {
      before_stage(st, res.stages.back().state, refs, val);
      for (size_t k = 0; k < refs.size(); ++k)
        if (refs[k].frames != refs_in[k].frames) throw InputError(refs[k].id, "stage hook changed the frame count");
      for (size_t k = 0; k < val.size(); ++k)
        if (val[k].frames != val_in[k].frames) throw InputError(val[k].id, "stage hook changed the frame count");
      check_sequences(m, refs);
      check_sequences(m, val);
    }
    AdaptStage stage;
    stage.name = name;
    Adam a_style, a_w, a_b;  // fresh state per stage
    a_style.reset(zu(fd));
    std::vector<StylePre> pre, pre_val;
    if (name == "style") {
      const Vec Wd(m.final_weight.begin(), m.final_weight.end());
      for (const AdaptSequence& r : refs) {
        check_interrupted();
        pre.push_back(style_precompute(m, Wd, r, lipw));
      }
      for (const AdaptSequence& r : val) {
        check_interrupted();
        pre_val.push_back(style_precompute(m, Wd, r, lipw));
      }
    } else {
      a_w.reset(zu(D) * zu(fd));
      a_b.reset(zu(D));
    }
    // First-visit features (the official cache): a stage starts with none cached.
    std::vector<char> ref_cached(refs.size(), first_visit ? 0 : 1), val_cached(val.size(), first_visit ? 0 : 1);
    auto fetch = [&](bool validation, size_t k, AdaptSequence& q) {
      check_interrupted();
      std::vector<float> f = first_visit(st, validation, k, style);
      if (f.size() != q.features.size())
        throw InputError(q.id, "first-visit features hold " + std::to_string(f.size()) + " values, expected " +
                                   std::to_string(q.frames) + " × " + std::to_string(fd));
      for (float x : f)
        if (!std::isfinite(x)) throw InputError(q.id, "NaN/Inf in the viseme features");
      q.features = std::move(f);
    };
    // Lightning's sanity check visits the first validation batches before training.
    for (size_t k = 0; k < val.size() && k < kSanityBatches && first_visit; ++k) {
      fetch(true, k, val[k]);
      val_cached[k] = 1;
    }
    // The validation loss: the same per-sequence loss, mean over the validation sequences. A
    // sequence not yet visited gets its features now (`cache`: and keeps them; the start's
    // validation is lipbench's, for the log only, so it does not fill the cache).
    auto validate = [&](bool cache) {
      if (val.empty()) return nan;
      for (int i = 0; i < fd; ++i) sd[zu(i)] = style[zu(i)];
      double sum = 0;
      for (size_t k = 0; k < val.size(); ++k) {
        check_interrupted();
        const AdaptSequence* q = &val[k];
        AdaptSequence temp;
        if (!val_cached[k]) {
          if (cache) {
            fetch(true, k, val[k]);
            val_cached[k] = 1;
          } else {
            temp = val[k];
            fetch(true, k, temp);
            q = &temp;
          }
        }
        sum += name == "style" ? style_loss_fast(m, pre_val[k], *q, sd.data(), s, nlip, nullptr).total
                               : basis_loss(m, *q, sd.data(), s, lipw, nlip, s.threads, work, nullptr, false).total;
      }
      return sum / static_cast<double>(val.size());
    };
    const bool select_best = s.select == "best-val";
    stage.val_start = validate(false);
    SelectionTracker tracker(s.official_callbacks, s.patience, stage.val_start);
    AdaptState kept;  // the best state so far (select_best)
    if (select_best) kept = {style, m.final_weight, m.final_bias};
    for (int e = 0; e < epochs; ++e) {
      double sum = 0;
      for (int idx : orders[order_base + zu(e)]) {
        check_interrupted();
        if (!ref_cached[zu(idx)]) {
          fetch(false, zu(idx), refs[zu(idx)]);
          ref_cached[zu(idx)] = 1;
        }
        const AdaptSequence& r = refs[zu(idx)];
        for (int i = 0; i < fd; ++i) sd[zu(i)] = style[zu(i)];
        if (name == "style") {
          sum += style_loss_fast(m, pre[zu(idx)], r, sd.data(), s, nlip, gs.data()).total;
          const AdamCoef k = adam_begin(a_style, s, s.lr);
          adam_range(a_style, k, style.data(), gs.data(), 0, zu(fd));
        } else {
          sum += basis_loss(m, r, sd.data(), s, lipw, nlip, s.threads, work, gs.data(), true).total;
          const double lr2 = s.basis_lr > 0 ? s.basis_lr : s.lr;
          const AdamCoef ks = adam_begin(a_style, s, lr2);
          adam_range(a_style, ks, style.data(), gs.data(), 0, zu(fd));
          const AdamCoef kw = adam_begin(a_w, s, lr2);
          const size_t nw = zu(D) * zu(fd);
          parallel_blocks(kBlocks, s.threads, [&](int b) {
            adam_range(a_w, kw, m.final_weight.data(), work.dW.data(), nw * zu(b) / kBlocks, nw * zu(b + 1) / kBlocks);
          });
          const AdamCoef kb = adam_begin(a_b, s, lr2);
          adam_range(a_b, kb, m.final_bias.data(), work.gb.data(), 0, zu(D));
        }
      }
      const double mean = sum / n;
      stage.losses.push_back(mean);
      stage.epochs_run = e + 1;
      double v = nan;
      bool stop = false;
      if (!val.empty() && (e + 1) % s.val_every == 0) {
        v = validate(true);
        const SelectionTracker::Verdict verdict = tracker.observe(e + 1, v);
        if (verdict.kept) {
          stage.selected_epoch = e + 1;
          if (select_best) kept = {style, m.final_weight, m.final_bias};
        }
        stop = verdict.stop;
      }
      stage.val_losses.push_back(v);
      if (callback) callback(EpochReport{name, e + 1, epochs, mean, v, stop || e + 1 == epochs});
      if (stop) break;
    }
    order_base += zu(epochs);
    // Official callbacks without any validated epoch: no checkpoint was kept, the stage ends as
    // it stopped (the official run has only last.ckpt then).
    if (select_best && tracker.kept_epoch() < 0) {
      kept = {style, m.final_weight, m.final_bias};
      stage.selected_epoch = stage.epochs_run;
    }
    if (select_best) {
      style = kept.style;
      m.final_weight = kept.final_weight;
      m.final_bias = kept.final_bias;
    } else {
      stage.selected_epoch = stage.epochs_run;
    }
    stage.state = {style, m.final_weight, m.final_bias};
    res.stages.push_back(std::move(stage));
  }
  res.style = std::move(style);
  res.final_weight = std::move(m.final_weight);
  res.final_bias = std::move(m.final_bias);
  return res;
}

}  // namespace lipbench::runner
