#include "core/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <vector>

#include "core/error.hpp"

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

extern "C" void on_signal(int sig) {
  g_interrupted.store(true);
  // Second signal: the process did not stop in time; clean up and leave now.
  static std::atomic<int> count{0};
  if (count.fetch_add(1) >= 1) {
    for (int i = 0; i < kMaxTemps; ++i)
      if (g_used[i].load()) unlink(g_temps[i]);
    const char msg[] = "lipbench: interrupted\n";
    ssize_t r = write(STDERR_FILENO, msg, sizeof(msg) - 1);
    (void)r;
    _exit(128 + sig);
  }
}
}  // namespace

AtomicFile::AtomicFile(std::string final_path) : final_(std::move(final_path)) {
  temp_ = final_ + ".tmp-" + std::to_string(getpid()) + "-" + std::to_string(g_counter.fetch_add(1));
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
  const char* p = content.data();
  size_t left = content.size();
  while (left > 0) {
    ssize_t w = ::write(fd, p, left);
    if (w < 0) {
      if (errno == EINTR) continue;
      int e = errno;
      ::close(fd);
      throw IOError(final_, std::string("cannot write: ") + std::strerror(e));
    }
    p += w;
    left -= static_cast<size_t>(w);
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
  if (std::rename(temp_.c_str(), final_.c_str()) != 0)
    throw IOError(final_, std::string("cannot move output into place: ") + std::strerror(errno));
  committed_ = true;
  unregister_temp(temp_);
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

void write_file_atomic(const std::string& path, std::string_view content) {
  AtomicFile out(path);
  out.write(content);
  out.commit();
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

}  // namespace lipbench
