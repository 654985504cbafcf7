#pragma once
/// \file video_encode.hpp
/// The encoding half of the video (built into the rendering plugin, render_plugin.hpp): RGB frames
/// in, one .mp4 (H.264 or MPEG-4 Part 2 + AAC) or .avi (Motion JPEG + 16-bit PCM) out, written
/// with Debian's libavformat / libavcodec / libswscale in the same process and in one pass: the
/// audio is encoded and interleaved with the frames as they come, no second file, no ffmpeg binary.
///
///   detail::VideoEncoder e;
///   if (!e.open("v.mp4", {"avc1", "mp4v"}, 1280, 640, 30.0)) ...;   // no encoder of these: fall back
///   e.set_audio(samples.data(), samples.size(), 22050, /*max_seconds=*/T / 30.0);  // before the first frame
///   for (...) e.add_frame(rgb_bottom_up);                              // W·H·3 bytes, rows bottom-up
///   e.finish();
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace lipbench::reports::detail {

class VideoEncoder {
 public:
  VideoEncoder();
  ~VideoEncoder();
  VideoEncoder(const VideoEncoder&) = delete;
  VideoEncoder& operator=(const VideoEncoder&) = delete;

  /// Opens `file` (container from its extension, .mp4 or .avi) with the first fourcc of `codecs`
  /// ("avc1" H.264, "mp4v" MPEG-4 Part 2, "MJPG" Motion JPEG) whose encoder this FFmpeg has and
  /// opens. \return the fourcc, or "" when none opened (nothing written)
  /// \throw IOError naming `file` when the container cannot be set up or the file cannot be created
  std::string open(const std::string& file, const std::vector<std::string>& codecs, int width, int height, double fps);

  /// Adds the sentence's mono audio, cut to `max_seconds`; call after open(), before add_frame().
  /// \return "" when the audio stream was added, else why not (the video is still written, silent)
  std::string set_audio(const float* samples, size_t n, int sample_rate, double max_seconds);

  /// Encodes one frame: `rgb` is width·height·3 bytes, RGB, rows bottom-up (OpenGL's order).
  /// The audio up to the frame's end time is interleaved. \throw IOError
  void add_frame(const unsigned char* rgb);

  /// Flushes both encoders and writes the trailer. \throw IOError
  void finish();

  double audio_seconds() const noexcept;  ///< length of the audio written (0 without)

 private:
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace lipbench::reports::detail
