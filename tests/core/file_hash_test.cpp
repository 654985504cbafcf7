// core/file_hash.hpp: the cache of file hashes (keyed by device, inode, size, mtime and ctime; a
// changed file is re-hashed; a corrupt entry is ignored) and FileHashTask. Expected digests are
// Python's hashlib; a fake digest planted in an entry shows whether the cache was consulted.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>

#include "core/error.hpp"
#include "core/file_hash.hpp"
#include "test_files.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
namespace fs = std::filesystem;

namespace {

void write_file(const std::string& path, const std::string& content) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << content;
}

/// Sets the file's modification time to `sec` seconds after the epoch (and its ctime to now).
void set_mtime(const std::string& path, int64_t sec, long nsec = 0) {
  timespec t[2] = {{static_cast<time_t>(sec), nsec}, {static_cast<time_t>(sec), nsec}};
  REQUIRE(::utimensat(AT_FDCWD, path.c_str(), t, 0) == 0);
}

constexpr int64_t kAnHourAgo = -3600;
int64_t an_hour_ago() { return static_cast<int64_t>(::time(nullptr)) + kAnHourAgo; }

FileIdentity identity_of(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  REQUIRE(fd >= 0);
  FileIdentity id = file_identity(fd, path);
  ::close(fd);
  return id;
}

std::string hash_cached(const std::string& path, const HashCacheOptions& cache) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  REQUIRE(fd >= 0);
  std::string h = sha256_fd_cached(fd, path, cache);
  ::close(fd);
  return h;
}

/// The entry file of `path` in `cache` (named <device>-<inode>).
std::string entry_path(const HashCacheOptions& cache, const std::string& path) {
  const FileIdentity id = identity_of(path);
  return cache.dir + "/" + std::to_string(id.dev) + "-" + std::to_string(id.ino);
}

const std::string kFake(64, 'e');  // no file's digest: seen only when the entry was used

/// Sets or unsets an environment variable for the scope.
struct ScopedEnv {
  std::string name;
  std::optional<std::string> old;
  ScopedEnv(std::string n, const char* value) : name(std::move(n)) {
    if (const char* v = std::getenv(name.c_str())) old = v;
    if (value) ::setenv(name.c_str(), value, 1);
    else ::unsetenv(name.c_str());
  }
  ~ScopedEnv() {
    if (old) ::setenv(name.c_str(), old->c_str(), 1);
    else ::unsetenv(name.c_str());
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;
};

}  // namespace

TEST_CASE("hash cache: a file's digest is stored and found by its identity", "[core][hash_cache]") {
  test::ScratchDir dir("hash-cache");
  const HashCacheOptions cache{dir / "cache", 0};
  const std::string f = dir / "model.bin";
  write_file(f, std::string(100000, 'm'));
  set_mtime(f, an_hour_ago(), 123456789);
  const std::string want = test::hashlib_sha256(f);

  CHECK(hash_cached(f, cache) == want);  // a miss: hashed, then stored
  const std::string entry = entry_path(cache, f);
  REQUIRE(fs::exists(entry));
  // The entry names every part of the identity, mtime to the nanosecond.
  const FileIdentity id = identity_of(f);
  const std::string text = test::slurp(entry);
  CHECK_THAT(text, Catch::StartsWith("lipbench-sha256-cache-v1 dev=" + std::to_string(id.dev) + " ino=" +
                                     std::to_string(id.ino) + " size=100000 mtime=" + std::to_string(id.mtime_sec) +
                                     ".123456789 ctime="));
  CHECK_THAT(text, Catch::EndsWith(" sha256=" + want + "\n"));
  CHECK(hash_cache_lookup(cache, id) == want);
  CHECK(hash_cached(f, cache) == want);
  // No temporary file is left beside the entry.
  for (const auto& e : fs::directory_iterator(cache.dir)) CHECK(e.path().filename().string().rfind(".tmp-", 0) != 0);

  // The entry is what is used: a planted digest comes back as long as the identity holds.
  hash_cache_store(cache, id, kFake);
  CHECK(hash_cached(f, cache) == kFake);
}

