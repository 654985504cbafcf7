#include "preprocess/resample.hpp"

#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "core/error.hpp"

namespace lipbench::preprocess {
namespace {

void check_rate(double fps, const char* what) {
  if (!(fps > 0) || !std::isfinite(fps)) {
    std::ostringstream s;
    s << what << " must be a positive frame rate, got " << fps;
    throw InputError(InputName(what), s.str());
  }
}

std::string fmt(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}

/// floor(a · num / den) for non-negative integers, exact (128-bit intermediate).
int64_t muldiv_floor(int64_t a, int64_t num, int64_t den) {
  const __int128 p = static_cast<__int128>(a) * num;
  return static_cast<int64_t>(p / den);
}

bool whole(double x) { return x == std::floor(x) && x < 1e12; }

}  // namespace

const char* const kLengthPolicy =
    "frames_kept = min(frames, floor(audio_samples * fps / sample_rate)); "
    "samples_kept = min(audio_samples, floor(frames_kept * sample_rate / fps)); dropped from the end";

int64_t integer_fps_ratio(double in_fps, double out_fps) noexcept {
  if (!(in_fps > 0) || !(out_fps > 0) || !std::isfinite(in_fps) || !std::isfinite(out_fps)) return 0;
  const double r = in_fps / out_fps;
  const double k = std::round(r);
  if (k < 1 || k > 1e9) return 0;
  if (std::abs(r - k) > 1e-9 * k) return 0;
  return static_cast<int64_t>(k);
}

VertexArray stride_fps(const VertexArray& v, double in_fps, double out_fps) {
  check_rate(in_fps, "input fps");
  check_rate(out_fps, "output fps");
  const int64_t k = integer_fps_ratio(in_fps, out_fps);
  if (k == 0)
    throw InputError(InputName("frame rates"), "cannot take every k-th frame from " + fmt(in_fps) + " fps to " + fmt(out_fps) +
                             " fps: the ratio " + fmt(in_fps / out_fps) +
                             " is not an integer >= 1 (use linear resampling)");
  return v.every(k);
}

int64_t resampled_length(int64_t frames, double in_fps, double out_fps) {
  check_rate(in_fps, "input fps");
  check_rate(out_fps, "output fps");
  if (frames < 0) throw InputError(InputName("frames"), "negative frame count");
  if (frames == 0) return 0;
  // Exact for whole-number rates (the usual 25, 30, 60): floor((T-1)·out/in) in integers.
  if (whole(in_fps) && whole(out_fps))
    return muldiv_floor(frames - 1, static_cast<int64_t>(out_fps), static_cast<int64_t>(in_fps)) + 1;
  const double x = static_cast<double>(frames - 1) * out_fps / in_fps;
  if (x > 1e15) throw InputError(InputName("frames"), "resampled length out of range");
  return static_cast<int64_t>(std::floor(x)) + 1;
}

VertexArray resample_fps(const VertexArray& v, double in_fps, double out_fps) {
  const int64_t L = resampled_length(v.frames, in_fps, out_fps);
  const int64_t V = v.vertices, T = v.frames;
  std::vector<float> out(static_cast<size_t>(L * V * 3));
  for (int64_t i = 0; i < L; ++i) {
    // Position in input frames of output time i / out_fps. Whole-number rates: exact rational.
    double p;
    if (whole(in_fps) && whole(out_fps)) {
      const int64_t num = i * static_cast<int64_t>(in_fps), den = static_cast<int64_t>(out_fps);
      const int64_t j = num / den;
      p = static_cast<double>(j) + static_cast<double>(num - j * den) / static_cast<double>(den);
    } else {
      p = static_cast<double>(i) * in_fps / out_fps;
    }
    p = std::min(p, static_cast<double>(T - 1));
    const int64_t j = static_cast<int64_t>(std::floor(p));
    const double a = p - static_cast<double>(j);
    const float* x0 = v.frame(j);
    float* o = out.data() + i * V * 3;
    if (a == 0.0 || j + 1 >= T) {
      std::copy_n(x0, V * 3, o);
      continue;
    }
    const float* x1 = v.frame(j + 1);
    for (int64_t c = 0; c < V * 3; ++c) {
      // np.interp's form: fp[j] + slope · (x − xp[j]), slope over one frame
      const double f0 = x0[c], f1 = x1[c];
      o[c] = static_cast<float>(f0 + (f1 - f0) * a);
    }
  }
  return VertexArray::from_vector(std::move(out), L, V);
}

io::Audio resample_audio(const io::Audio& a, int rate) { return io::resample(a, rate); }

LengthReconciliation reconcile_lengths(int64_t frames, double fps, int64_t audio_samples, int sample_rate) {
  check_rate(fps, "fps");
  if (sample_rate <= 0) throw InputError(InputName("sample rate"), "must be positive, got " + std::to_string(sample_rate));
  if (frames < 0 || audio_samples < 0) throw InputError(InputName("lengths"), "negative frame or sample count");
  LengthReconciliation r;
  r.frames = frames;
  r.fps = fps;
  r.audio_samples = audio_samples;
  r.sample_rate = sample_rate;
  if (whole(fps)) {
    const auto f = static_cast<int64_t>(fps);
    r.audio_frames = muldiv_floor(audio_samples, f, sample_rate);
    r.frames_kept = std::min(frames, r.audio_frames);
    r.samples_kept = std::min(audio_samples, muldiv_floor(r.frames_kept, sample_rate, f));
  } else {
    r.audio_frames = static_cast<int64_t>(std::floor(static_cast<double>(audio_samples) * fps / sample_rate));
    r.frames_kept = std::min(frames, r.audio_frames);
    r.samples_kept = std::min(
        audio_samples, static_cast<int64_t>(std::floor(static_cast<double>(r.frames_kept) * sample_rate / fps)));
  }
  r.frames_dropped = frames - r.frames_kept;
  r.samples_dropped = audio_samples - r.samples_kept;
  return r;
}

nlohmann::json LengthReconciliation::to_json() const {
  return {{"policy", kLengthPolicy},     {"frames", frames},
          {"fps", fps},                  {"audio_samples", audio_samples},
          {"sample_rate", sample_rate},  {"audio_frames", audio_frames},
          {"frames_kept", frames_kept},  {"frames_dropped", frames_dropped},
          {"samples_kept", samples_kept}, {"samples_dropped", samples_dropped}};
}

LengthReconciliation reconcile_sequence(Sequence& s) {
  if (s.audio.empty() || s.sample_rate <= 0) {
    LengthReconciliation r;
    r.frames = r.frames_kept = s.vertices.frames;
    r.fps = s.fps;
    r.audio_frames = 0;
    return r;
  }
  LengthReconciliation r =
      reconcile_lengths(s.vertices.frames, s.fps, static_cast<int64_t>(s.audio.size()), s.sample_rate);
  s.vertices = s.vertices.first(r.frames_kept);
  s.audio.resize(static_cast<size_t>(r.samples_kept));
  return r;
}

}  // namespace lipbench::preprocess
