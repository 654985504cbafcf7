#pragma once
/// \file atomic_file.hpp
/// Outputs are written to a temporary file beside the destination and renamed into place on
/// commit (docs/ARCHITECTURE.md "Reliability rules"): a failed or interrupted run leaves no partial result and the original
/// (if any) intact.
///
///   AtomicFile out("results.json");
///   write_everything(out.temp_path());
///   out.commit();            // rename; without it the destructor removes the temp file
#include <string>
#include <string_view>
#include <vector>

namespace lipbench {

class AtomicFile {
 public:
  explicit AtomicFile(std::string final_path);
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();
  const std::string& temp_path() const noexcept { return temp_; }
  const std::string& final_path() const noexcept { return final_; }
  /// Writes `content` to the temporary file (created or truncated); errors name final_path().
  /// \throw IOError (disk full, read-only folder...)
  void write(std::string_view content);
  /// fsyncs and renames the temporary file onto the final path. \throw IOError, Interrupted
  void commit();
  /// Removes the temporary file (idempotent).
  void discard() noexcept;

 private:
  friend void commit_together(const std::vector<AtomicFile*>& files);
  void sync();
  void rename_into_place();
  std::string final_;
  std::string temp_;
  bool committed_ = false;
};

/// Commits several outputs of one command as a set: checks for an interrupt, fsyncs every temporary
/// file (where a full disk shows on file systems that allocate late), then renames them all, so a
/// failure or a signal before the first rename leaves every destination untouched.
/// \throw IOError, Interrupted
void commit_together(const std::vector<AtomicFile*>& files);

/// Writes `content` to `path` atomically. \throw IOError (disk full, read-only folder...)
void write_file_atomic(const std::string& path, std::string_view content);

/// Registers a temporary output folder (e.g. `<out>.tmp-<pid>`): a second SIGINT/SIGTERM, which
/// exits at once, removes it with everything in it (up to 16 levels deep). Paths longer than
/// 4095 bytes, or more than 16 folders at once, are not registered (then left behind, as before).
void register_temp_dir(const std::string& path);
void unregister_temp_dir(const std::string& path);

/// Installs SIGINT/SIGTERM handlers that set a flag and remove registered temp files, and ignores
/// SIGXFSZ, so that a file-size limit (RLIMIT_FSIZE) shows as an EFBIG write error (exit 2 naming
/// the file) instead of killing the process.
void install_interrupt_handlers();
/// True once SIGINT/SIGTERM arrived.
bool interrupted() noexcept;
/// \throw Interrupted when a signal arrived; call it in long loops.
void check_interrupted();

}  // namespace lipbench
