#pragma once
/// \file video.hpp
/// Side-by-side video of ground truth and prediction for one sequence: each frame renders both
/// meshes with VTK (offscreen, same camera, labelled), frames are encoded with OpenCV's
/// cv::VideoWriter, and the sentence's audio is muxed in with an `ffmpeg` binary when there is
/// one on PATH. Hold a HeadlessDisplay while rendering (headless.hpp).
///
///   reports::SideBySideVideo v;            // aligned frames of both, faces, labels, fps
///   reports::HeadlessDisplay x;
///   reports::VideoResult r = reports::render_side_by_side_video(v, "seq.mp4");
///   // r.path is "seq.mp4", or "seq.avi" (Motion JPEG) when this OpenCV has no MPEG-4 encoder
///
/// Containers and codecs: `.mp4` is written with the MPEG-4 Part 2 encoder (fourcc `mp4v`), else
/// H.264 (`avc1`); when neither opens, the fallback is Motion JPEG in `.avi` next to the requested
/// file (same name, extension `.avi`), said on stderr. `.avi` asks for Motion JPEG directly.
/// Audio: `ffmpeg -i video -i audio.wav -c:v copy -c:a aac` (`pcm_s16le` in .avi), cut to the
/// shorter stream; without ffmpeg the video has no sound and VideoResult::notes says so.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace lipbench::reports {

struct SideBySideVideo {
  std::vector<float> left, right;  ///< T×V×3 each, meters, frame-aligned (left: ground truth)
  int64_t frames = 0;              ///< T (≥ 1)
  int64_t vertices = 0;            ///< V
  std::vector<std::array<int32_t, 3>> faces;  ///< F triangles, indices in [0, V)
  std::string left_label = "ground truth";
  std::string right_label = "prediction";
  std::string title;      ///< shown under the meshes with the time, e.g. the sequence id
  double frames_fps = 30;  ///< rate of `left` / `right` (frame t is at t / frames_fps seconds)
  double video_fps = 30;   ///< rate of the video; frames are repeated or skipped to keep time
  int width = 1280;        ///< pixels, even, both halves side by side
  int height = 640;        ///< pixels, even
  std::string audio_wav;   ///< a wav of the sentence to mux in ("" = none)
};

struct VideoResult {
  std::string path;    ///< the file written (the requested one, or the .avi fallback)
  std::string codec;   ///< fourcc used: "mp4v", "avc1" or "MJPG"
  int64_t frames = 0;  ///< video frames written
  bool audio = false;  ///< the sentence's audio was muxed in
  std::vector<std::string> notes;  ///< what the caller should tell the user (fallbacks, no ffmpeg)
};

/// Renders and writes the video atomically (a partial file is never left behind).
/// \throw InputError for bad input (sizes, faces, non-finite vertices, odd size, extension other
///        than .mp4 / .avi), IOError when it cannot be written, DisplayError / InputError from the
///        rendering plugin (render_plugin.hpp), Interrupted on Ctrl-C
VideoResult render_side_by_side_video(const SideBySideVideo& v, const std::string& out_path);

}  // namespace lipbench::reports
