// The procedural head of the synthetic dataset: topology (grid + mouth slit + padding to an exact
// vertex count), per-subject templates and FLAME_masks-like regions.
#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "preprocess/synth.hpp"
#include "preprocess/synth_internal.hpp"

namespace lipbench::preprocess {
namespace {
constexpr double kPi = std::numbers::pi;
constexpr double kThetaMax = 2.55;   // the neck's open boundary ring
constexpr double kMouthTheta = 1.98; // nominal mouth line (snapped to a grid row)
constexpr double kMouthHalf = 0.36;  // nominal mouth corner azimuth (snapped to a column)

// Inverse of the cumulative of a density on [a, b], tabulated: x(u) for u in [0, 1].
class InverseCdf {
 public:
  template <class Density>
  InverseCdf(double a, double b, Density d) : a_(a), b_(b) {
    constexpr int n = 8192;
    cdf_.resize(n + 1);
    cdf_[0] = 0;
    const double h = (b - a) / n;
    for (int i = 0; i < n; ++i) {
      const double x0 = a + h * i;
      cdf_[i + 1] = cdf_[i] + h * (d(x0) + 4 * d(x0 + h / 2) + d(x0 + h)) / 6;  // Simpson
    }
  }
  double operator()(double u) const {
    const double target = u * cdf_.back();
    auto it = std::lower_bound(cdf_.begin(), cdf_.end(), target);
    if (it == cdf_.begin()) return a_;
    if (it == cdf_.end()) return b_;
    const size_t i = static_cast<size_t>(it - cdf_.begin());
    const double c0 = cdf_[i - 1], c1 = cdf_[i];
    const double h = (b_ - a_) / static_cast<double>(cdf_.size() - 1);
    const double f = c1 > c0 ? (target - c0) / (c1 - c0) : 0;
    return a_ + h * (static_cast<double>(i - 1) + f);
  }

