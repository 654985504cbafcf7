#pragma once
/// \file features.hpp
/// Audio features of the baselines: log-mel filterbank energies (FFT by OpenCV's cv::dft),
/// resampled from the 100 Hz feature rate to the 30 fps motion rate, and stacked over a context.
///
///   FeatureConfig c;                                   // 80 bands, 25 ms / 10 ms at 16 kHz
///   FeatureMatrix m = log_mel(samples16k.data(), samples16k.size(), c);   // frames × 80
///   FeatureMatrix f30 = resample_frames(m, c.frame_rate(), 30.0, T);      // T × 80
///   FeatureMatrix x = stack_context(f30, 5);                              // T × 880
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/dataset_model.hpp"

namespace lipbench::baselines {

/// Row-major float matrix: one row per frame.
using FeatureMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct FeatureConfig {
  int sample_rate = 16000;  ///< Hz; audio is resampled to it (io::resample) first
  int n_fft = 512;          ///< FFT length (window zero-padded to it)
  int win_length = 400;     ///< samples (25 ms), periodic Hann window
  int hop_length = 160;     ///< samples (10 ms) → 100 Hz feature rate
  int n_mels = 80;          ///< triangular bands, equally spaced on the HTK mel scale
  double fmin = 0;          ///< Hz, lower edge of the first band
  double fmax = 8000;       ///< Hz, upper edge of the last band (≤ sample_rate / 2)
  double log_floor = 1e-6;  ///< log(energy + log_floor)
  bool cmn = true;          ///< subtract each sequence's mean log-mel per band (speaker normalisation)
  double frame_rate() const noexcept { return double(sample_rate) / hop_length; }
  /// \throw InputError("feature config", ...) for inconsistent values
  void check() const;
};

/// HTK mel scale: 2595·log10(1 + f/700) and its inverse.
double hz_to_mel(double hz) noexcept;
double mel_to_hz(double mel) noexcept;

/// Log-mel filterbank energies.
/// @param samples  n mono samples at c.sample_rate, nominally in [-1, 1]
/// @return  (1 + n / hop) × n_mels; frame i is centred on sample i·hop (the signal is zero-padded
///          by n_fft/2 on both sides), value ln(Σ_k w_mk |X_k|² + log_floor)
/// \note Band m (0-based) is a triangle over the FFT bin frequencies k·sr/n_fft rising from
///       mel_to_hz(p_m) to its peak at mel_to_hz(p_{m+1}) and falling to mel_to_hz(p_{m+2}), where
///       p_0..p_{n_mels+1} are equally spaced from hz_to_mel(fmin) to hz_to_mel(fmax); peak weight 1.
FeatureMatrix log_mel(const float* samples, size_t n, const FeatureConfig& c);

/// Linear interpolation of frame rows from `in_rate` to `out_rate` (frame t sits at t / rate
/// seconds); times past the last input frame take the last frame.
/// \throw InputError if `in` has no rows or a rate is ≤ 0
FeatureMatrix resample_frames(const FeatureMatrix& in, double in_rate, double out_rate, int64_t out_frames);

/// Row t = [f(t−n), …, f(t), …, f(t+n)] with indices clamped to [0, T−1]: T × (2n+1)·D.
FeatureMatrix stack_context(const FeatureMatrix& f, int n);

/// The feature rows of a sequence at the 30 fps motion rate: resample the audio to
/// c.sample_rate, log_mel, optional per-sequence mean subtraction, resample_frames to `fps`.
/// @param frames  number of motion frames wanted
/// \throw InputError(seq.source, "sequence '<id>' has no audio") when the audio is absent
FeatureMatrix sequence_features(const Sequence& seq, const FeatureConfig& c, double fps, int64_t frames);

/// Motion frames at `fps` for a sequence's audio: round(duration · fps).
int64_t frames_from_audio(const Sequence& seq, double fps);

}  // namespace lipbench::baselines
