#include "core/atomic_file.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <vector>

#include "core/error.hpp"
#include "core/fd_io.hpp"

namespace lipbench {
namespace {
std::atomic<bool> g_interrupted{false};

// Registered temp paths, fixed-size so the signal handler can walk it without allocating.
constexpr int kMaxTemps = 256;
char g_temps[kMaxTemps][4096];
std::atomic<bool> g_used[kMaxTemps];
std::mutex g_mutex;
std::atomic<unsigned> g_counter{0};

int register_temp(const std::string& p) {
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

void unregister_temp(const std::string& p) {
  std::lock_guard<std::mutex> lock(g_mutex);
  for (int i = 0; i < kMaxTemps; ++i)
    if (g_used[i].load() && p == g_temps[i]) g_used[i].store(false);
}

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

namespace {

bool same_file_as_stdout(const struct stat& st) {
  struct stat out {};
  return ::fstat(STDOUT_FILENO, &out) == 0 && out.st_dev == st.st_dev && out.st_ino == st.st_ino;
}

bool under_proc(const std::filesystem::path& p) { return p.lexically_normal().string().rfind("/proc/", 0) == 0; }

/// How an output path is committed (see atomic_file.hpp).
struct Destination {
  std::string target;      ///< renamed over (rename mode) or opened (stream mode)
  bool stream = false;
  bool to_stdout = false;  ///< stream into fd 1 itself
  bool append = false;     ///< stream into a regular file someone has open (O_APPEND)
};

Destination classify(const std::string& path) {
  namespace fs = std::filesystem;
  Destination d{path};
  if (path == "-") {
    d.stream = d.to_stdout = true;
    return d;
  }
  struct stat st {};
  const bool exists = ::stat(path.c_str(), &st) == 0;  // follows symlinks
  if (exists && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode)) {
    // FIFO, character/block device, socket: never rename over it, write into it.
    d.stream = true;
    d.to_stdout = same_file_as_stdout(st);
    return d;
  }
  // Follow a chain of symlinks by hand (also a dangling one, whose target rename creates), so the
  // temp file goes beside the final target and the links survive. A chain through /proc
  // (/dev/stdout → /proc/self/fd/1 → the shell's redirect file) is an open stream, not a file to
  // replace: renaming there would leave the shell's descriptor on the old, emptied inode.
  fs::path p = path;
  bool via_proc = under_proc(fs::absolute(p));
  for (int hop = 0; hop < 40; ++hop) {
    struct stat lst {};
    if (::lstat(p.c_str(), &lst) != 0 || !S_ISLNK(lst.st_mode)) break;
    std::error_code ec;
    const fs::path t = fs::read_symlink(p, ec);
    if (ec) break;
    p = t.is_absolute() ? t : p.parent_path() / t;
    via_proc = via_proc || under_proc(fs::absolute(p));
  }
  if (exists && via_proc) {
    d.stream = true;
    d.to_stdout = same_file_as_stdout(st);
    d.append = !d.to_stdout;
    return d;
  }
  d.target = p.lexically_normal().string();
  return d;
}

std::string temp_folder() {
  std::error_code ec;
  const std::filesystem::path t = std::filesystem::temp_directory_path(ec);
  return ec ? std::string("/tmp") : t.string();
}

}  // namespace

AtomicFile::AtomicFile(std::string final_path) : final_(std::move(final_path)) {
  const Destination d = classify(final_);
  target_ = d.target;
  stream_ = d.stream;
  to_stdout_ = d.to_stdout;
  append_ = d.append;
  const std::string suffix = ".tmp-" + std::to_string(getpid()) + "-" + std::to_string(g_counter.fetch_add(1));
  // A stream's temp file cannot live beside it (/dev is not ours to write into, a FIFO's folder
  // may be read-only): it goes to the temporary folder and is copied at commit.
  temp_ = stream_ ? temp_folder() + "/lipbench-out" + suffix : target_ + suffix;
  register_temp(temp_);
}

AtomicFile::~AtomicFile() {
  if (!committed_) discard();
}

void AtomicFile::discard() noexcept {
  std::remove(temp_.c_str());
  unregister_temp(temp_);
}

void AtomicFile::write(std::string_view content) {
  int fd = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw IOError(final_, std::string("cannot create: ") + std::strerror(errno));
  try {
    write_all(fd, content.data(), content.size(), final_);
  } catch (...) {
    ::close(fd);
    throw;
  }
  if (::close(fd) != 0) throw IOError(final_, std::string("cannot write: ") + std::strerror(errno));
}

void AtomicFile::sync() {
  int fd = ::open(temp_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw IOError(final_, std::string("cannot reopen temporary output: ") + std::strerror(errno));
  if (::fsync(fd) != 0) {
    int e = errno;
    ::close(fd);
    throw IOError(final_, std::string("cannot write: ") + std::strerror(e));
  }
  ::close(fd);
}

void AtomicFile::rename_into_place() {
  if (stream_) {
    copy_into_stream();
  } else if (std::rename(temp_.c_str(), target_.c_str()) != 0) {
    throw IOError(final_, std::string("cannot move output into place: ") + std::strerror(errno));
  }
  committed_ = true;
  unregister_temp(temp_);
}

void AtomicFile::copy_into_stream() {
  const int in = ::open(temp_.c_str(), O_RDONLY | O_CLOEXEC);
  if (in < 0) throw IOError(final_, std::string("cannot reopen temporary output: ") + std::strerror(errno));
  int out = STDOUT_FILENO;
  if (to_stdout_) {
    std::fflush(stdout);  // whatever the command printed with stdio comes first
  } else {
    // No O_CREAT/O_TRUNC: the destination exists and is a stream. Opening a FIFO blocks until a
    // reader comes; a signal interrupts the open (no SA_RESTART) and is reported as Interrupted.
    do {
      out = ::open(target_.c_str(), O_WRONLY | O_CLOEXEC | (append_ ? O_APPEND : 0));
    } while (out < 0 && errno == EINTR && !g_interrupted.load());
    if (out < 0) {
      const int e = errno;
      ::close(in);
      check_interrupted();
      throw IOError(final_, std::string("cannot open for writing: ") + std::strerror(e));
    }
  }
  int err = 0;
  char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(in, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      if (n < 0) err = errno;
      break;
    }
    try {
      write_all(out, buf, static_cast<size_t>(n), final_);
    } catch (const IOError&) {
      ::close(in);
      if (out != STDOUT_FILENO) ::close(out);
      std::remove(temp_.c_str());
      check_interrupted();
      throw;
    }
  }
  ::close(in);
  if (out != STDOUT_FILENO && ::close(out) != 0 && err == 0) err = errno;
  std::remove(temp_.c_str());
  if (err != 0) {
    check_interrupted();
    throw IOError(final_, std::string("cannot write: ") + std::strerror(err));
  }
}

void AtomicFile::commit() {
  check_interrupted();
  sync();
  rename_into_place();
}

void commit_together(const std::vector<AtomicFile*>& files) {
  check_interrupted();
  for (AtomicFile* f : files) f->sync();
  for (AtomicFile* f : files) f->rename_into_place();
}

void OutputSet::add(const std::string& path, std::string_view content) {
  files_.push_back(std::make_unique<AtomicFile>(path));
  files_.back()->write(content);
}

void OutputSet::commit() {
  std::vector<AtomicFile*> all;
  for (const auto& f : files_) all.push_back(f.get());
  commit_together(all);
}

void write_file_atomic(const std::string& path, std::string_view content) {
  AtomicFile out(path);
  out.write(content);
  out.commit();
}

bool writes_to_stdout(const std::string& path) { return !path.empty() && classify(path).to_stdout; }

bool check_stdout_outputs(const std::vector<std::pair<std::string, std::string>>& flag_paths) {
  std::string dash;
  bool any = false;
  for (const auto& [flag, path] : flag_paths) {
    if (path == "-") {
      if (!dash.empty())
        throw InputError(flag, "only one output can be '-' (standard output); " + dash + " already is");
      dash = flag;
    }
    any = any || writes_to_stdout(path);
  }
  return any;
}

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
