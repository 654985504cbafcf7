#include "metrics/slcc.hpp"

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/strings.hpp"

namespace lipbench::metrics {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// I_x(a, b), the regularized incomplete beta function (Lentz's continued fraction; x < (a+1)/(a+b+2)
/// directly, else by the symmetry I_x(a, b) = 1 − I_{1−x}(b, a)).
double incomplete_beta(double a, double b, double x) {
  if (x <= 0) return 0;
  if (x >= 1) return 1;
  if (x > (a + 1) / (a + b + 2)) return 1 - incomplete_beta(b, a, 1 - x);
  const double front = std::exp(std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x)) / a;
  constexpr double tiny = 1e-300;
  double f = 1, c = 1, d = 0;
  for (int i = 0; i <= 400; ++i) {
    const int m = i / 2;
    double num;
    if (i == 0) num = 1;
    else if (i % 2 == 0) num = (m * (b - m) * x) / ((a + 2.0 * m - 1) * (a + 2.0 * m));
    else num = -((a + m) * (a + b + m) * x) / ((a + 2.0 * m) * (a + 2.0 * m + 1));
    d = 1 + num * d;
    if (std::abs(d) < tiny) d = tiny;
    d = 1 / d;
    c = 1 + num / c;
    if (std::abs(c) < tiny) c = tiny;
    const double cd = c * d;
    f *= cd;
    if (std::abs(1 - cd) < 1e-16) break;
  }
  return front * (f - 1);
}

/// pandas' Series.mean() / std() (skipna, ddof = 1) of the values `x` at `rows`.
std::pair<double, double> mean_std(const std::vector<double>& x, const std::vector<size_t>& rows) {
  double sum = 0;
  int64_t n = 0;
  for (size_t i : rows)
    if (!std::isnan(x[i])) sum += x[i], ++n;
  if (n == 0) return {kNaN, kNaN};
  const double mean = sum / static_cast<double>(n);
  if (n < 2) return {mean, kNaN};
  double ss = 0;
  for (size_t i : rows)
    if (!std::isnan(x[i])) ss += (x[i] - mean) * (x[i] - mean);
  return {mean, std::sqrt(ss / static_cast<double>(n - 1))};
}

bool all_digits(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  return true;
}

}  // namespace

const std::vector<int32_t>& slcc_mouth_map() {
  // evaluation/extract_lip_intensity.py @ 530d075, in the file's order, duplicates included.
  static const std::vector<int32_t> map = {
      1576, 1577, 1578, 1579, 1580, 1581, 1582, 1583, 1590, 1590, 1591, 1593, 1593, 1657, 1658, 1661,
      1662, 1663, 1667, 1668, 1669, 1670, 1686, 1687, 1691, 1693, 1694, 1695, 1696, 1697, 1700, 1702,
      1703, 1704, 1709, 1710, 1711, 1712, 1713, 1714, 1715, 1716, 1717, 1718, 1719, 1720, 1721, 1722,
      1723, 1728, 1729, 1730, 1731, 1732, 1733, 1734, 1735, 1736, 1737, 1738, 1740, 1743, 1748, 1749,
      1750, 1751, 1758, 1763, 1765, 1770, 1771, 1773, 1774, 1775, 1776, 1777, 1778, 1779, 1780, 1781,
      1782, 1787, 1788, 1789, 1791, 1792, 1793, 1794, 1795, 1796, 1801, 1802, 1803, 1804, 1826, 1827,
      1836, 1846, 1847, 1848, 1849, 1850, 1865, 1866, 2712, 2713, 2714, 2715, 2716, 2717, 2718, 2719,
      2726, 2726, 2727, 2729, 2729, 2774, 2775, 2778, 2779, 2780, 2784, 2785, 2786, 2787, 2803, 2804,
      2808, 2810, 2811, 2812, 2813, 2814, 2817, 2819, 2820, 2821, 2826, 2827, 2828, 2829, 2830, 2831,
      2832, 2833, 2834, 2835, 2836, 2837, 2838, 2839, 2840, 2843, 2844, 2845, 2846, 2847, 2848, 2849,
      2850, 2851, 2852, 2853, 2855, 2858, 2863, 2864, 2865, 2866, 2869, 2871, 2873, 2878, 2879, 2880,
      2881, 2882, 2883, 2884, 2885, 2886, 2887, 2888, 2889, 2890, 2891, 2892, 2894, 2895, 2896, 2897,
      2898, 2899, 2904, 2905, 2906, 2907, 2928, 2929, 2934, 2935, 2936, 2937, 2938, 2939, 2948, 2949,
      3503, 3504, 3506, 3509, 3511, 3512, 3513, 3531, 3533, 3537, 3541, 3543, 3546, 3547, 3790, 3791,
      3792, 3793, 3794, 3795, 3796, 3797, 3798, 3799, 3800, 3801, 3802, 3803, 3804, 3805, 3806, 3914,
      3915, 3916, 3917, 3918, 3919, 3920, 3921, 3922, 3923, 3924, 3925, 3926, 3927, 3928,
  };
  return map;
}

double slcc_speech_rms(const std::vector<float>& audio) {
  if (audio.empty()) return kNaN;
  double ss = 0;
  for (float a : audio) {
    const double s = static_cast<double>(a) * 32768.0;  // the int16 value (a channel mean: half-integers)
    ss += s * s;
  }
  return std::sqrt(ss / static_cast<double>(audio.size()));
}

