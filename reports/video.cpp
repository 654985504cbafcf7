#include "reports/video.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/signals.hpp"
#include "reports/render_plugin.hpp"

namespace lipbench::reports {
namespace {

namespace fs = std::filesystem;

void validate(const SideBySideVideo& v, const std::string& out) {
  if (v.frames <= 0) throw InputError(out, "the video needs at least one frame");
  if (v.vertices <= 0) throw InputError(out, "the video needs vertices");
  const size_t n = static_cast<size_t>(v.frames) * static_cast<size_t>(v.vertices) * 3;
  if (v.left.size() != n || v.right.size() != n)
    throw InputError(out, "the video has " + std::to_string(v.left.size()) + " and " + std::to_string(v.right.size()) +
                              " floats for " + std::to_string(v.frames) + " frames of " + std::to_string(v.vertices) +
                              " vertices (expected " + std::to_string(n) + " each)");
  if (v.faces.empty()) throw InputError(out, "the video needs the mesh faces (none in the data): pass " + option_ref("mesh"));
  for (size_t f = 0; f < v.faces.size(); ++f)
    for (int32_t i : v.faces[f])
      if (i < 0 || i >= v.vertices)
        throw InputError(out, "face " + std::to_string(f) + " has vertex index " + std::to_string(i) + " outside [0, " +
                                  std::to_string(v.vertices) + ")");
  for (const std::vector<float>* x : {&v.left, &v.right})
    for (size_t i = 0; i < x->size(); ++i)
      if (!std::isfinite((*x)[i]))
        throw InputError(out, std::string("non-finite vertex in the ") + (x == &v.left ? v.left_label : v.right_label) +
                                  " at frame " + std::to_string(i / (static_cast<size_t>(v.vertices) * 3)));
  if (v.width < 64 || v.height < 64 || v.width > 7680 || v.height > 4320 || v.width % 2 || v.height % 2)
    throw OptionError("size", std::to_string(v.width) + "x" + std::to_string(v.height) +
                                   ": width and height must be even and within 64x64 .. 7680x4320");
  for (double f : {v.frames_fps, v.video_fps})
    if (!std::isfinite(f) || f <= 0 || f > 1000) throw OptionError("fps", "frame rate must be in (0, 1000]");
  const VideoPanels& p = v.panels;
  if (!p.gt && !p.pred && !p.error) throw OptionError("panels", "choose at least one of gt, pred, error");
  const size_t tv = static_cast<size_t>(v.frames) * static_cast<size_t>(v.vertices);
  if (p.error && v.errors.size() != tv)
    throw InputError(out, "the error panel needs " + std::to_string(tv) + " per-vertex errors, got " +
                              std::to_string(v.errors.size()));
  if (p.error && (!std::isfinite(v.error_max) || v.error_max <= 0))
    throw OptionError("range_max", "the top of the error colour scale must be a positive number of mm");
  if (p.curves && (v.curve_left.size() != static_cast<size_t>(v.frames) ||
                   v.curve_right.size() != static_cast<size_t>(v.frames)))
    throw InputError(out, "the lip-distance strip needs " + std::to_string(v.frames) + " values per curve, got " +
                              std::to_string(v.curve_left.size()) + " and " + std::to_string(v.curve_right.size()));
  if (p.curves)
    for (const std::vector<double>* c : {&v.curve_left, &v.curve_right})
      for (double x : *c)
        if (!std::isfinite(x)) throw InputError(out, "non-finite lip distance in the curves");
  if (!v.audio.empty() && (v.sample_rate < 1000 || v.sample_rate > 384000))
    throw InputError(out, "audio sample rate " + std::to_string(v.sample_rate) + " Hz is outside 1000 .. 384000");
}

std::string lower_extension(const std::string& p) {
  std::string e = fs::path(p).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

bool cancelled() { return interrupted(); }

/// Encodes into `out`'s temporary path (via an intermediate file with `ext`, which the muxer
/// needs to pick the container) with the first codec that opens; false when none did.
bool encode(const plugin::Api& api, const SideBySideVideo& v, AtomicFile& out, const std::string& ext,
            const std::vector<std::string>& codecs, VideoResult& r) {
  const std::string work = out.temp_path() + ext;
  struct RemoveAtExit {
    std::string path;
    ~RemoveAtExit() {
      std::error_code ec;
      fs::remove(path, ec);
    }
  } guard{work};
  plugin::Failure fail;
  plugin::VideoOutput o;
  api.draw_video(v, work, codecs, &cancelled, o, fail);
  if (fail.file == work) fail.file = out.final_path();  // errors name the file the user asked for
  check_interrupted();
  plugin::rethrow(fail);
  if (o.codec.empty()) return false;
  std::error_code ec;
  if (!fs::exists(work, ec) || fs::file_size(work, ec) == 0)
    throw IOError(out.final_path(), "the video encoder wrote nothing (codec " + o.codec + ")");
  r.codec = o.codec;
  r.frames = o.frames;
  r.rendered = o.rendered;
  r.audio = o.audio;
  r.audio_seconds = o.audio_seconds;
  if (!o.audio_note.empty()) r.notes.push_back(o.audio_note + ": " + out.final_path() + " has no sound");
  fs::rename(work, out.temp_path(), ec);
  if (ec) throw IOError(out.final_path(), "cannot move the encoded video into place: " + ec.message());
  return true;
}

}  // namespace

VideoResult render_side_by_side_video(const SideBySideVideo& v, const std::string& out_path) {
  const std::string ext = lower_extension(out_path);
  if (ext != ".mp4" && ext != ".avi") throw InputError(out_path, "video output must end in .mp4 or .avi");
  validate(v, out_path);
  const plugin::Api& api = plugin::api();  // before any file is created

  VideoResult r;
  if (ext == ".mp4") {
    // LIPBENCH_VIDEO_NO_MP4=1 pretends the MPEG-4 encoders are missing, LIPBENCH_VIDEO_NO_H264=1
    // that libx264 is (tests the fallbacks).
    auto env_on = [](const char* name) {
      const char* e = std::getenv(name);
      return e && *e && std::string(e) != "0";
    };
    const bool skip = env_on("LIPBENCH_VIDEO_NO_MP4");
    const std::vector<std::string> codecs =
        env_on("LIPBENCH_VIDEO_NO_H264") ? std::vector<std::string>{"mp4v"} : std::vector<std::string>{"avc1", "mp4v"};
    AtomicFile out(out_path);
    if (!skip && encode(api, v, out, ext, codecs, r)) {
      out.commit();
      r.path = out_path;
      return r;
    }
    r.notes.push_back("no MPEG-4 video encoder (avc1, mp4v) in this FFmpeg: writing Motion JPEG (.avi) instead");
  }
  const std::string avi = fs::path(out_path).replace_extension(".avi").string();
  AtomicFile out(avi);
  if (!encode(api, v, out, ".avi", {"MJPG"}, r))
    throw IOError(avi, "FFmpeg could not open a video encoder (tried " + std::string(ext == ".mp4" ? "avc1, mp4v, " : "") +
                           "MJPG)");
  out.commit();
  r.path = avi;
  return r;
}

}  // namespace lipbench::reports
