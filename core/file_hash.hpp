#pragma once
/// \file file_hash.hpp
/// The SHA-256 of a large input file (the model `lipbench run` records in run.json) without
/// paying for it on every run (docs/RUNNER.md "Model hash"):
/// - a cache of file hashes, one small entry file per file hashed, keyed by the file's identity:
///   device, inode, size, and modification and status-change times to the nanosecond. A file that
///   is rewritten, truncated, touched, chmod-ed or replaced by another file has another identity
///   and is hashed again. The cache lives in $XDG_CACHE_HOME/lipbench/sha256 (an absolute
///   XDG_CACHE_HOME only, as the XDG base-directory spec says), else ~/.cache/lipbench/sha256;
///   LIPBENCH_HASH_CACHE=0 turns it off. An entry is written to a temporary file and renamed
///   into place; an entry that is missing, unreadable, corrupt or of another identity is a miss,
///   never an error, and a cache folder that cannot be written is not used.
/// - FileHashTask: the hash computed by a background thread while the caller works.
///
///   FileHashTask hash("imitator.safetensors");   // opened now; from the cache or hashed meanwhile
///   ... load the model, compute ...
///   std::string sha = hash.result().get();       // waits; InputError when the file cannot be read
#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <future>
#include <string>
#include <thread>

namespace lipbench {

/// What the cache keys an entry by: the file as `fstat` sees it.
struct FileIdentity {
  uint64_t dev = 0, ino = 0;
  int64_t size = 0;
  int64_t mtime_sec = 0, mtime_nsec = 0, ctime_sec = 0, ctime_nsec = 0;
  bool operator==(const FileIdentity&) const = default;
};
/// The identity of the open file `fd`. \throw InputError naming `path` when fstat fails
FileIdentity file_identity(int fd, const std::string& path);

/// Files smaller than this are hashed without the cache (a few ms at most; their entries would
/// only fill the folder).
inline constexpr int64_t kHashCacheMinSize = int64_t(16) << 20;

struct HashCacheOptions {
  std::string dir;  ///< the entries' folder (created on first store); empty: no cache
  int64_t min_size = kHashCacheMinSize;
};

/// The cache as documented above, for this process's environment: dir is "" when
/// LIPBENCH_HASH_CACHE is "0" or neither XDG_CACHE_HOME (absolute) nor HOME is set.
HashCacheOptions default_hash_cache();

/// The cached SHA-256 of a file of identity `id`, or "" when the cache has no valid entry for it.
std::string hash_cache_lookup(const HashCacheOptions& cache, const FileIdentity& id);
/// Stores `sha256` (64 hex digits) for `id`; failures are ignored (the cache is an optimisation).
void hash_cache_store(const HashCacheOptions& cache, const FileIdentity& id, const std::string& sha256);

/// SHA-256 of the open file `fd` (read from offset 0), from the cache when it has the file's
/// identity, else hashed and stored. Not stored: a file smaller than cache.min_size, one whose
/// identity changed while it was hashed, or one modified less than 2 s before the hash started
/// (a write within the file system's timestamp granularity could then leave the identity
/// unchanged). `stop` as in sha256_fd. \throw InputError naming `path` when it cannot be read
std::string sha256_fd_cached(int fd, const std::string& path, const HashCacheOptions& cache,
                             const std::atomic<bool>* stop = nullptr);
/// The same for a path, with default_hash_cache(). \throw InputError when it cannot be opened or read
std::string sha256_file_cached(const std::string& path);

/// The SHA-256 of a file, computed while the caller does other work. The file is opened and
/// looked up in the cache by the constructor (microseconds); on a miss a thread hashes it.
/// The destructor stops the thread (within one 256 KiB read) and joins it, so that an early
/// error return does not wait for the hash.
class FileHashTask {
 public:
  explicit FileHashTask(const std::string& path, HashCacheOptions cache = default_hash_cache());
  /// The same for a file the caller has open (`fd`, duplicated here; the caller keeps and closes its
  /// own): the hash is of that file, whatever `path` names by the time it is read (a file renamed
  /// over it, a new inode); `path` names it in errors.
  FileHashTask(int fd, const std::string& path, HashCacheOptions cache = default_hash_cache());
  ~FileHashTask();
  FileHashTask(const FileHashTask&) = delete;
  FileHashTask& operator=(const FileHashTask&) = delete;
  /// The hex digest; get() waits and rethrows the InputError of a file that cannot be opened or
  /// read. Valid while the task lives (after it, get() on an unfinished result throws
  /// std::future_error).
  std::shared_future<std::string> result() const { return result_; }

 private:
  void start(const std::string& path, HashCacheOptions cache);
  std::promise<std::string> promise_;
  std::shared_future<std::string> result_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  int fd_ = -1;
};

}  // namespace lipbench