 private:
  double a_, b_;
  std::vector<double> cdf_;
};


std::vector<double> row_thetas(int R) {
  InverseCdf inv(0.0, kThetaMax, [](double t) { return 1.0 + 3.0 * gauss1(t - kMouthTheta, 0.22) + 1.0 * gauss1(t - 1.42, 0.30); });
  std::vector<double> th(static_cast<size_t>(R));
  for (int r = 0; r < R; ++r) th[static_cast<size_t>(r)] = r + 1 == R ? kThetaMax : inv(static_cast<double>(r + 1) / R);
  return th;
}

std::vector<double> col_phis(int C) {
  InverseCdf inv(0.0, kPi, [](double p) { return 1.0 + 3.0 * gauss1(p, 0.42); });
  const int half = C / 2;
  std::vector<double> ph(static_cast<size_t>(C));
  ph[static_cast<size_t>(half)] = 0;
  ph[0] = -kPi;
  for (int j = 1; j < half; ++j) {
    const double p = inv(static_cast<double>(j) / half);
    ph[static_cast<size_t>(half + j)] = p;
    ph[static_cast<size_t>(half - j)] = -p;
  }
  return ph;
}

int corner_offset(const std::vector<double>& ph) {
  const int half = static_cast<int>(ph.size()) / 2;
  int k = 2;
  while (half + k < static_cast<int>(ph.size()) - 1 && ph[static_cast<size_t>(half + k)] < kMouthHalf * 0.97) ++k;
  return k;
}

struct GridPlan {
  int R = 0, C = 0, k = 0;
  int64_t base = 0, pads = 0;
};

int64_t pad_candidates(int R, int C) {
  // Quads at the back of the head (|phi| > 2.2), rows 1..R-3, not the wrap-around column.
  auto ph = col_phis(C);
  int64_t n = 0;
  for (int j = 0; j + 1 < C; ++j)
    if (std::abs(ph[static_cast<size_t>(j)]) > 2.2 && std::abs(ph[static_cast<size_t>(j + 1)]) > 2.2) ++n;
  return n * std::max(0, R - 3);
}

GridPlan plan_grid(int64_t V) {
  GridPlan best;
  double best_score = 1e300;
  for (int R = 8; R <= 400; ++R) {
    const int cmin = static_cast<int>(std::ceil(1.6 * R / 2)) * 2, cmax = static_cast<int>(2.4 * R);
    for (int C = cmin; C <= cmax; C += 2) {
      const int64_t grid = 1 + static_cast<int64_t>(R) * C;
      if (grid > V) break;
      const int k = corner_offset(col_phis(C));
      const int64_t base = grid + (2 * k - 1);
      if (base > V) break;
      const int64_t pads = V - base;
      if (static_cast<double>(pads) > 0.06 * static_cast<double>(V) + 4) continue;
      if (pads > pad_candidates(R, C)) continue;
      const double score = static_cast<double>(pads) + 50.0 * std::abs(static_cast<double>(C) / R - 1.95);
      if (score < best_score) {
        best_score = score;
        best = {R, C, k, base, pads};
      }
    }
  }
  if (best.R == 0) throw InputError("synth", "cannot build a head mesh with " + std::to_string(V) + " vertices");
  return best;
}

}  // namespace

double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

double gauss2(double dt, double dp, double st, double sp) {
  return std::exp(-0.5 * ((dt / st) * (dt / st) + (dp / sp) * (dp / sp)));
}

double lip_profile(double s) {
  if (std::abs(s) >= 1) return 0;
  const double c = std::cos(0.5 * kPi * s);
  return c * c;
}

HeadTopology make_head_topology(int64_t V) {
  if (V < 300 || V > 200000) throw InputError("synth", "head mesh vertex count must be in [300, 200000], got " + std::to_string(V));
  const GridPlan plan = plan_grid(V);
  const int R = plan.R, C = plan.C, k = plan.k, half = C / 2;
  const auto th = row_thetas(R);
  const auto ph = col_phis(C);
  int rm = 0;
  for (int r = 0; r < R; ++r)
    if (std::abs(th[static_cast<size_t>(r)] - kMouthTheta) < std::abs(th[static_cast<size_t>(rm)] - kMouthTheta)) rm = r;

  HeadTopology t;
  t.vertices = V;
  t.rows = R;
  t.cols = C;
  t.mouth_theta = th[static_cast<size_t>(rm)];
  t.mouth_half = ph[static_cast<size_t>(half + k)];
  t.theta.reserve(static_cast<size_t>(V));
  t.phi.reserve(static_cast<size_t>(V));
  t.side.reserve(static_cast<size_t>(V));
  auto add = [&](double a, double b, int8_t s) {
    t.theta.push_back(a);
    t.phi.push_back(b);
    t.side.push_back(s);
    return static_cast<int32_t>(t.theta.size() - 1);
  };
  add(0.0, 0.0, 0);  // crown
  const int j_lo = half - k + 1, j_hi = half + k - 1;  // slit interior columns
  for (int r = 0; r < R; ++r)
    for (int j = 0; j < C; ++j)
      add(th[static_cast<size_t>(r)], ph[static_cast<size_t>(j)], (r == rm && j >= j_lo && j <= j_hi) ? int8_t{1} : int8_t{0});
  std::vector<int32_t> lower(static_cast<size_t>(C), -1);
  for (int j = j_lo; j <= j_hi; ++j) lower[static_cast<size_t>(j)] = add(t.mouth_theta, ph[static_cast<size_t>(j)], -1);

  auto g = [&](int r, int j) { return static_cast<int32_t>(1 + r * C + ((j % C) + C) % C); };
  for (int j = 0; j < C; ++j) t.faces.push_back({0, g(0, j), g(0, j + 1)});

  // Quads to split for padding: evenly spread over the candidates.
  std::vector<std::pair<int, int>> cand;
  for (int r = 1; r < R - 2; ++r)
    for (int j = 0; j + 1 < C; ++j)
      if (std::abs(ph[static_cast<size_t>(j)]) > 2.2 && std::abs(ph[static_cast<size_t>(j + 1)]) > 2.2) cand.emplace_back(r, j);
  std::vector<char> split(static_cast<size_t>(R) * static_cast<size_t>(C), 0);
  for (int64_t i = 0; i < plan.pads; ++i) {
    const auto& q = cand[static_cast<size_t>(i * static_cast<int64_t>(cand.size()) / plan.pads)];
    split[static_cast<size_t>(q.first * C + q.second)] = 1;
  }

  for (int r = 0; r + 1 < R; ++r) {
    for (int j = 0; j < C; ++j) {
      int32_t a = g(r, j), c = g(r, j + 1);
      const int32_t b = g(r + 1, j), d = g(r + 1, j + 1);
      if (r == rm) {  // below the slit: the lower lip's copies
        if (lower[static_cast<size_t>(j)] >= 0) a = lower[static_cast<size_t>(j)];
        if (lower[static_cast<size_t>((j + 1) % C)] >= 0) c = lower[static_cast<size_t>((j + 1) % C)];
      }
      if (split[static_cast<size_t>(r * C + j)]) {
        const int32_t m = add(0.5 * (th[static_cast<size_t>(r)] + th[static_cast<size_t>(r + 1)]),
                              0.5 * (ph[static_cast<size_t>(j)] + ph[static_cast<size_t>(j + 1)]), 0);
        t.faces.push_back({a, b, m});
        t.faces.push_back({b, d, m});
        t.faces.push_back({d, c, m});
        t.faces.push_back({c, a, m});
      } else {
        t.faces.push_back({a, b, d});
        t.faces.push_back({a, d, c});
      }
    }
  }
  if (static_cast<int64_t>(t.theta.size()) != V)
    throw InputError("synth", "internal: head mesh has " + std::to_string(t.theta.size()) + " vertices, wanted " + std::to_string(V));
  t.lip_pair.upper = g(rm, half);
  t.lip_pair.lower = lower[static_cast<size_t>(half)];
  return t;
}

std::array<double, 3> head_point(double theta, double phi, int side, double mouth_theta, double mouth_half,
                                 const HeadShape& sh) {
  const double st = std::sin(theta), ct = std::cos(theta), sp = std::sin(phi), cp = std::cos(phi);
  const double rx = 0.074 * (1 + sh.scale_x), ry = 0.112 * (1 + sh.scale_y), rz = 0.094 * (1 + sh.scale_z);
  const double jaw = 1 - (0.20 + sh.jaw_width) * smoothstep(1.75, 2.45, theta);
  const double dt_m = theta - mouth_theta;
  const double mouth_w = 1 + sh.mouth_width * gauss2(dt_m, phi, 0.12, 0.6);
  std::array<double, 3> p{rx * st * sp * jaw * mouth_w, ry * ct, rz * st * cp};
  const double ap = std::abs(phi);
  // Facial features as heights along the radial direction (meters).
  double h = 0;
  const double nose_dt = theta - 1.62;
  h += 0.020 * (1 + sh.nose) * std::exp(-0.5 * (nose_dt / (nose_dt < 0 ? 0.13 : 0.07)) * (nose_dt / (nose_dt < 0 ? 0.13 : 0.07)) -
                                        0.5 * (phi / 0.075) * (phi / 0.075));
  h += 0.008 * (1 + sh.nose) * gauss2(theta - 1.45, phi, 0.12, 0.05);
  h += 0.005 * (1 + sh.nose) * gauss2(theta - 1.70, ap - 0.12, 0.05, 0.05);
  h -= 0.009 * (1 + sh.eyes) * gauss2(theta - 1.38, ap - 0.42, 0.08, 0.14);
  h += 0.005 * gauss2(theta - 1.22, ap - 0.38, 0.06, 0.25);
  h += 0.006 * gauss2(theta - 1.58, ap - 0.72, 0.12, 0.20);
  h += 0.0065 * (1 + sh.lips) * gauss2(theta - (mouth_theta - 0.045), phi, 0.045, 0.30);
  h += 0.0060 * (1 + sh.lips) * gauss2(theta - (mouth_theta + 0.050), phi, 0.045, 0.28);
  h -= 0.0020 * gauss2(dt_m, phi, 0.015, 0.35);
  h -= 0.0030 * gauss2(theta - (mouth_theta + 0.13), phi, 0.04, 0.30);
  h -= 0.0020 * gauss2(dt_m, ap - mouth_half, 0.04, 0.06);
  h += 0.007 * (1 + sh.chin) * gauss2(theta - 2.24, phi, 0.09, 0.28);
  h += 0.014 * gauss2(theta - 1.50, ap - 1.57, 0.14, 0.07);
  const double n = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
  for (int c = 0; c < 3; ++c) p[static_cast<size_t>(c)] += h * p[static_cast<size_t>(c)] / n;
  // The rest gap between the lips: the upper lip a little up, the lower a little down.
  const double m = lip_profile(phi / mouth_half);
  if (m > 0) {
    const bool upper = dt_m < 0 || (dt_m == 0 && side > 0);
    const double f = 0.5 * sh.lip_gap * m * gauss1(dt_m, 0.05);
    p[1] += upper ? f : -f;
  }
  return p;
}

std::vector<double> head_template(const HeadTopology& topo, const HeadShape& shape) {
  std::vector<double> out(static_cast<size_t>(topo.vertices) * 3);
  for (int64_t v = 0; v < topo.vertices; ++v) {
    const size_t i = static_cast<size_t>(v);
    auto p = head_point(topo.theta[i], topo.phi[i], topo.side[i], topo.mouth_theta, topo.mouth_half, shape);
    for (size_t c = 0; c < 3; ++c) out[i * 3 + c] = p[c];
  }
  return out;
}

std::map<std::string, Region> head_regions(const HeadTopology& topo) {
  std::map<std::string, std::vector<int64_t>> idx;
  const double tm = topo.mouth_theta, sw = topo.mouth_half;
  for (int64_t v = 0; v < topo.vertices; ++v) {
    const size_t i = static_cast<size_t>(v);
    const double t = topo.theta[i], p = topo.phi[i], ap = std::abs(p);
    const bool lips = ap <= 1.15 * sw && t >= tm - 0.11 && t <= tm + 0.12;
    const bool nose = ap <= 0.22 && t >= 1.32 && t <= tm - 0.10;
    auto in_eye = [&](double centre) {
      const double a = (t - 1.38) / 0.15, b = (p - centre) / 0.28;
      return a * a + b * b <= 1.0;
    };
    const bool eye_l = in_eye(0.42), eye_r = in_eye(-0.42);
    const bool forehead = ap <= 0.95 && t >= 0.55 && t <= 1.24 && !eye_l && !eye_r;
    const bool face = ap <= 1.15 && t >= 0.9 && t <= 2.38;
    if (lips) idx["lips"].push_back(v);
    if (nose) idx["nose"].push_back(v);
    if (eye_l || eye_r) idx["eye_region"].push_back(v);
    if (eye_l) idx["left_eye_region"].push_back(v);
    if (eye_r) idx["right_eye_region"].push_back(v);
    if (forehead) idx["forehead"].push_back(v);
    if (face) idx["face"].push_back(v);
    if (t > 2.38) idx["neck"].push_back(v);
    if (!face && t <= 2.38 && (t < 0.9 || ap > 1.15)) idx["scalp"].push_back(v);
  }
  std::map<std::string, Region> out;
  for (auto& [name, ids] : idx) out.emplace(name, Region::from_indices(name, std::move(ids), "lipbench synth"));
  return out;
}

std::vector<int32_t> write_index_regions(const std::filesystem::path& dir, const std::map<std::string, Region>& regions) {
  std::vector<int32_t> upper = regions.at("forehead").indices;
  const auto& eyes = regions.at("eye_region").indices;
  upper.insert(upper.end(), eyes.begin(), eyes.end());
  std::sort(upper.begin(), upper.end());
  upper.erase(std::unique(upper.begin(), upper.end()), upper.end());
  auto joined = [](const std::vector<int32_t>& idx) {
    std::string s;
    for (size_t i = 0; i < idx.size(); ++i) s += (i ? ", " : "") + std::to_string(idx[i]);
    return s;
  };
  write_file_atomic((dir / "lve.txt").string(), joined(regions.at("lips").indices));
  write_file_atomic((dir / "fdd.txt").string(), joined(upper));
  return upper;
}

}  // namespace lipbench::preprocess
