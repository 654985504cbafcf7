#pragma once
/// \file render_plugin.hpp
/// The boundary between lipbench and its rendering plugin `liblipbench_render.so` (internal, not
/// a public API). Everything that needs VTK (and its ~100 shared libraries: OpenGL, MPI, ...)
/// lives in the plugin, which is loaded with dlopen the first time something is drawn, so that
/// commands that draw nothing (`eval`, `inspect`, ...) start without loading any of it.
///
/// The plugin only draws into temporary files it is handed; validation of the inputs, atomic
/// file handling and errors-as-exceptions stay on lipbench's side. No exception crosses the
/// boundary: a failure comes back as a `Failure` and is rethrown as the matching lipbench error.
///
/// Plugin lookup (first that exists): $LIPBENCH_RENDER_PLUGIN (only this one when set),
/// <dir of the executable>/../lib/liblipbench_render.so, <dir of the executable>/liblipbench_render.so,
/// the build tree's copy.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "reports/heatmap.hpp"
#include "reports/video.hpp"
#include "reports/plot.hpp"

namespace lipbench::reports::plugin {

/// Bumped whenever Api or a type passed through it changes.
inline constexpr int kAbiVersion = 4;

/// An error inside the plugin. kind: 0 none, 1 InputError, 2 FormatError, 3 IOError,
/// 4 DisplayError, 5 anything else (std::exception), 6 interrupted (the cancel callback said so),
/// 7 OptionError (file is the option). `reason` keeps its option marks (core/error.hpp, option_ref).
struct Failure {
  int kind = 0;
  std::string file, reason;
};

/// A file to draw: the plugin writes `temp`, messages name `final_path`; `format` is "png", "svg"
/// or "pdf" (line charts; heat maps are PNG).
struct Target {
  std::string temp, final_path, format = "png";
};

/// What draw_video wrote: the codec's fourcc (empty when no encoder of `codecs` opened: no
/// error, the caller falls back), the frames, and whether the audio went in (else `audio_note` says why).
struct VideoOutput {
  std::string codec;
  int64_t frames = 0, rendered = 0;
  bool audio = false;
  double audio_seconds = 0;
  std::string audio_note;
};

struct Api {
  int abi_version = kAbiVersion;
  size_t sizeof_line_chart = sizeof(LineChart);
  size_t sizeof_heatmap = sizeof(Heatmap);
  size_t sizeof_video = sizeof(SideBySideVideo);
  /// Draws a validated chart once into every target, each in its `format`.
  void (*draw_line_chart)(const LineChart& chart, const std::vector<Target>& outs, Failure& fail) = nullptr;
  /// Draws a validated heat map into png.
  void (*draw_heatmap)(const Heatmap& h, const Target& png, Failure& fail) = nullptr;
  /// Renders a validated video into `file` (its extension picks the container: mp4 or avi) with
  /// the first fourcc of `codecs` whose encoder opens, muxing `v.audio` in.
  /// `cancelled()` is asked after every frame (Ctrl-C: Failure kind 6).
  void (*draw_video)(const SideBySideVideo& v, const std::string& file, const std::vector<std::string>& codecs,
                     bool (*cancelled)(), VideoOutput& out, Failure& fail) = nullptr;
};

/// The plugin's one exported symbol.
extern "C" using EntryPoint = const Api* (*)();
inline constexpr const char* kEntryPoint = "lipbench_render_plugin_api";
inline constexpr const char* kFileName = "liblipbench_render.so";

/// lipbench side: the loaded plugin (loaded on the first call, thread-safe).
/// \throw InputError naming the plugin file when it cannot be found or loaded, or does not match
const Api& api();

/// lipbench side: throws the lipbench error described by `f` (no-op when f.kind == 0).
void rethrow(const Failure& f);

}  // namespace lipbench::reports::plugin

namespace lipbench::reports::detail {
// Implemented in the plugin (plot_vtk.cpp, heatmap_vtk.cpp); may throw lipbench errors.
void draw_line_chart(const LineChart& chart, const std::vector<plugin::Target>& outs);
void draw_heatmap(const Heatmap& h, const plugin::Target& png);
struct Cancelled {};  // thrown by draw_video when cancelled() says so
void draw_video(const SideBySideVideo& v, const std::string& file, const std::vector<std::string>& codecs,
                bool (*cancelled)(), plugin::VideoOutput& out);
}  // namespace lipbench::reports::detail
