#include "baselines/features.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/core.hpp>
#include <vector>

#include "core/error.hpp"
#include "io/audio.hpp"

namespace lipbench::baselines {

void FeatureConfig::check() const {
  const std::string w = "feature config";
  if (sample_rate <= 0 || n_fft <= 0 || win_length <= 0 || hop_length <= 0 || n_mels <= 0)
    throw InputError(w, "sample_rate, n_fft, win_length, hop_length and n_mels must be positive");
  if (win_length > n_fft) throw InputError(w, "win_length exceeds n_fft");
  if (n_fft > (1 << 16) || n_mels > 1024) throw InputError(w, "n_fft ≤ 65536 and n_mels ≤ 1024 required");
  if (!(fmin >= 0) || !(fmax > fmin) || fmax > sample_rate / 2.0 + 1e-9)
    throw InputError(w, "need 0 ≤ fmin < fmax ≤ sample_rate/2");
  if (!(log_floor > 0)) throw InputError(w, "log_floor must be positive");
}

double hz_to_mel(double hz) noexcept { return 2595.0 * std::log10(1.0 + hz / 700.0); }
double mel_to_hz(double mel) noexcept { return 700.0 * (std::pow(10.0, mel / 2595.0) - 1.0); }

FeatureMatrix log_mel(const float* samples, size_t n, const FeatureConfig& c) {
  c.check();
  const int nfft = c.n_fft, nbins = c.n_fft / 2 + 1;
  const int64_t frames = 1 + static_cast<int64_t>(n / static_cast<size_t>(c.hop_length));
  // Periodic Hann window, centred inside the n_fft frame (as librosa / torch.stft do).
  std::vector<float> window(static_cast<size_t>(nfft), 0.0f);
  const int off = (nfft - c.win_length) / 2;
  for (int i = 0; i < c.win_length; ++i)
    window[static_cast<size_t>(off + i)] =
        static_cast<float>(0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * i / static_cast<double>(c.win_length)));
  // Filterbank: n_mels × nbins triangles (peak 1) in Hz between mel-spaced points.
  std::vector<double> edges(static_cast<size_t>(c.n_mels + 2));
  const double m0 = hz_to_mel(c.fmin), m1 = hz_to_mel(c.fmax);
  for (int i = 0; i < c.n_mels + 2; ++i) edges[static_cast<size_t>(i)] = mel_to_hz(m0 + (m1 - m0) * i / (c.n_mels + 1));
  Eigen::MatrixXd fb = Eigen::MatrixXd::Zero(c.n_mels, nbins);
  for (int m = 0; m < c.n_mels; ++m) {
    const double lo = edges[static_cast<size_t>(m)], mid = edges[static_cast<size_t>(m + 1)],
                 hi = edges[static_cast<size_t>(m + 2)];
    for (int k = 0; k < nbins; ++k) {
      const double f = k * double(c.sample_rate) / nfft;
      double w = 0;
      if (f > lo && f <= mid) w = (f - lo) / (mid - lo);
      else if (f > mid && f < hi) w = (hi - f) / (hi - mid);
      fb(m, k) = w;
    }
  }
  // All frames in one matrix; cv::dft transforms each row (DFT_ROWS) into a full complex spectrum.
  cv::Mat in(static_cast<int>(frames), nfft, CV_32F, cv::Scalar(0));
  const int64_t half = nfft / 2;
  for (int64_t t = 0; t < frames; ++t) {
    float* row = in.ptr<float>(static_cast<int>(t));
    const int64_t start = t * c.hop_length - half;
    for (int i = 0; i < nfft; ++i) {
      const int64_t s = start + i;
      if (s >= 0 && s < static_cast<int64_t>(n)) row[i] = samples[s] * window[static_cast<size_t>(i)];
    }
  }
  cv::Mat spec;
  cv::dft(in, spec, cv::DFT_ROWS | cv::DFT_COMPLEX_OUTPUT);
  FeatureMatrix out(frames, c.n_mels);
  Eigen::VectorXd power(nbins);
  for (int64_t t = 0; t < frames; ++t) {
    const float* z = spec.ptr<float>(static_cast<int>(t));  // interleaved re, im
    for (int k = 0; k < nbins; ++k) {
      const double re = z[2 * k], im = z[2 * k + 1];
      power[k] = re * re + im * im;
    }
    const Eigen::VectorXd e = fb * power;
    for (int m = 0; m < c.n_mels; ++m) out(t, m) = static_cast<float>(std::log(e[m] + c.log_floor));
  }
  return out;
}

FeatureMatrix resample_frames(const FeatureMatrix& in, double in_rate, double out_rate, int64_t out_frames) {
  if (in.rows() == 0) throw InputError("features", "no feature frames to resample");
  if (!(in_rate > 0) || !(out_rate > 0)) throw InputError("features", "frame rates must be positive");
  FeatureMatrix out(std::max<int64_t>(out_frames, 0), in.cols());
  const int64_t last = in.rows() - 1;
  for (int64_t t = 0; t < out.rows(); ++t) {
    const double pos = double(t) * in_rate / out_rate;
    const int64_t i0 = std::min<int64_t>(static_cast<int64_t>(std::floor(pos)), last);
    const int64_t i1 = std::min<int64_t>(i0 + 1, last);
    const float a = static_cast<float>(std::clamp(pos - static_cast<double>(i0), 0.0, 1.0));
    out.row(t) = (1.0f - a) * in.row(i0) + a * in.row(i1);
  }
  return out;
}

FeatureMatrix stack_context(const FeatureMatrix& f, int n) {
  const int64_t T = f.rows(), D = f.cols(), W = 2 * int64_t(n) + 1;
  FeatureMatrix out(T, W * D);
  for (int64_t t = 0; t < T; ++t)
    for (int64_t k = 0; k < W; ++k) {
      const int64_t s = std::clamp<int64_t>(t + k - n, 0, T - 1);
      out.block(t, k * D, 1, D) = f.row(s);
    }
  return out;
}

int64_t frames_from_audio(const Sequence& seq, double fps) {
  if (seq.audio.empty() || seq.sample_rate <= 0) return 0;
  return static_cast<int64_t>(std::llround(double(seq.audio.size()) / seq.sample_rate * fps));
}

FeatureMatrix sequence_features(const Sequence& seq, const FeatureConfig& c, double fps, int64_t frames) {
  if (seq.audio.empty() || seq.sample_rate <= 0)
    throw InputError(seq.source, "sequence '" + seq.id + "' has no audio (audio features need it)");
  io::Audio a;
  a.samples = seq.audio;
  a.sample_rate = seq.sample_rate;
  io::Audio r = io::resample(a, c.sample_rate);
  FeatureMatrix m = log_mel(r.samples.data(), r.samples.size(), c);
  if (c.cmn) m.rowwise() -= m.colwise().mean();
  return resample_frames(m, c.frame_rate(), fps, frames);
}

}  // namespace lipbench::baselines
