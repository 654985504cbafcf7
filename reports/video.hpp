#pragma once
/// \file video.hpp
/// Side-by-side video of one sequence: ground truth | prediction | per-vertex error heat map,
/// a strip of the lip-distance curves with a cursor at the current frame under them and a title
/// line (sequence, method, metric values) above, rendered offscreen with VTK in one window (one
/// shared camera) and encoded in the same process with Debian's FFmpeg libraries (libavcodec,
/// libavformat, libswscale), the sentence's audio muxed in on the fly. Hold a HeadlessDisplay
/// while rendering (headless.hpp).
///
///   reports::SideBySideVideo v;            // aligned frames of both, faces, labels, fps, audio
///   reports::HeadlessDisplay x;
///   reports::VideoResult r = reports::render_side_by_side_video(v, "seq.mp4");
///   // r.path is "seq.mp4", or "seq.avi" (Motion JPEG) when this FFmpeg has no MPEG-4 encoder
///
/// Containers and codecs: `.mp4` is H.264 (libx264, fourcc `avc1`), else MPEG-4 Part 2 (`mp4v`),
/// with AAC audio; when neither video encoder opens, Motion JPEG in `.avi` next to the requested
/// file (same name, extension `.avi`) with 16-bit PCM audio, said in VideoResult::notes. `.avi`
/// asks for Motion JPEG directly. The audio is cut to the video's length (the aligned frames).
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace lipbench::reports {

/// Which parts of the frame are drawn (`plot video --panels`).
struct VideoPanels {
  bool gt = true, pred = true, error = true;  ///< the three mesh panels, left to right
  bool curves = true;                         ///< the lip-distance strip (needs the curves)
};

struct SideBySideVideo {
  std::vector<float> left, right;  ///< T×V×3 each, meters, frame-aligned (left: ground truth)
  int64_t frames = 0;              ///< T (≥ 1)
  int64_t vertices = 0;            ///< V
  std::vector<std::array<int32_t, 3>> faces;  ///< F triangles, indices in [0, V)
  std::string left_label = "ground truth";
  std::string right_label = "prediction";
  std::string title;       ///< the title line, e.g. "S_sentence01   ridge   lip_max 2.31 mm"
  double frames_fps = 30;  ///< rate of `left` / `right` (frame t is at t / frames_fps seconds)
  double video_fps = 30;   ///< rate of the video; frames are repeated or skipped to keep time
  int width = 1280;        ///< pixels, even, the whole frame
  int height = 640;        ///< pixels, even
  /// T×V per-vertex error ‖right − left‖ in mm (the heat-map panel); empty = no error panel.
  std::vector<float> errors;
  double error_max = 0;  ///< top of the heat map's colour scale, mm (> 0 with `errors`)
  /// Lip distance (mm) per frame of the ground truth and of the prediction (T each); empty = no strip.
  std::vector<double> curve_left, curve_right;
  VideoPanels panels;
  std::vector<float> audio;  ///< the sentence's mono samples in [-1, 1] (empty = none)
  int sample_rate = 0;       ///< of `audio`
};

struct VideoResult {
  std::string path;    ///< the file written (the requested one, or the .avi fallback)
  std::string codec;   ///< fourcc used: "avc1", "mp4v" or "MJPG"
  int64_t frames = 0;  ///< video frames written
  int64_t rendered = 0;  ///< of which rendered (the others repeat a rendered frame: --fps above the data's)
  bool audio = false;  ///< the sentence's audio was muxed in
  double audio_seconds = 0;  ///< length of the audio muxed in
  std::vector<std::string> notes;  ///< what the caller should tell the user (fallbacks, audio)
};

/// The number of video frames for `frames` data frames at `frames_fps` shown at `video_fps`:
/// ceil(frames · video_fps / frames_fps), at least 1.
inline int64_t video_frame_count(int64_t frames, double frames_fps, double video_fps) {
  const double n = std::ceil(static_cast<double>(frames) * video_fps / frames_fps - 1e-9);
  return n < 1 ? 1 : static_cast<int64_t>(n);
}

/// The sample rate the sentence's audio is muxed at: `rate` when AAC (MPEG-4 audio) has it, else
/// the next one up that it has (VOCASET's 22000 Hz → 22050 Hz); the caller resamples.
inline int video_audio_rate(int rate) {
  constexpr int kAac[] = {7350, 8000, 11025, 12000, 16000, 22050, 24000, 32000, 44100, 48000, 64000, 88200, 96000};
  for (int r : kAac)
    if (r >= rate) return r;
  return 96000;
}

/// Renders and writes the video atomically (a partial file is never left behind).
/// \throw InputError for bad input (sizes, faces, non-finite vertices, odd size, extension other
///        than .mp4 / .avi, no panel), IOError when it cannot be written, DisplayError / InputError
///        from the rendering plugin (render_plugin.hpp), Interrupted on Ctrl-C
VideoResult render_side_by_side_video(const SideBySideVideo& v, const std::string& out_path);

}  // namespace lipbench::reports
