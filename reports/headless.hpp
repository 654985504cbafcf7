#pragma once
/// \file headless.hpp
/// An X display for VTK's offscreen rendering (docs/ARCHITECTURE.md "Reliability rules"): VTK 9.1
/// on Debian renders through GLX and crashes inside VTK when there is no X server. Before any VTK
/// window is created, hold a HeadlessDisplay for the duration of the rendering:
///
///   reports::HeadlessDisplay x;   // uses $DISPLAY if it answers, else starts its own Xvfb
///   render_line_plot(plot, "lip.png");
///   // ~HeadlessDisplay stops the Xvfb it started and restores DISPLAY (also on exceptions)
#include <string>
#include <sys/types.h>

#include "core/error.hpp"

namespace lipbench::reports {

/// Thrown when no display is usable and Xvfb cannot be started (missing from PATH, or it never
/// came up). cli/ turns it into one line on stderr and exit code 2, like every InputError.
class DisplayError : public InputError {
 public:
  using InputError::InputError;
};

/// True when `display` (e.g. ":0", "localhost:10.0") names an X server that accepts a connection
/// (XOpenDisplay succeeds). An empty string is never usable.
bool display_usable(const std::string& display);

/// Full path of `program` on `$PATH`, or "" when it is not there (no shell involved).
std::string find_on_path(const std::string& program);

/// False when lipbench was configured with -DLIPBENCH_RENDER=OFF: no rendering plugin was built,
/// and every drawing function throws.
bool renderer_built() noexcept;

/// Commands that draw call this before any work: in a build without the renderer it throws
/// InputError(`command`, "this build has no renderer ...") (cli/: one line, exit 2).
void require_renderer(const std::string& command);

class HeadlessDisplay {
 public:
  struct Options {
    int first_display = 99;   ///< display numbers tried: first_display ... first_display + tries − 1
    int tries = 100;
    double start_timeout_s = 10;  ///< bounded wait for /tmp/.X11-unix/X<n> per attempt
  };
  /// Keeps $DISPLAY when it is set and usable; otherwise starts `Xvfb :<n> -nolisten tcp -noreset` on the
  /// first free display number (no /tmp/.X<n>-lock, no /tmp/.X11-unix/X<n>), waits until its
  /// socket exists and it accepts a connection, and sets DISPLAY=:<n> in this process.
  /// \throw DisplayError when Xvfb is not on PATH ("install the xvfb package or set DISPLAY") or
  ///        no Xvfb could be started
  HeadlessDisplay();
  explicit HeadlessDisplay(const Options& opt);
  HeadlessDisplay(const HeadlessDisplay&) = delete;
  HeadlessDisplay& operator=(const HeadlessDisplay&) = delete;
  /// Stops the Xvfb it started (SIGTERM, bounded wait, then SIGKILL) and restores DISPLAY.
  ~HeadlessDisplay();

  /// The display VTK will use, e.g. ":99".
  const std::string& display() const noexcept { return display_; }
  /// True when this object started an Xvfb (false when the existing DISPLAY was used).
  bool started_xvfb() const noexcept { return pid_ > 0; }
  pid_t xvfb_pid() const noexcept { return pid_; }

 private:
  void stop() noexcept;
  std::string display_;
  std::string old_display_;
  bool had_display_ = false;
  pid_t pid_ = -1;
  void* keep_ = nullptr;  ///< Display* held open while the server runs
};

}  // namespace lipbench::reports
