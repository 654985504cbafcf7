#include "reports/headless.hpp"

#include <X11/Xlib.h>
#include <dlfcn.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <spawn.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include "reports/render_plugin.hpp"

extern char** environ;

namespace lipbench::reports {
namespace {

/// libX11, loaded on first use (only rendering needs an X connection; lipbench does not link it).
struct Xlib {
  Display* (*open_display)(const char*) = nullptr;
  int (*close_display)(Display*) = nullptr;
  XIOErrorHandler (*set_io_error_handler)(XIOErrorHandler) = nullptr;
  std::string error;  ///< why it could not be loaded
};

const Xlib& xlib() {
  static const Xlib x = [] {
    Xlib r;
    void* h = ::dlopen("libX11.so.6", RTLD_NOW | RTLD_GLOBAL);
    if (!h) {
      const char* e = ::dlerror();
      r.error = e ? e : "dlopen failed";
      return r;
    }
    r.open_display = reinterpret_cast<Display* (*)(const char*)>(::dlsym(h, "XOpenDisplay"));
    r.close_display = reinterpret_cast<int (*)(Display*)>(::dlsym(h, "XCloseDisplay"));
    r.set_io_error_handler = reinterpret_cast<XIOErrorHandler (*)(XIOErrorHandler)>(::dlsym(h, "XSetIOErrorHandler"));
    if (!r.open_display || !r.close_display || !r.set_io_error_handler) r.error = "XOpenDisplay etc. not found";
    return r;
  }();
  return x;
}

/// \throw DisplayError when libX11 cannot be loaded
const Xlib& xlib_or_throw() {
  const Xlib& x = xlib();
  if (!x.error.empty())
    throw DisplayError("libX11.so.6", "cannot load (" + x.error + "); rendering needs it: apt-get install libx11-6");
  return x;
}

void sleep_ms(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

bool path_exists(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0;
}

/// flock(2) on /tmp/.lipbench-xvfb-start.lock for the scope (best effort: no lock, no wait).
struct StartupLock {
  int fd = -1;
  StartupLock() {
    fd = ::open("/tmp/.lipbench-xvfb-start.lock", O_RDWR | O_CREAT | O_CLOEXEC, 0666);
    if (fd < 0) return;
    for (int waited = 0; waited < 30000; waited += 20) {  // bounded: 30 s
      if (::flock(fd, LOCK_EX | LOCK_NB) == 0) return;
      sleep_ms(20);
    }
  }
  ~StartupLock() {
    if (fd >= 0) ::close(fd);  // releases the lock
  }
  StartupLock(const StartupLock&) = delete;
  StartupLock& operator=(const StartupLock&) = delete;
};

/// The pid in /tmp/.X<n>-lock (written by the X server, "%10d\n"), or -1.
pid_t lock_owner(int n) {
  std::ifstream in("/tmp/.X" + std::to_string(n) + "-lock");
  long pid = -1;
  if (!(in >> pid)) return -1;
  return static_cast<pid_t>(pid);
}

/// Waits up to `timeout_ms` for `pid` to exit; true when it did (and was reaped).
bool wait_exit(pid_t pid, int timeout_ms) {
  for (int waited = 0;; waited += 10) {
    int st = 0;
    pid_t r = ::waitpid(pid, &st, WNOHANG);
    if (r == pid || (r < 0 && errno == ECHILD)) return true;
    if (waited >= timeout_ms) return false;
    sleep_ms(10);
  }
}

/// Xlib calls this when the connection to the X server breaks (the server died): without it
/// Xlib exits and VTK may crash first. One line, exit code 2, never a signal.
int on_x_io_error(Display*) {
  static const char msg[] = "lipbench: the X display used for rendering went away\n";
  ssize_t w = ::write(2, msg, sizeof msg - 1);
  (void)w;
  ::_exit(2);
}

}  // namespace

bool display_usable(const std::string& display) {
  if (display.empty()) return false;
  const Xlib& x = xlib();
  if (!x.error.empty()) return false;
  Display* d = x.open_display(display.c_str());
  if (!d) return false;
  x.close_display(d);
  return true;
}

std::string find_on_path(const std::string& program) {
  const char* path = std::getenv("PATH");
  if (!path) return "";
  std::string p(path);
  size_t i = 0;
  while (i <= p.size()) {
    size_t j = p.find(':', i);
    if (j == std::string::npos) j = p.size();
    std::string dir = p.substr(i, j - i);
    if (dir.empty()) dir = ".";
    std::string cand = dir + "/" + program;
    if (::access(cand.c_str(), X_OK) == 0) return cand;
    i = j + 1;
  }
  return "";
}

HeadlessDisplay::HeadlessDisplay() : HeadlessDisplay(Options{}) {}

HeadlessDisplay::HeadlessDisplay(const Options& opt) {
  // A display is only needed to draw: without the rendering plugin, fail before starting Xvfb.
  (void)plugin::api();
  if (const char* d = std::getenv("DISPLAY")) {
    had_display_ = true;
    old_display_ = d;
  }
  xlib_or_throw().set_io_error_handler(on_x_io_error);
  if (had_display_ && display_usable(old_display_)) {
    display_ = old_display_;
    return;
  }
  const std::string why = had_display_ ? "DISPLAY=" + old_display_ + " does not answer" : "DISPLAY is not set";
  const std::string xvfb = find_on_path("Xvfb");
  if (xvfb.empty())
    throw DisplayError("Xvfb", "not found on PATH; rendering needs an X display (" + why +
                                   "): install the xvfb package (apt-get install xvfb) or set DISPLAY");

  // Serialise the start-up among lipbench processes (parallel tests, parallel CI jobs): two of them
  // picking the same free number at the same moment would otherwise race, and the losing X server
  // cleans up files of the winner on its way out. Held until our server is up.
  StartupLock startup_lock;

  std::string last_problem = "no free display number";
  for (int n = opt.first_display; n < opt.first_display + opt.tries; ++n) {
    const std::string num = std::to_string(n);
    const std::string socket = "/tmp/.X11-unix/X" + num;
    if (path_exists("/tmp/.X" + num + "-lock") || path_exists(socket)) continue;

    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    const std::string disp = ":" + num;
    // -noreset: an X server resets when its last client disconnects, and a connection attempted
    // during the reset fails (VTK then crashes on the null display); never reset.
    std::vector<std::string> args = {xvfb, disp, "-nolisten", "tcp", "-noreset", "-screen", "0", "1600x1200x24"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = -1;
    int rc = posix_spawn(&pid, xvfb.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw DisplayError(xvfb, std::string("cannot start: ") + std::strerror(rc));

    const int timeout_ms = static_cast<int>(opt.start_timeout_s * 1000);
    bool up = false, died = false;
    for (int waited = 0; waited <= timeout_ms; waited += 20) {
      int st = 0;
      if (::waitpid(pid, &st, WNOHANG) == pid) {
        died = true;  // e.g. another server took the number first: try the next one
        break;
      }
      // The server is ours only if its lock file holds our child's pid: another lipbench may
      // have started a server on the same number a moment earlier (ours then exits).
      if (path_exists(socket) && lock_owner(n) == pid && display_usable(disp)) {
        up = true;
        break;
      }
      sleep_ms(20);
    }
    if (up) {
      pid_ = pid;
      display_ = disp;
      keep_ = xlib().open_display(disp.c_str());  // one client for our lifetime (belt and braces for -noreset)
      ::setenv("DISPLAY", disp.c_str(), 1);
      return;
    }
    if (!died) {
      ::kill(pid, SIGKILL);
      wait_exit(pid, 2000);
      last_problem = "Xvfb " + disp + " did not come up within " + std::to_string(timeout_ms / 1000) + " s";
      break;  // a server that hangs on one number will hang on the next: give up
    }
    last_problem = "Xvfb " + disp + " exited at start";
  }
  throw DisplayError(xvfb, "could not start a virtual X display (" + why + "): " + last_problem);
}

void HeadlessDisplay::stop() noexcept {
  if (pid_ > 0) {
    // Stopping holds the start-up lock too: a lipbench starting meanwhile must not see the
    // half-removed lock file / socket of this server and mistake it for a free or live display.
    StartupLock lock;
    if (keep_) xlib().close_display(static_cast<Display*>(keep_));
    keep_ = nullptr;
    ::kill(pid_, SIGTERM);
    if (!wait_exit(pid_, 3000)) {
      ::kill(pid_, SIGKILL);
      wait_exit(pid_, 2000);
    }
    pid_ = -1;
    if (had_display_) ::setenv("DISPLAY", old_display_.c_str(), 1);
    else ::unsetenv("DISPLAY");
  }
}

HeadlessDisplay::~HeadlessDisplay() { stop(); }

}  // namespace lipbench::reports
