#include "core/signals.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <mutex>

#include "core/error.hpp"

namespace lipbench {
namespace {
std::atomic<bool> g_interrupted{false};

// Registered temp paths, fixed-size so the signal handler can walk it without allocating.
constexpr int kMaxTemps = 256;
char g_temps[kMaxTemps][4096];
std::atomic<bool> g_used[kMaxTemps];
std::mutex g_mutex;

}  // namespace

int register_temp_file(const std::string& p) {
  std::lock_guard<std::mutex> lock(g_mutex);
  if (p.size() >= sizeof(g_temps[0])) return -1;
  for (int i = 0; i < kMaxTemps; ++i) {
    if (!g_used[i].load()) {
      std::memcpy(g_temps[i], p.c_str(), p.size() + 1);
      g_used[i].store(true);
      return i;
    }
  }
  return -1;
}

void unregister_temp_file(const std::string& p) {
  std::lock_guard<std::mutex> lock(g_mutex);
  for (int i = 0; i < kMaxTemps; ++i)
    if (g_used[i].load() && p == g_temps[i]) g_used[i].store(false);
}

namespace {

// Registered temp folders, removed by the second signal.
constexpr int kMaxTempDirs = 16;
char g_dirs[kMaxTempDirs][4096];
std::atomic<bool> g_dir_used[kMaxTempDirs];

// Removes everything inside the open folder `fd`, then closes it: async-signal-safe (only
// getdents64, openat, unlinkat, lseek, fstatat and close; one static buffer per level).
constexpr int kMaxDepth = 16;
alignas(8) char g_dent_buf[kMaxDepth][8192];

void empty_folder(int fd, int depth) noexcept {
  // Entries deleted while listing can make getdents skip others: list again from the start until
  // a pass deletes nothing (bounded, in case something keeps refusing).
  for (int pass = 0; pass < 64; ++pass) {
    bool removed = false;
    if (lseek(fd, 0, SEEK_SET) != 0) break;
    for (;;) {
      const long n = syscall(SYS_getdents64, fd, g_dent_buf[depth], sizeof g_dent_buf[depth]);
      if (n <= 0) break;
      for (long off = 0; off < n;) {
        struct Dirent64 {
          uint64_t ino;
          int64_t off;
          unsigned short reclen;
          unsigned char type;
          char name[1];
        };
        const auto* d = reinterpret_cast<const Dirent64*>(g_dent_buf[depth] + off);
        off += d->reclen;
        const char* name = d->name;
        if (name[0] == '.' && (name[1] == 0 || (name[1] == '.' && name[2] == 0))) continue;
        bool dir = d->type == DT_DIR;
        if (d->type == DT_UNKNOWN) {
          struct stat st {};
          dir = fstatat(fd, name, &st, AT_SYMLINK_NOFOLLOW) == 0 && S_ISDIR(st.st_mode);
        }
        if (dir) {
          if (depth + 1 < kMaxDepth) {
            const int sub = openat(fd, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
            if (sub >= 0) empty_folder(sub, depth + 1);
          }
          if (unlinkat(fd, name, AT_REMOVEDIR) == 0) removed = true;
        } else if (unlinkat(fd, name, 0) == 0) {
          removed = true;
        }
      }
    }
    if (!removed) break;
  }
  close(fd);
}

void remove_tree(const char* path) noexcept {
  const int fd = open(path, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) return;
  empty_folder(fd, 0);
  rmdir(path);
}

extern "C" void on_signal(int sig) {
  g_interrupted.store(true);
  // Second signal: the process did not stop in time; clean up and leave now.
  static std::atomic<int> count{0};
  if (count.fetch_add(1) >= 1) {
    for (int i = 0; i < kMaxTemps; ++i)
      if (g_used[i].load()) unlink(g_temps[i]);
    for (int i = 0; i < kMaxTempDirs; ++i)
      if (g_dir_used[i].load()) remove_tree(g_dirs[i]);
    const char msg[] = "lipbench: interrupted\n";
    ssize_t r = write(STDERR_FILENO, msg, sizeof(msg) - 1);
    (void)r;
    _exit(128 + sig);
  }
}
}  // namespace

void register_temp_dir(const std::string& p) {
  std::lock_guard<std::mutex> lock(g_mutex);
  if (p.empty() || p.size() >= sizeof(g_dirs[0])) return;
  for (int i = 0; i < kMaxTempDirs; ++i) {
    if (!g_dir_used[i].load()) {
      std::memcpy(g_dirs[i], p.c_str(), p.size() + 1);
      g_dir_used[i].store(true);
      return;
    }
  }
}

void unregister_temp_dir(const std::string& p) {
  std::lock_guard<std::mutex> lock(g_mutex);
  for (int i = 0; i < kMaxTempDirs; ++i)
    if (g_dir_used[i].load() && p == g_dirs[i]) g_dir_used[i].store(false);
}

void install_interrupt_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  // Beyond RLIMIT_FSIZE the kernel sends SIGXFSZ, whose default action kills the process with a
  // core dump and no message; ignored, the write fails with EFBIG and is reported as an IOError.
  std::signal(SIGXFSZ, SIG_IGN);
}

bool interrupted() noexcept { return g_interrupted.load(); }

void check_interrupted() {
  if (g_interrupted.load()) throw Interrupted();
}

void request_interrupt() noexcept { g_interrupted.store(true); }

void clear_interrupt() noexcept { g_interrupted.store(false); }

}  // namespace lipbench