TEST_CASE("hash cache: a changed mtime, size or content is hashed again", "[core][hash_cache]") {
  test::ScratchDir dir("hash-cache-change");
  const HashCacheOptions cache{dir / "cache", 0};
  const std::string f = dir / "model.bin";
  write_file(f, std::string(5000, 'a'));
  const int64_t t0 = an_hour_ago();
  set_mtime(f, t0, 500);

  SECTION("mtime, by one nanosecond") {
    hash_cache_store(cache, identity_of(f), kFake);
    REQUIRE(hash_cached(f, cache) == kFake);
    set_mtime(f, t0, 501);
    CHECK(hash_cached(f, cache) == test::hashlib_sha256(f));
  }
  SECTION("size, with the mtime put back") {
    hash_cache_store(cache, identity_of(f), kFake);
    REQUIRE(hash_cached(f, cache) == kFake);
    write_file(f, std::string(5001, 'a'));
    set_mtime(f, t0, 500);
    CHECK(hash_cached(f, cache) == test::hashlib_sha256(f));
  }
  SECTION("content of the same size, with the mtime put back (the ctime changed)") {
    const std::string first = hash_cached(f, cache);
    REQUIRE(first == test::hashlib_sha256(f));
    write_file(f, std::string(5000, 'b'));
    set_mtime(f, t0, 500);
    const std::string second = hash_cached(f, cache);
    CHECK(second == test::hashlib_sha256(f));
    CHECK(second != first);
  }
  SECTION("another file renamed over it (another inode)") {
    hash_cache_store(cache, identity_of(f), kFake);
    const std::string g = dir / "other.bin";
    write_file(g, std::string(5000, 'a'));
    set_mtime(g, t0, 500);
    fs::rename(g, f);
    CHECK(hash_cached(f, cache) == test::hashlib_sha256(f));
  }
}

TEST_CASE("hash cache: a corrupt or unreadable entry is ignored and replaced", "[core][hash_cache]") {
  test::ScratchDir dir("hash-cache-corrupt");
  const HashCacheOptions cache{dir / "cache", 0};
  const std::string f = dir / "model.bin";
  write_file(f, "some model bytes");
  set_mtime(f, an_hour_ago());
  const std::string want = test::hashlib_sha256(f);
  REQUIRE(hash_cached(f, cache) == want);
  const std::string entry = entry_path(cache, f);
  const std::string good = test::slurp(entry);
  REQUIRE(!good.empty());

  const std::string prefix = good.substr(0, good.size() - 65);
  for (const std::string& bad : {std::string(), std::string("garbage\n"), good.substr(0, good.size() / 2),
                                 good.substr(0, good.size() - 1),          // no newline
                                 good + "x",                               // trailing bytes
                                 prefix + std::string(63, 'e') + "\n",     // 63 digits
                                 prefix + std::string(64, 'E') + "\n",     // not lowercase hex
                                 prefix + std::string(63, 'e') + "g\n",    // not hex
                                 std::string(600, 'e'),                    // longer than any entry
                                 "lipbench-sha256-cache-v2" + good.substr(24)}) {  // another format
    INFO("entry " << bad);
    write_file(entry, bad);
    CHECK(hash_cached(f, cache) == want);
    CHECK(test::slurp(entry) == good);  // rewritten
  }
  SECTION("a folder in the entry's place") {
    fs::remove(entry);
    fs::create_directory(entry);
    CHECK(hash_cached(f, cache) == want);
  }
  SECTION("a symbolic link in the entry's place is not followed") {
    fs::remove(entry);
    write_file(dir / "elsewhere", prefix + kFake + "\n");
    fs::create_symlink(dir / "elsewhere", entry);
    CHECK(hash_cached(f, cache) == want);
  }
  SECTION("a cache folder that cannot be made") {
    write_file(dir / "a-file", "");
    const HashCacheOptions unusable{dir / "a-file/cache", 0};
    CHECK(hash_cached(f, unusable) == want);
  }
}

TEST_CASE("hash cache: not stored for small, just-modified or uncached files", "[core][hash_cache]") {
  test::ScratchDir dir("hash-cache-skip");
  const std::string f = dir / "model.bin";
  write_file(f, std::string(4096, 'z'));
  const std::string want = test::hashlib_sha256(f);
  SECTION("modified less than 2 s before: a write in the same timestamp tick could go unseen") {
    const HashCacheOptions cache{dir / "cache", 0};
    CHECK(hash_cached(f, cache) == want);
    CHECK_FALSE(fs::exists(entry_path(cache, f)));
  }
  SECTION("smaller than min_size: neither looked up nor stored") {
    set_mtime(f, an_hour_ago());
    const HashCacheOptions cache{dir / "cache", 4097};
    hash_cache_store(cache, identity_of(f), kFake);
    CHECK(hash_cached(f, cache) == want);
    CHECK(test::slurp(entry_path(cache, f)).find(kFake) != std::string::npos);  // left as it was
  }
  SECTION("no cache folder") {
    set_mtime(f, an_hour_ago());
    CHECK(hash_cached(f, HashCacheOptions{"", 0}) == want);
  }
}

