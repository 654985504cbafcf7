#include "core/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <vector>

#include "core/error.hpp"
#include "core/fd_io.hpp"
#include "core/signals.hpp"

namespace lipbench {
namespace {

/// Numbers the temporary files of this process.
std::atomic<unsigned> g_counter{0};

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
  register_temp_file(temp_);
}

AtomicFile::~AtomicFile() {
  if (!committed_) discard();
}

void AtomicFile::discard() noexcept {
  std::remove(temp_.c_str());
  unregister_temp_file(temp_);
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
  unregister_temp_file(temp_);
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
    } while (out < 0 && errno == EINTR && !interrupted());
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

}  // namespace lipbench
