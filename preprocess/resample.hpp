#pragma once
/// \file resample.hpp
/// Frame-rate conversion of vertex sequences, audio resampling to the rate an encoder wants, and
/// the reconciliation of audio and vertex lengths.
///
///   VertexArray g30 = stride_fps(g60, 60, 30);          // the field's G[::2]: a view, exact
///   VertexArray p30 = resample_fps(p25, 25, 30);        // linear interpolation in time (owned)
///   io::Audio a16 = resample_audio(a22, 16000);         // libsamplerate, best sinc
///   LengthReconciliation r = reconcile_lengths(T, 60, audio.size(), 22050);
///   // keep r.frames_kept frames and r.samples_kept samples; r.to_json() records what was dropped
///
/// \note Which conversion: `stride_fps` for integer ratios (60 → 30, 60 → 20): it is what every
/// VOCASET method does (`[::2]`), exact, and a view without copying. `resample_fps` for the rest
/// (25 ↔ 30, 30 → 60): output frame i is the input sampled at time i / out_fps, i.e. at input
/// position p = i · in_fps / out_fps, linearly interpolated between frames floor(p) and floor(p)+1
/// (np.interp on every coordinate with xp = arange(T) / in_fps, x = arange(L) / out_fps).
/// The output length is L = floor((T − 1) · out_fps / in_fps) + 1 (T ≥ 1): the last output frame
/// is the last one whose time lies within the input's span [0, (T − 1) / in_fps], so nothing is
/// extrapolated; positions are clamped to T − 1 against rounding.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "core/dataset_model.hpp"
#include "core/vertex_array.hpp"
#include "io/audio.hpp"

namespace lipbench::preprocess {

/// The frame step k = in_fps / out_fps when it is an integer ≥ 1 (within 1e-9 relative), else 0.
int64_t integer_fps_ratio(double in_fps, double out_fps) noexcept;

/// Every k-th frame from frame 0 (k = in_fps / out_fps), as a view: ceil(T / k) frames.
/// @param v  T×V×3 vertices at `in_fps`
/// \throw InputError when a rate is not positive/finite or the ratio is not an integer ≥ 1
///        (the message says to use resample_fps).
VertexArray stride_fps(const VertexArray& v, double in_fps, double out_fps);

/// Frames after resample_fps: floor((T − 1) · out_fps / in_fps) + 1, 0 for T = 0.
/// \throw InputError when a rate is not positive/finite or T < 0.
int64_t resampled_length(int64_t frames, double in_fps, double out_fps);

/// Linear interpolation in time (see the file note), computed in double, rounded to float.
/// @param v  T×V×3 vertices at `in_fps`
/// @return   L×V×3 at `out_fps` (owned, contiguous); L = resampled_length(T, in_fps, out_fps)
/// \throw InputError when a rate is not positive/finite.
VertexArray resample_fps(const VertexArray& v, double in_fps, double out_fps);

/// Audio at `rate` Hz (default 16 kHz, what wav2vec2-style encoders take) through io::resample
/// (libsamplerate SRC_SINC_BEST_QUALITY): round(n · rate / in_rate) samples; a copy when equal.
/// \throw InputError when a rate is not positive or the ratio is outside [1/256, 256].
io::Audio resample_audio(const io::Audio& a, int rate = 16000);

/// How many vertex frames and audio samples a sequence keeps when its audio and vertices
/// disagree in length.
/// \note Policy (as VOCA's maintainers do: min of the vertex frames and the audio's frames):
///   audio_frames   = floor(audio_samples · fps / sample_rate)  (whole frames the audio covers)
///   frames_kept    = min(frames, audio_frames)
///   samples_kept   = min(audio_samples, floor(frames_kept · sample_rate / fps))
/// i.e. vertex frames without audio under them are dropped from the end, and audio beyond the
/// kept frames' span [0, frames_kept / fps) is dropped from the end. Integer arithmetic when
/// `fps` is a whole number (exact), double otherwise.
struct LengthReconciliation {
  int64_t frames = 0;           ///< vertex frames given
  double fps = 0;
  int64_t audio_samples = 0;    ///< audio samples given
  int sample_rate = 0;          ///< Hz
  int64_t audio_frames = 0;     ///< floor(audio_samples · fps / sample_rate)
  int64_t frames_kept = 0;
  int64_t frames_dropped = 0;   ///< frames − frames_kept
  int64_t samples_kept = 0;
  int64_t samples_dropped = 0;  ///< audio_samples − samples_kept
  /// {"policy": "...", "frames": ..., "frames_kept": ..., "frames_dropped": ..., ...}
  nlohmann::json to_json() const;
};

/// The policy string recorded in to_json().
extern const char* const kLengthPolicy;

/// \throw InputError for fps or sample_rate ≤ 0 (or not finite), negative counts.
LengthReconciliation reconcile_lengths(int64_t frames, double fps, int64_t audio_samples, int sample_rate);

/// Applies reconcile_lengths to a sequence that has audio: trims `s.vertices` (a view of the first
/// frames) and `s.audio` in place. A sequence without audio is left as it is (all kept).
/// \throw as reconcile_lengths.
LengthReconciliation reconcile_sequence(Sequence& s);

}  // namespace lipbench::preprocess