TEST_CASE("hash cache: the folder comes from LIPBENCH_HASH_CACHE, XDG_CACHE_HOME and HOME", "[core][hash_cache]") {
  ScopedEnv home("HOME", "/home/someone");
  {
    ScopedEnv off("LIPBENCH_HASH_CACHE", nullptr), xdg("XDG_CACHE_HOME", "/var/cache/me");
    CHECK(default_hash_cache().dir == "/var/cache/me/lipbench/sha256");
    CHECK(default_hash_cache().min_size == kHashCacheMinSize);
  }
  {
    ScopedEnv off("LIPBENCH_HASH_CACHE", nullptr), xdg("XDG_CACHE_HOME", nullptr);
    CHECK(default_hash_cache().dir == "/home/someone/.cache/lipbench/sha256");
  }
  {  // a relative XDG_CACHE_HOME is ignored (XDG base-directory spec)
    ScopedEnv off("LIPBENCH_HASH_CACHE", nullptr), xdg("XDG_CACHE_HOME", "relative/cache");
    CHECK(default_hash_cache().dir == "/home/someone/.cache/lipbench/sha256");
  }
  {
    ScopedEnv off("LIPBENCH_HASH_CACHE", "0"), xdg("XDG_CACHE_HOME", "/var/cache/me");
    CHECK(default_hash_cache().dir.empty());
  }
  {
    ScopedEnv on("LIPBENCH_HASH_CACHE", "1"), xdg("XDG_CACHE_HOME", "/var/cache/me");
    CHECK(default_hash_cache().dir == "/var/cache/me/lipbench/sha256");
  }
  {
    ScopedEnv off("LIPBENCH_HASH_CACHE", nullptr), xdg("XDG_CACHE_HOME", nullptr), nohome("HOME", nullptr);
    CHECK(default_hash_cache().dir.empty());
  }
}

TEST_CASE("sha256_file_cached uses the cache of the environment", "[core][hash_cache]") {
  test::ScratchDir dir("hash-cache-env");
  const std::string f = dir / "model.bin";
  write_file(f, std::string(3000, 'q'));
  set_mtime(f, an_hour_ago());
  const std::string want = test::hashlib_sha256(f);
  ScopedEnv xdg("XDG_CACHE_HOME", (dir / "xdg").c_str());
  const HashCacheOptions cache{dir / "xdg/lipbench/sha256", 0};
  hash_cache_store(cache, identity_of(f), kFake);
  // 3000 bytes is below the default min_size: hashed, the planted entry not consulted.
  CHECK(sha256_file_cached(f) == want);
  CHECK_THROWS_AS(sha256_file_cached(dir / "missing"), InputError);
}

TEST_CASE("FileHashTask hashes in the background, answers from the cache, reports errors", "[core][hash_cache]") {
  test::ScratchDir dir("hash-task");
  const std::string f = dir / "model.bin";
  std::string bytes(3 * 1024 * 1024 + 5, '\0');
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(i * 7919 % 253);
  write_file(f, bytes);
  set_mtime(f, an_hour_ago());
  const std::string want = test::hashlib_sha256(f);
  const HashCacheOptions cache{dir / "cache", 0};
  {
    FileHashTask t(f, cache);
    CHECK(t.result().get() == want);
  }
  CHECK(hash_cache_lookup(cache, identity_of(f)) == want);  // stored by the task
  hash_cache_store(cache, identity_of(f), kFake);
  {
    FileHashTask t(f, cache);
    CHECK(t.result().get() == kFake);  // from the entry
  }
  {
    FileHashTask t(dir / "missing.bin", cache);
    CHECK_THROWS_AS(t.result().get(), InputError);
    CHECK_THROWS_WITH(t.result().get(), Catch::Contains("missing.bin"));
  }
  {  // destroyed before anyone waits (an early error return): stops and joins, no entry half-written
    FileHashTask t(f, HashCacheOptions{dir / "cache2", 0});
  }
  if (fs::exists(dir / "cache2"))
    for (const auto& e : fs::directory_iterator(dir / "cache2")) CHECK(test::slurp(e.path().string()).find(want) != std::string::npos);
}

TEST_CASE("FileHashTask from an open file hashes that file, not what its path names later", "[core][hash_cache]") {
  test::ScratchDir dir("hash-task-fd");
  const std::string f = dir / "model.bin", other = dir / "other.bin";
  write_file(f, std::string(1024 * 1024 + 3, 'a'));
  write_file(other, std::string(1024 * 1024 + 3, 'b'));
  const std::string want = test::hashlib_sha256(f);
  const int fd = ::open(f.c_str(), O_RDONLY | O_CLOEXEC);
  REQUIRE(fd >= 0);
  fs::rename(other, f);  // the path now names another file (another inode)
  {
    FileHashTask t(fd, f, HashCacheOptions{});
    ::close(fd);  // the task keeps its own duplicate
    CHECK(t.result().get() == want);
  }
  CHECK(want != test::hashlib_sha256(f));
  FileHashTask bad(-1, dir / "none.bin", HashCacheOptions{});
  CHECK_THROWS_WITH(bad.result().get(), Catch::Contains("none.bin"));
}

}  // namespace LIPBENCH_UNITY_ID
