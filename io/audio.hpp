#pragma once
/// \file audio.hpp
/// Audio through libsndfile (wav, flac, ogg...), mixed to mono, resampled with libsamplerate
/// (SRC_SINC_BEST_QUALITY).
///
///   Audio a = read_audio("x.wav");                 // mono float in [-1, 1], a.sample_rate
///   Audio b = resample(a, 16000);
///   write_wav_pcm16("y.wav", b);                   // atomic
#include <cstdint>
#include <string>
#include <vector>

namespace lipbench::io {

struct Audio {
  std::vector<float> samples;  ///< mono
  int sample_rate = 0;         ///< Hz
  double duration() const noexcept { return sample_rate > 0 ? double(samples.size()) / sample_rate : 0.0; }
};

/// Information without decoding.
struct AudioInfo {
  int sample_rate = 0;
  int channels = 0;
  int64_t frames = 0;        ///< samples per channel
  std::string format;        ///< e.g. "WAV PCM 16"
};

/// \throw InputError(path, ...) when missing or not audio libsndfile can read.
AudioInfo audio_info(const std::string& path);
/// Reads and mixes all channels to mono (mean).
Audio read_audio(const std::string& path);
/// Resamples to `rate` Hz (best-quality sinc); a no-op copy when the rate matches.
Audio resample(const Audio& in, int rate);
/// int16 samples (as in VOCASET's raw_audio_fixed.pkl) → float by 1/32768.
std::vector<float> int16_to_float(const int16_t* p, size_t n);
/// Writes 16-bit PCM wav (clipped to [-1, 1]), atomically. \throw IOError
void write_wav_pcm16(const std::string& path, const Audio& a);
/// Writes 32-bit float wav, atomically.
void write_wav_float(const std::string& path, const Audio& a);

}  // namespace lipbench::io
