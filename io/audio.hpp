#pragma once
/// \file audio.hpp
/// Audio through libsndfile (wav, flac, ogg...), mixed to mono, resampled with libsamplerate
/// (SRC_SINC_BEST_QUALITY).
///
///   Audio a = read_audio("x.wav");                 // mono float in [-1, 1], a.sample_rate
///   Audio b = resample(a, 16000);
///   write_wav_pcm16("y.wav", b);                   // atomic
///
/// \note Sample conventions: k-bit PCM integers map to float by k / 2^(k-1) (int16 by 1/32768, as
///       libsndfile and VOCASET's raw_audio_fixed.pkl users do; 8-bit wav is unsigned, 128 = 0).
///       write_wav_pcm16 uses the inverse, round(x · 32768) clipped to [-32768, 32767], so a
///       PCM16 file read and written again is bit-identical.
/// \note A wav whose header claims more data than the file holds (an interrupted download) is
///       accepted: libsndfile clamps the frame count to the bytes present and read_audio returns
///       those frames. Files with no frames at all are rejected by read_audio.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace lipbench::io {

struct Audio {
  std::vector<float> samples;  ///< mono, nominally in [-1, 1]
  int sample_rate = 0;         ///< Hz
  double duration() const noexcept { return sample_rate > 0 ? double(samples.size()) / sample_rate : 0.0; }
};

/// Information without decoding.
struct AudioInfo {
  int sample_rate = 0;       ///< Hz
  int channels = 0;
  int64_t frames = 0;        ///< samples per channel
  std::string format;        ///< libsndfile's names, e.g. "WAV (Microsoft), Signed 16 bit PCM"
};

/// Largest channel count accepted (libsndfile's own limit is 1024; anything above is a lying header).
inline constexpr int kMaxAudioChannels = 1024;

/// \throw InputError(path, ...) when missing or not a regular file; FormatError(path, reason) when
///        libsndfile cannot read it (empty, garbage, truncated header; the reason is sf_strerror's)
///        or the header is absurd (channels outside 1..kMaxAudioChannels, rate ≤ 0).
AudioInfo audio_info(const std::string& path);
/// Reads and mixes all channels to mono (mean of the channels, computed in double).
/// \throw as audio_info; FormatError when the file holds no frames or decoding fails.
Audio read_audio(const std::string& path);
/// Resamples to `rate` Hz with libsamplerate's best sinc, block by block (long inputs are fine).
/// The output has exactly round(n · rate / in.sample_rate) samples; an exact copy when the rates
/// match. \throw InputError when a rate is ≤ 0 or the ratio is outside libsamplerate's [1/256, 256].
Audio resample(const Audio& in, int rate);
/// `samples` at `from` Hz as `to` Hz (a copy when the rates match). \throw as resample
std::vector<float> resample_samples(const std::vector<float>& samples, int from, int to);
/// int16 samples (as in VOCASET's raw_audio_fixed.pkl) → float by 1/32768.
std::vector<float> int16_to_float(const int16_t* p, size_t n);
/// Writes 16-bit PCM mono wav: round(x · 32768) clipped to [-32768, 32767], atomically (a failed
/// write leaves no file). \throw InputError for rate ≤ 0 or a NaN sample; IOError when writing fails.
void write_wav_pcm16(const std::string& path, const Audio& a);
/// Writes 32-bit float mono wav (values unchanged), atomically. \throw as write_wav_pcm16.
void write_wav_float(const std::string& path, const Audio& a);

}  // namespace lipbench::io
