#include "core/file_hash.hpp"

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <system_error>

#include "core/error.hpp"
#include "core/sha256.hpp"

namespace lipbench {
namespace {

namespace fs = std::filesystem;

constexpr const char* kEntryFormat = "lipbench-sha256-cache-v1";
/// A file modified less than this before its hash started is not cached (see sha256_fd_cached).
constexpr int64_t kRacyNs = int64_t(2'000'000'000);

struct Fd {
  int fd = -1;
  explicit Fd(int f) : fd(f) {}
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
};

std::string entry_name(const FileIdentity& id) { return std::to_string(id.dev) + "-" + std::to_string(id.ino); }

/// The entry's text up to the digest: every field of the identity, so that an entry of an
/// earlier version of the file (same device and inode) does not match.
std::string entry_prefix(const FileIdentity& id) {
  char nsec[2][16];
  std::snprintf(nsec[0], sizeof nsec[0], "%09lld", static_cast<long long>(id.mtime_nsec));
  std::snprintf(nsec[1], sizeof nsec[1], "%09lld", static_cast<long long>(id.ctime_nsec));
  return std::string(kEntryFormat) + " dev=" + std::to_string(id.dev) + " ino=" + std::to_string(id.ino) +
         " size=" + std::to_string(id.size) + " mtime=" + std::to_string(id.mtime_sec) + "." + nsec[0] +
         " ctime=" + std::to_string(id.ctime_sec) + "." + nsec[1] + " sha256=";
}

bool is_hex_digest(const std::string& s) {
  if (s.size() != 64) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

int64_t now_ns() {
  timespec t{};
  ::clock_gettime(CLOCK_REALTIME, &t);
  return int64_t(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

bool cacheable(const HashCacheOptions& cache, const FileIdentity& id) {
  return !cache.dir.empty() && id.size >= cache.min_size;
}

/// Hashes `fd` from offset 0 and stores the digest when the file qualifies (sha256_fd_cached).
std::string hash_and_store(int fd, const std::string& path, const HashCacheOptions& cache, const FileIdentity& before,
                           const std::atomic<bool>* stop) {
  const int64_t started = now_ns();
  if (::lseek(fd, 0, SEEK_SET) < 0) throw InputError(path, std::string("cannot read for hashing: ") + std::strerror(errno));
  std::string hex = sha256_fd(fd, path, stop);
  if (hex.empty() || !cacheable(cache, before)) return hex;
  const int64_t mtime = before.mtime_sec * 1'000'000'000 + before.mtime_nsec;
  if (mtime <= started - kRacyNs && file_identity(fd, path) == before) hash_cache_store(cache, before, hex);
  return hex;
}

}  // namespace

FileIdentity file_identity(int fd, const std::string& path) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw InputError(path, std::string("cannot stat for hashing: ") + std::strerror(errno));
  FileIdentity id;
  id.dev = static_cast<uint64_t>(st.st_dev);
  id.ino = static_cast<uint64_t>(st.st_ino);
  id.size = static_cast<int64_t>(st.st_size);
  id.mtime_sec = static_cast<int64_t>(st.st_mtim.tv_sec);
  id.mtime_nsec = static_cast<int64_t>(st.st_mtim.tv_nsec);
  id.ctime_sec = static_cast<int64_t>(st.st_ctim.tv_sec);
  id.ctime_nsec = static_cast<int64_t>(st.st_ctim.tv_nsec);
  return id;
}

HashCacheOptions default_hash_cache() {
  HashCacheOptions o;
  const char* off = std::getenv("LIPBENCH_HASH_CACHE");
  if (off != nullptr && std::strcmp(off, "0") == 0) return o;
  // The XDG base-directory spec: a relative XDG_CACHE_HOME is invalid and ignored.
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x != nullptr && x[0] == '/') {
    o.dir = std::string(x) + "/lipbench/sha256";
  } else if (const char* h = std::getenv("HOME"); h != nullptr && h[0] == '/') {
    o.dir = std::string(h) + "/.cache/lipbench/sha256";
  }
  return o;
}

std::string hash_cache_lookup(const HashCacheOptions& cache, const FileIdentity& id) {
  if (cache.dir.empty()) return {};
  Fd f(::open((cache.dir + "/" + entry_name(id)).c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW));
  if (f.fd < 0) return {};
  char buf[512];
  size_t n = 0;
  for (;;) {  // an entry is ~200 bytes; anything that does not fit is not one
    const ssize_t r = ::read(f.fd, buf + n, sizeof buf - n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    n += static_cast<size_t>(r);
    if (n == sizeof buf) return {};
  }
  const std::string text(buf, n), prefix = entry_prefix(id);
  if (text.size() != prefix.size() + 65 || text.compare(0, prefix.size(), prefix) != 0 || text.back() != '\n')
    return {};
  std::string hex = text.substr(prefix.size(), 64);
  return is_hex_digest(hex) ? hex : std::string();
}

void hash_cache_store(const HashCacheOptions& cache, const FileIdentity& id, const std::string& sha256) {
  if (cache.dir.empty() || !is_hex_digest(sha256)) return;
  std::error_code ec;
  const fs::path dir(cache.dir);
  if (!fs::is_directory(dir, ec)) {
    fs::create_directories(dir.parent_path(), ec);
    if (::mkdir(cache.dir.c_str(), 0700) != 0 && errno != EEXIST) return;
  }
  // Written beside the entry under a name of this process and thread, then renamed over it: a
  // reader sees the old entry, the new one or none, never a part.
  static std::atomic<unsigned> counter{0};
  const std::string name = entry_name(id);
  const std::string tmp = cache.dir + "/.tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + "-" + name;
  const std::string text = entry_prefix(id) + sha256 + "\n";
  bool ok = false;
  {
    Fd f(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0600));
    if (f.fd < 0) return;
    ok = ::write(f.fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  }
  if (!ok || ::rename(tmp.c_str(), (cache.dir + "/" + name).c_str()) != 0) ::unlink(tmp.c_str());
}

std::string sha256_fd_cached(int fd, const std::string& path, const HashCacheOptions& cache,
                             const std::atomic<bool>* stop) {
  const FileIdentity id = file_identity(fd, path);
  if (cacheable(cache, id))
    if (std::string hit = hash_cache_lookup(cache, id); !hit.empty()) return hit;
  return hash_and_store(fd, path, cache, id, stop);
}

std::string sha256_file_cached(const std::string& path) {
  Fd f(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (f.fd < 0) throw InputError(path, "cannot open for hashing");
  return sha256_fd_cached(f.fd, path, default_hash_cache());
}

FileHashTask::FileHashTask(const std::string& path, HashCacheOptions cache) : result_(promise_.get_future().share()) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  start(path, std::move(cache));
}

FileHashTask::FileHashTask(int fd, const std::string& path, HashCacheOptions cache)
    : result_(promise_.get_future().share()) {
  // A duplicate shares the file offset with `fd`: only this task reads through it (sequentially,
  // from offset 0); the caller's own reads must be positioned (pread, mmap), as MappedFile's are.
  fd_ = fd >= 0 ? ::fcntl(fd, F_DUPFD_CLOEXEC, 0) : -1;
  start(path, std::move(cache));
}

void FileHashTask::start(const std::string& path, HashCacheOptions cache) {
  try {
    if (fd_ < 0) throw InputError(path, "cannot open for hashing");
    const FileIdentity id = file_identity(fd_, path);
    if (cacheable(cache, id)) {
      if (std::string hit = hash_cache_lookup(cache, id); !hit.empty()) {
        promise_.set_value(std::move(hit));
        return;
      }
    }
    auto work = [this, path, cache = std::move(cache), id] {
      // The lowest priority: where the forward pass keeps every core busy, its threads (which
      // wait for each other at every product) go first, and the hash takes what they leave
      // (bench/RESULTS.md: 0.62 s against 0.66-0.69 s at the same priority, 2 cores).
      ::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), 19);
      try {
        std::string hex = hash_and_store(fd_, path, cache, id, &stop_);
        if (!hex.empty()) promise_.set_value(std::move(hex));
      } catch (...) {
        promise_.set_exception(std::current_exception());
      }
    };
    try {
      thread_ = std::thread(work);
    } catch (const std::system_error&) {
      work();  // no thread to be had: hash now
    }
  } catch (...) {
    promise_.set_exception(std::current_exception());
  }
}

FileHashTask::~FileHashTask() {
  stop_.store(true, std::memory_order_relaxed);
  if (thread_.joinable()) thread_.join();
  if (fd_ >= 0) ::close(fd_);
}

}  // namespace lipbench