double slcc_lip_intensity(const VertexArray& v, const std::vector<int32_t>& map) {
  for (int32_t i : map)
    if (i < 0 || i >= v.vertices)
      throw InputError(InputName("mouth_map"), "index " + std::to_string(i) + " is outside the mesh's " +
                                                   std::to_string(v.vertices) + " vertices");
  if (v.frames < 2 || map.empty()) return kNaN;
  double ss = 0;
  for (int64_t t = 0; t + 1 < v.frames; ++t) {
    const float* a = v.frame(t);
    const float* b = v.frame(t + 1);
    double sum = 0;
    for (int32_t i : map) {
      const double dx = static_cast<double>(b[3 * i]) - a[3 * i];
      const double dy = static_cast<double>(b[3 * i + 1]) - a[3 * i + 1];
      const double dz = static_cast<double>(b[3 * i + 2]) - a[3 * i + 2];
      sum += std::sqrt(dx * dx + dy * dy + dz * dz);
    }
    const double m = sum / static_cast<double>(map.size());
    ss += m * m;
  }
  return std::sqrt(ss / static_cast<double>(v.frames - 1));
}

SlccName parse_slcc_name(const std::string& id, const std::string& subject) {
  const std::vector<std::string> p = split_on(id, '_');
  SlccName n;
  if (p.size() >= 5 && p[2] == "level") {  // Perceptual-3D-Talking-Head: M035_angry_level_2_001
    if (p[3] != "1" && p[3] != "2" && p[3] != "3")
      throw InputError(InputName(id), "emotion level 'level_" + p[3] + "' is outside level_1..level_3");
    n.identity = p[0];
    n.emotion = p[1];
    n.level = "level_" + p[3];
    n.clip = p[4];
    return n;
  }
  static const char* const kEmotions[] = {"neutral", "happy", "sad", "surprised", "fear", "disgusted", "angry", "contempt"};
  if (p.size() == 4 && all_digits(p[1]) && all_digits(p[2]) && all_digits(p[3]) && p[2].size() == 1 && p[3].size() == 1 &&
      p[0].size() == 4 && (p[0][0] == 'M' || p[0][0] == 'W') && all_digits(p[0].substr(1))) {  // ProbTalk3D: M003_001_6_2
    const int e = p[2][0] - '0', l = p[3][0] - '0';
    if (e > 7) throw InputError(InputName(id), "emotion code " + p[2] + " is outside 0..7 (neutral..contempt)");
    if (l > 2) throw InputError(InputName(id), "intensity code " + p[3] + " is outside 0..2 (level_1..level_3)");
    n.identity = p[0];
    n.emotion = kEmotions[e];
    n.level = "level_" + std::to_string(l + 1);
    n.clip = p[1];
    return n;
  }
  n.identity = subject;
  return n;
}

Pearson pearson(const std::vector<double>& x, const std::vector<double>& y) {
  Pearson out;
  out.n = static_cast<int64_t>(x.size());
  if (x.size() < 2 || x.size() != y.size()) {
    out.r = out.p = kNaN;
    return out;
  }
  const double nd = static_cast<double>(x.size());
  double mx = 0, my = 0;
  for (size_t i = 0; i < x.size(); ++i) mx += x[i], my += y[i];
  mx /= nd;
  my /= nd;
  double sxx = 0, syy = 0, sxy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double a = x[i] - mx, b = y[i] - my;
    sxx += a * a;
    syy += b * b;
    sxy += a * b;
  }
  if (sxx == 0 || syy == 0) {
    out.r = out.p = kNaN;
    return out;
  }
  double r = sxy / (std::sqrt(sxx) * std::sqrt(syy));
  r = std::max(-1.0, std::min(1.0, r));
  out.r = r;
  if (x.size() == 2) {
    out.p = 1.0;  // scipy: two points always lie on a line
    return out;
  }
  // Under independence r follows beta(n/2 − 1, n/2 − 1) on [−1, 1]: p = 2 · sf(|r|).
  const double a = nd / 2 - 1;
  out.p = 2 * incomplete_beta(a, a, (1 - std::abs(r)) / 2);
  return out;
}

SlccResult slcc(std::vector<SlccRow>& rows) {
  SlccResult res;
  std::map<std::string, std::vector<size_t>> by_identity;
  for (size_t i = 0; i < rows.size(); ++i) by_identity[rows[i].name.identity].push_back(i);
  std::vector<double> speech(rows.size()), lip(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) speech[i] = rows[i].speech, lip[i] = rows[i].lip;
  for (const auto& [identity, idx] : by_identity) {
    res.identities[identity] = static_cast<int64_t>(idx.size());
    const auto [ms, ss] = mean_std(speech, idx);
    const auto [ml, sl] = mean_std(lip, idx);
    for (size_t i : idx) {
      rows[i].z_speech = (speech[i] - ms) / ss;
      rows[i].z_lip = (lip[i] - ml) / sl;
      rows[i].kept = !std::isnan(rows[i].z_speech) && !std::isnan(rows[i].z_lip);
    }
  }
  std::vector<double> zs, zl;
  std::map<std::string, std::pair<std::vector<double>, std::vector<double>>> levels;
  for (const SlccRow& r : rows) {
    if (!r.kept) {
      ++res.dropped;
      continue;
    }
    zs.push_back(r.z_speech);
    zl.push_back(r.z_lip);
    if (!r.name.level.empty()) {
      levels[r.name.level].first.push_back(r.z_speech);
      levels[r.name.level].second.push_back(r.z_lip);
    }
  }
  res.overall = pearson(zs, zl);
  for (const auto& [level, v] : levels) res.levels[level] = pearson(v.first, v.second);
  return res;
}

}  // namespace lipbench::metrics
