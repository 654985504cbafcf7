#include "reports/video.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/signals.hpp"
#include "reports/headless.hpp"
#include "reports/render_plugin.hpp"

extern char** environ;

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
}

std::string lower_extension(const std::string& p) {
  std::string e = fs::path(p).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

/// Removes a file at scope exit (the encoder's intermediate file, which needs a real extension
/// and so cannot be an AtomicFile temporary itself).
struct RemoveAtExit {
  std::string path;
  ~RemoveAtExit() {
    std::error_code ec;
    fs::remove(path, ec);
  }
};

bool cancelled() { return interrupted(); }

/// Encodes into `out`'s temporary path (via an intermediate file with `ext`) with the first codec
/// that opens; false when none did. Muxes `wav` when ffmpeg is given.
bool encode(const plugin::Api& api, const SideBySideVideo& v, AtomicFile& out, const std::string& ext,
            const std::vector<std::string>& codecs, VideoResult& r) {
  RemoveAtExit work{out.temp_path() + ext};
  plugin::Failure fail;
  std::string used;
  int64_t frames = 0;
  api.draw_video(v, work.path, codecs, &cancelled, used, frames, fail);
  plugin::rethrow(fail);
  if (used.empty()) return false;
  std::error_code ec;
  if (!fs::exists(work.path, ec) || fs::file_size(work.path, ec) == 0)
    throw IOError(out.final_path(), "the video encoder wrote nothing (codec " + used + ")");
  r.codec = used;
  r.frames = frames;

  const std::string ffmpeg = v.audio_wav.empty() ? "" : find_on_path("ffmpeg");
  if (!v.audio_wav.empty() && ffmpeg.empty())
    r.notes.push_back("ffmpeg not found on PATH: " + out.final_path() +
                      " has no sound (install ffmpeg to mux the sentence's audio)");
  if (!ffmpeg.empty()) {
    const bool avi = ext == ".avi";
    std::vector<std::string> args = {ffmpeg, "-nostdin", "-y", "-loglevel", "error", "-i", work.path, "-i", v.audio_wav,
                                     "-map", "0:v:0", "-map", "1:a:0", "-c:v", "copy", "-c:a", avi ? "pcm_s16le" : "aac",
                                     "-shortest", "-f", avi ? "avi" : "mp4", out.temp_path()};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    pid_t pid = -1;
    const int rc = posix_spawn(&pid, ffmpeg.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    int status = -1;
    if (rc == 0)
      while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
      }
    check_interrupted();
    if (rc == 0 && WIFEXITED(status) && WEXITSTATUS(status) == 0 && fs::file_size(out.temp_path(), ec) > 0 && !ec) {
      r.audio = true;
      return true;
    }
    r.notes.push_back("ffmpeg could not mux the audio (" +
                      (rc != 0 ? std::string("cannot start: ") + std::strerror(rc)
                               : "exit status " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1)) +
                      "): " + out.final_path() + " has no sound");
  }
  fs::rename(work.path, out.temp_path(), ec);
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
    // LIPBENCH_VIDEO_NO_MP4=1 pretends the MPEG-4 encoders are missing (tests the fallback).
    const char* no_mp4 = std::getenv("LIPBENCH_VIDEO_NO_MP4");
    const bool skip = no_mp4 && *no_mp4 && std::string(no_mp4) != "0";
    AtomicFile out(out_path);
    if (!skip && encode(api, v, out, ext, {"mp4v", "avc1"}, r)) {
      out.commit();
      r.path = out_path;
      return r;
    }
    r.notes.push_back("no MPEG-4 video encoder (mp4v, avc1) in this OpenCV build: writing Motion JPEG (.avi) instead");
  }
  const std::string avi = fs::path(out_path).replace_extension(".avi").string();
  AtomicFile out(avi);
  if (!encode(api, v, out, ".avi", {"MJPG"}, r))
    throw IOError(avi, "OpenCV could not open a video writer (tried " + std::string(ext == ".mp4" ? "mp4v, avc1, " : "") +
                           "MJPG)");
  out.commit();
  r.path = avi;
  return r;
}

}  // namespace lipbench::reports
