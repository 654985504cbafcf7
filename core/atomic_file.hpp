#pragma once
/// \file atomic_file.hpp
/// Outputs are written to a temporary file beside the destination and renamed into place on
/// commit (docs/ARCHITECTURE.md "Reliability rules"): a failed or interrupted run leaves no partial result and the original
/// (if any) intact.
///
///   AtomicFile out("results.json");
///   write_everything(out.temp_path());
///   out.commit();            // rename; without it the destructor removes the temp file
///
/// What the destination is decides how it is committed (docs/CLI.md, "Output files"):
/// - a regular file, or nothing yet: temp file beside it, renamed over it (atomic);
/// - a symlink to a regular file (or a dangling one): the link is followed and the temp file is
///   renamed beside the final target, so the link itself survives and still points there;
/// - "-": standard output;
/// - anything else that exists (a FIFO, a character device such as /dev/null, /dev/stdout, a socket,
///   or a symlink to one), and any regular file reached through /proc or /dev (e.g. /dev/stdout
///   when stdout is redirected to a file): a stream. The temp file is made in the temporary folder
///   ($TMPDIR, else /tmp), and commit() opens the destination and copies the content into it —
///   nothing is ever renamed over a device or a pipe. A regular file reached that way is appended
///   to (it is somebody's open stream, e.g. the shell's `> log`).
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

// commit() and commit_together() throw Interrupted after a signal (core/signals.hpp). Files that
// poll the flag themselves include core/signals.hpp directly.
#include "core/signals.hpp"

namespace lipbench {

class AtomicFile {
 public:
  explicit AtomicFile(std::string final_path);
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();
  const std::string& temp_path() const noexcept { return temp_; }
  const std::string& final_path() const noexcept { return final_; }
  /// True when commit() copies into a stream (see above) instead of renaming.
  bool streams() const noexcept { return stream_; }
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
  void copy_into_stream();
  std::string final_;
  std::string target_;  ///< what is renamed over (final_ with symlinks resolved), or the stream
  std::string temp_;
  bool stream_ = false;
  bool to_stdout_ = false;
  bool append_ = false;
  bool committed_ = false;
};

/// Commits several outputs of one command as a set: checks for an interrupt, fsyncs every temporary
/// file (where a full disk shows on file systems that allocate late), then renames them all, so a
/// failure or a signal before the first rename leaves every destination untouched.
/// \throw IOError, Interrupted
void commit_together(const std::vector<AtomicFile*>& files);

/// The outputs of one command, written as they are added and committed as a set (commit_together):
///   OutputSet out;
///   if (!json.empty()) out.add(json, j.dump(2));
///   if (!csv.empty()) out.add(csv, table);
///   out.commit();
class OutputSet {
 public:
  /// Writes `content` to a temporary file for `path`. \throw IOError
  void add(const std::string& path, std::string_view content);
  /// \throw IOError, Interrupted
  void commit();

 private:
  std::vector<std::unique_ptr<AtomicFile>> files_;
};

/// Writes `content` to `path` atomically (or into the stream `path` names, see AtomicFile; "-" is
/// standard output). \throw IOError (disk full, read-only folder...)
void write_file_atomic(const std::string& path, std::string_view content);

/// True when an output written to `path` lands on this process's standard output: "-", or a
/// path that is the same file as fd 1 (e.g. /dev/stdout, /proc/self/fd/1). Commands use it to
/// keep their summary off stdout, where it would corrupt the JSON/CSV going there.
bool writes_to_stdout(const std::string& path);

/// Checks the output flags of one command, `{{"--json", json}, {"--csv", csv}, ...}` (empty paths
/// are not given): at most one may be "-". Returns whether one of them goes to standard output
/// (writes_to_stdout).
/// \throw InputError(the second "-" output's name, "only one output can be '-' (standard output); <the first's> already is")
bool check_stdout_outputs(const std::vector<std::pair<std::string, std::string>>& flag_paths);

}  // namespace lipbench
