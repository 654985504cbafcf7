// Articulation of the synthetic dataset: visemes of espeak-ng phonemes, Cohen–Massaro
// coarticulation, speaking styles, and the deformation of the head mesh.
#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>

#include "core/error.hpp"
#include "preprocess/synth.hpp"
#include "preprocess/synth_internal.hpp"

namespace lipbench::preprocess {
namespace {


const std::map<std::string, Viseme>& viseme_table() {
  // jaw (rad), closure, labiodental, rounding, spread, pause, vowel
  static const std::map<std::string, Viseme> t = {
      // open vowels: the jaw opens most
      {"a", {0.13, 0, 0, 0, 0.1, false, true}},   {"a#", {0.11, 0, 0, 0, 0, false, true}},
      {"aa", {0.13, 0, 0, 0, 0, false, true}},    {"A:", {0.13, 0, 0, 0, 0, false, true}},
      {"A", {0.12, 0, 0, 0, 0, false, true}},     {"A@", {0.12, 0, 0, 0, 0, false, true}},
      {"aI", {0.12, 0, 0, 0, 0.2, false, true}},  {"aI@", {0.12, 0, 0, 0, 0.1, false, true}},
      {"aU", {0.12, 0, 0, 0.35, 0, false, true}}, {"aU@", {0.12, 0, 0, 0.3, 0, false, true}},
      // open-mid, many rounded
      {"V", {0.10, 0, 0, 0, 0, false, true}},     {"0", {0.11, 0, 0, 0.4, 0, false, true}},
      {"O:", {0.10, 0, 0, 0.75, 0, false, true}}, {"O", {0.10, 0, 0, 0.7, 0, false, true}},
      {"O@", {0.10, 0, 0, 0.6, 0, false, true}},  {"OI", {0.09, 0, 0, 0.55, 0, false, true}},
      {"o@", {0.09, 0, 0, 0.6, 0, false, true}},
      // mid
      {"E", {0.085, 0, 0, 0, 0.3, false, true}},  {"e", {0.08, 0, 0, 0, 0.35, false, true}},
      {"e@", {0.085, 0, 0, 0, 0.2, false, true}}, {"eI", {0.075, 0, 0, 0, 0.4, false, true}},
      {"3", {0.07, 0, 0, 0.1, 0, false, true}},   {"3:", {0.07, 0, 0, 0.2, 0, false, true}},
      {"@", {0.06, 0, 0, 0, 0, false, true}},     {"@-", {0.05, 0, 0, 0, 0, false, true}},
      {"@L", {0.05, 0, 0, 0, 0, false, true}},    {"@5", {0.05, 0, 0, 0, 0, false, true}},
      // close: the jaw opens least, spread lips
      {"I", {0.04, 0, 0, 0, 0.5, false, true}},   {"i", {0.035, 0, 0, 0, 0.6, false, true}},
      {"i:", {0.03, 0, 0, 0, 0.8, false, true}},  {"I#", {0.04, 0, 0, 0, 0.3, false, true}},
      {"i@", {0.045, 0, 0, 0, 0.4, false, true}}, {"I@", {0.045, 0, 0, 0, 0.4, false, true}},
      {"y", {0.035, 0, 0, 0.8, 0, false, true}},
      // close rounded
      {"U", {0.05, 0, 0, 0.7, 0, false, true}},   {"u:", {0.04, 0, 0, 1.0, 0, false, true}},
      {"u", {0.045, 0, 0, 0.9, 0, false, true}},  {"U@", {0.06, 0, 0, 0.6, 0, false, true}},
      {"oU", {0.08, 0, 0, 0.75, 0, false, true}}, {"@U", {0.075, 0, 0, 0.65, 0, false, true}},
      {"u@", {0.05, 0, 0, 0.8, 0, false, true}},
      // consonants
      {"p", {0.03, 1, 0, 0, 0, false, false}},    {"b", {0.03, 1, 0, 0, 0, false, false}},
      {"m", {0.03, 1, 0, 0, 0, false, false}},    {"f", {0.035, 0, 1, 0, 0, false, false}},
      {"v", {0.035, 0, 1, 0, 0, false, false}},   {"w", {0.035, 0, 0, 1.0, 0, false, false}},
      {"T", {0.045, 0, 0, 0, 0, false, false}},   {"D", {0.045, 0, 0, 0, 0, false, false}},
      {"s", {0.025, 0, 0, 0, 0.35, false, false}}, {"z", {0.025, 0, 0, 0, 0.35, false, false}},
      {"S", {0.035, 0, 0, 0.5, 0, false, false}}, {"Z", {0.035, 0, 0, 0.5, 0, false, false}},
      {"tS", {0.035, 0, 0, 0.5, 0, false, false}}, {"dZ", {0.035, 0, 0, 0.5, 0, false, false}},
      {"r", {0.045, 0, 0, 0.35, 0, false, false}}, {"l", {0.05, 0, 0, 0, 0, false, false}},
      {"t", {0.04, 0, 0, 0, 0, false, false}},    {"d", {0.04, 0, 0, 0, 0, false, false}},
      {"n", {0.04, 0, 0, 0, 0, false, false}},    {"k", {0.05, 0, 0, 0, 0, false, false}},
      {"g", {0.05, 0, 0, 0, 0, false, false}},    {"N", {0.05, 0, 0, 0, 0, false, false}},
      {"h", {0.06, 0, 0, 0, 0, false, false}},    {"j", {0.035, 0, 0, 0, 0.4, false, false}},
      {"?", {0.04, 0, 0, 0, 0, false, false}},    {"x", {0.05, 0, 0, 0, 0, false, false}},
  };
  return t;
}

// Dominance of one segment for one articulation parameter: magnitude, a plateau half-width
// around the centre (s) and the decay width before the plateau (s; after it: × carryover).
struct Dom {
  double alpha;
  double plateau;
  double width;
};

struct Segment {
  Viseme vis;
  double centre = 0;  // acoustic centre of the phoneme
  double dur = 0;
  bool silence = false;
};

double dominance(const Dom& d, double tau, double carry) {
  const double a = std::max(0.0, std::abs(tau) - d.plateau);
  const double w = tau < 0 ? d.width : d.width * carry;
  return d.alpha * std::exp(-std::pow(a / w, 1.5));
}

}  // namespace

Viseme viseme_of(const std::string& phoneme) {
  Viseme v;
  if (phoneme.empty() || phoneme[0] == '_' || phoneme == "||" || phoneme == "|") {
    v.pause = true;
    return v;
  }
  const auto& t = viseme_table();
  auto it = t.find(phoneme);
  if (it != t.end()) return it->second;
  std::string p = phoneme;  // "@2" → "@", "aI3" → "aI", "l/" → "l", "r-" → "r"
  while (p.size() > 1 && (std::isdigit(static_cast<unsigned char>(p.back())) || p.back() == '/' || p.back() == '#' ||
                          p.back() == '-' || p.back() == '\'' || p.back() == ','))
    p.pop_back();
  it = t.find(p);
  if (it != t.end()) return it->second;
  if (std::string("aeiouyAEIOUVY03@").find(p[0]) != std::string::npos) return Viseme{0.07, 0, 0, 0, 0, false, true};
  return Viseme{0.045, 0, 0, 0, 0, false, false};
}

MotionTrack coarticulate(const std::vector<PhonemeEvent>& phonemes, double duration_s, int64_t frames, double fps,
                         const SpeakingStyle& style, const std::vector<int16_t>& audio, int sample_rate) {
  // Segments: the phonemes, and silence tiled in chunks of at most 0.1 s so that rest dominates
  // pauses of any length.
  std::vector<Segment> segs;
  auto add_silence = [&](double a, double b) {
    if (b <= a) return;
    const int n = std::max(1, static_cast<int>(std::ceil((b - a) / 0.1)));
    for (int i = 0; i < n; ++i) {
      Segment s;
      s.vis.pause = true;
      s.silence = true;
      s.dur = (b - a) / n;
      s.centre = a + (i + 0.5) * s.dur;
      segs.push_back(s);
    }
  };
  double cursor = 0;
  for (const auto& p : phonemes) {
    if (p.start > cursor) add_silence(cursor, p.start);
    const Viseme v = viseme_of(p.phoneme);
    if (v.pause) {
      add_silence(p.start, std::max(p.end, p.start + 0.02));
    } else {
      Segment s;
      s.vis = v;
      s.dur = std::max(0.0, p.end - p.start);
      s.centre = 0.5 * (p.start + p.end);
      segs.push_back(s);
    }
    cursor = std::max(cursor, p.end);
  }
  add_silence(cursor, duration_s + 0.2);

  MotionTrack m;
  m.frames = frames;
  const size_t T = static_cast<size_t>(frames);
  for (auto* v : {&m.jaw, &m.closure, &m.labiodental, &m.rounding, &m.spread, &m.activity, &m.brow}) v->assign(T, 0.0);
  for (size_t f = 0; f < T; ++f) {
    const double t = static_cast<double>(f) / fps;
    double num[6] = {0, 0, 0, 0, 0, 0}, den[6] = {0, 0, 0, 0, 0, 0};
    for (const auto& s : segs) {
      // Articulation leads the sound by the subject's anticipation; lip contacts (the acoustic
      // closure of p/b/m, the frication of f/v) are held through the phoneme, so they lead less.
      const double tau = t - (s.centre - style.anticipation);
      const double tau_contact = t - (s.centre - style.anticipation / 3);
      if (std::abs(tau) > 0.8 && std::abs(tau_contact) > 0.8) continue;  // dominance < 1e-9 there
      const Viseme& v = s.vis;
      const double half = 0.5 * s.dur;
      Dom jaw{v.pause ? 0.8 : v.vowel ? 1.0 : 0.5, 0.3 * half, 0.7 * half + (v.vowel ? 0.04 : 0.03)};
      const Dom open_lips{1.0, 0.3 * half, 0.7 * half + 0.03};
      const Dom clo = v.closure > 0 ? Dom{14.0, 0.8 * half, 0.3 * half + 0.03} : open_lips;
      const Dom lab = v.labiodental > 0 ? Dom{12.0, 0.8 * half, 0.3 * half + 0.03} : open_lips;
      Dom rnd{v.rounding > 0.5 ? 1.5 : 1.0, 0.3 * half, 0.7 * half + 0.05};
      Dom spr{1.0, 0.3 * half, 0.7 * half + 0.04};
      Dom act{1.0, 0.3 * half, 0.7 * half + 0.05};
      const double targets[6] = {v.jaw, v.closure, v.labiodental, v.rounding, v.spread, v.pause ? 0.0 : 1.0};
      const Dom* doms[6] = {&jaw, &clo, &lab, &rnd, &spr, &act};
      for (int k = 0; k < 6; ++k) {
        const double d = dominance(*doms[k], k == 1 || k == 2 ? tau_contact : tau, style.carryover);
        num[k] += d * targets[k];
        den[k] += d;
      }
    }
    auto val = [&](int k) { return den[k] > 0 ? num[k] / den[k] : 0.0; };
    m.jaw[f] = style.amplitude * val(0);
    m.closure[f] = std::clamp(val(1), 0.0, 1.0);
    m.labiodental[f] = std::clamp(val(2), 0.0, 1.0);
    m.rounding[f] = std::clamp(style.rounding * val(3), 0.0, 1.5);
    m.spread[f] = std::clamp(style.amplitude * val(4), 0.0, 1.3);
    m.activity[f] = std::clamp(val(5), 0.0, 1.0);
  }
  // Brow: the voice's RMS energy in a 50 ms window, normalised, smoothed by a 7-frame triangle.
  std::vector<double> rms(T, 0.0);
  double peak = 0;
  const int64_t n = static_cast<int64_t>(audio.size());
  for (size_t f = 0; f < T; ++f) {
    const double t = static_cast<double>(f) / fps;
    const int64_t a = std::max<int64_t>(0, static_cast<int64_t>((t - 0.025) * sample_rate));
    const int64_t b = std::min<int64_t>(n, static_cast<int64_t>((t + 0.025) * sample_rate));
    double e = 0;
    for (int64_t i = a; i < b; ++i) e += static_cast<double>(audio[static_cast<size_t>(i)]) * audio[static_cast<size_t>(i)];
    rms[f] = b > a ? std::sqrt(e / static_cast<double>(b - a)) : 0.0;
    peak = std::max(peak, rms[f]);
  }
  for (size_t f = 0; f < T; ++f) {
    double s = 0, w = 0;
    for (int d = -3; d <= 3; ++d) {
      const int64_t g = static_cast<int64_t>(f) + d;
      if (g < 0 || g >= frames) continue;
      const double k = 4.0 - std::abs(d);
      s += k * rms[static_cast<size_t>(g)];
      w += k;
    }
    m.brow[f] = peak > 0 ? s / w / peak : 0.0;
  }
  return m;
}

SpeakingStyle draw_style(Rng& rng) {
  SpeakingStyle s;
  s.amplitude = rng.uniform(0.75, 1.30);
  s.rounding = rng.uniform(0.5, 1.5);
  s.asymmetry = rng.uniform(-1.0, 1.0);
  s.smile = rng.uniform(0.0, 1.0);
  s.anticipation = rng.uniform(0.0, 0.045);
  s.carryover = rng.uniform(0.7, 1.4);
  s.brow = rng.uniform(0.2, 1.0);
  s.jaw_shift = rng.uniform(-0.015, 0.015);
  s.idio_lip = rng.below(10) < 7 ? -1 : 1;
  s.idio_s = rng.uniform(-0.8, 0.8);
  s.idio_width = rng.uniform(0.2, 0.45);
  std::array<double, 3> d{rng.uniform(-0.3, 0.3), s.idio_lip * rng.uniform(0.5, 1.0), rng.uniform(-0.5, 0.5)};
  const double n = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  for (auto& x : d) x /= n;
  s.idio_dir = d;
  s.idio_amp = rng.uniform(0.0015, 0.0035);
  return s;
}

HeadShape draw_head_shape(Rng& rng) {
  HeadShape h;
  h.scale_x = rng.uniform(-0.04, 0.04);
  h.scale_y = rng.uniform(-0.04, 0.04);
  h.scale_z = rng.uniform(-0.04, 0.04);
  h.nose = rng.uniform(-0.2, 0.2);
  h.lips = rng.uniform(-0.25, 0.25);
  h.chin = rng.uniform(-0.3, 0.3);
  h.eyes = rng.uniform(-0.2, 0.2);
  h.mouth_width = rng.uniform(-0.08, 0.08);
  h.jaw_width = rng.uniform(-0.06, 0.06);
  h.lip_gap = rng.uniform(0.0010, 0.0020);
  return h;
}

FaceAnimator::FaceAnimator(const HeadTopology& topo, std::vector<double> tmpl, const SpeakingStyle& style)
    : tmpl_(std::move(tmpl)), style_(style) {
  const size_t V = static_cast<size_t>(topo.vertices);
  if (tmpl_.size() != V * 3) throw InputError("synth", "template size does not match the head topology");
  tmpl_f_.resize(V * 3);
  for (size_t i = 0; i < V * 3; ++i) tmpl_f_[i] = static_cast<float>(tmpl_[i]);
  hinge_ = {0.0, -0.010, -0.005};
  const double gap = tmpl_[static_cast<size_t>(topo.lip_pair.upper) * 3 + 1] - tmpl_[static_cast<size_t>(topo.lip_pair.lower) * 3 + 1];
  const double tm = topo.mouth_theta, sw = topo.mouth_half;
  for (size_t v = 0; v < V; ++v) {
    const double th = topo.theta[v], ph = topo.phi[v], ap = std::abs(ph);
    const double t = th - tm, s = ph / sw;
    const bool upper = t < 0 || (t == 0 && topo.side[v] > 0);
    const bool lower = t > 0 || (t == 0 && topo.side[v] < 0);
    const double x = tmpl_[v * 3];
    const double m = lip_profile(s);
    const double U = upper ? m * gauss1(t, 0.06) : 0.0;
    const double L = lower ? m * gauss1(t, 0.06) : 0.0;
    const double Lc = lower ? (std::abs(s) < 1 ? std::pow(1 - s * s, 0.7) : 0.0) * gauss1(t, 0.10) : 0.0;
    const double M = gauss2(t, ph, 0.10, 1.1 * sw);
    const double K = gauss2(t, ap - sw, 0.06, 0.35 * sw);
    const double lat = 1 - smoothstep(0.6, 1.5, ap);
    const double base = smoothstep(-0.02, 0.30, t) * lat * (1 - 0.8 * smoothstep(2.35, 2.55, th));
    // The lower lip follows the jaw fully in the middle and less toward the corners, so the mouth
    // opens as a rounded (not pointed) shape.
    const double open = std::abs(s) < 1 ? std::pow(1 - s * s, 0.7) : 0.0;
    double wj = base + (1 - base) * (lower ? open * gauss1(t, 0.12) : 0.0);
    wj += 0.35 * K * (1 - wj);
    const double sidef = std::tanh(x / 0.012);
    const double asym = 1 + 0.35 * style.asymmetry * sidef;
    const double Bf = gauss2(th - 1.22, ap - 0.38, 0.10, 0.35) + 0.5 * gauss2(th - 0.9, ph, 0.25, 0.8);
    const bool idio_side = style.idio_lip < 0 ? lower : upper;
    const double G = idio_side ? gauss1(s - style.idio_s, style.idio_width) * gauss1(t - (style.idio_lip < 0 ? 0.03 : -0.03), 0.05) : 0.0;

    Active a{};
    a.v = static_cast<int32_t>(v);
    a.w_jaw = wj;
    a.w_lower = Lc;
    a.asym = 1 + 0.30 * style.asymmetry * sidef * Lc;
    a.closure = {0.0, (U - L) * -0.48 * gap, -0.0008 * (U + L)};
    a.labio = {0.0, 0.0008 * U + 0.3 * gap * L, -0.0045 * Lc};
    a.round = {-0.30 * x * M * asym, -0.0008 * U + 0.0008 * L, 0.0055 * M};
    a.spread = {0.12 * x * M * asym, 0.0004 * K, -0.0015 * K};
    a.smile = {style.smile * 0.0025 * sidef * K * asym, style.smile * 0.0030 * K * asym, style.smile * -0.0012 * K};
    a.brow = {0.0, style.brow * 0.0015 * Bf, style.brow * 0.0004 * Bf};
    a.idio = {style.idio_amp * style.idio_dir[0] * G, style.idio_amp * style.idio_dir[1] * G,
              style.idio_amp * style.idio_dir[2] * G};
    double mag = wj + std::abs(Lc);
    for (const auto* f : {&a.closure, &a.labio, &a.round, &a.spread, &a.smile, &a.brow, &a.idio})
      mag += std::abs((*f)[0]) + std::abs((*f)[1]) + std::abs((*f)[2]);
    if (mag > 1e-7) active_.push_back(a);
  }
}

void FaceAnimator::frame(const MotionTrack& tr, int64_t f, float* out) const {
  const size_t i = static_cast<size_t>(f);
  std::copy(tmpl_f_.begin(), tmpl_f_.end(), out);
  const double J = tr.jaw[i], C = tr.closure[i], F = tr.labiodental[i], R = tr.rounding[i], S = tr.spread[i];
  const double A = tr.activity[i], B = tr.brow[i];
  const double contact = std::min(1.0, C + 0.85 * F);
  const double I = std::min(1.5, J / 0.12) * (1 - contact);
  for (const Active& a : active_) {
    const size_t v = static_cast<size_t>(a.v) * 3;
    // Lip contact (closure, labiodental) undoes the jaw's pull on the lower lip: the jaw may stay
    // open while the lips meet.
    const double follow = a.w_jaw * (1 - contact * a.w_lower);
    const double angle = J * follow * a.asym;
    const double y = tmpl_[v + 1] - hinge_[1], z = tmpl_[v + 2] - hinge_[2];
    const double c = std::cos(angle), s = std::sin(angle);
    double p[3] = {tmpl_[v] + style_.jaw_shift * J * follow, hinge_[1] + y * c - z * s, hinge_[2] + y * s + z * c};
    for (int k = 0; k < 3; ++k) {
      const size_t kk = static_cast<size_t>(k);
      p[k] += C * a.closure[kk] + F * a.labio[kk] + R * a.round[kk] + S * a.spread[kk] + A * a.smile[kk] +
              B * a.brow[kk] + I * a.idio[kk];
      out[v + kk] = static_cast<float>(p[k]);
    }
  }
}

}  // namespace lipbench::preprocess
