#include <catch2/catch.hpp>
#include <fcntl.h>
#include <poll.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

TEST_CASE("AtomicFile leaves nothing behind unless committed", "[core]") {
  test::ScratchDir dir("atomic");
  std::string target = dir / "out.json";
  {
    AtomicFile f(target);
    std::ofstream(f.temp_path()) << "partial";
    CHECK(std::filesystem::exists(f.temp_path()));
  }
  CHECK_FALSE(std::filesystem::exists(target));
  CHECK(std::distance(std::filesystem::directory_iterator(dir.path), {}) == 0);

  write_file_atomic(target, "hello");
  std::ifstream in(target);
  std::string s;
  in >> s;
  CHECK(s == "hello");
}

TEST_CASE("write_file_atomic into a missing folder is an IOError", "[core]") {
  test::ScratchDir dir("atomic2");
  CHECK_THROWS_AS(write_file_atomic(dir / "no/such/dir/out.json", "x"), IOError);
}

// ------------------------------------------------------------ destinations that are not files
namespace {

/// Reads a FIFO in a background thread until the writer closes it (or 20 s pass, so a missing
/// fix — the FIFO renamed over, never opened — fails the test instead of hanging it).
struct FifoReader {
  std::string data;
  std::thread thread;
  explicit FifoReader(const std::string& path) {
    // Opened here, non-blocking, so the writer's open() finds a reader at once.
    const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    REQUIRE(fd >= 0);
    thread = std::thread([this, fd] {
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      bool writer_seen = false;
      while (std::chrono::steady_clock::now() < deadline) {
        pollfd p{fd, POLLIN, 0};
        if (::poll(&p, 1, 100) <= 0) continue;
        char buf[4096];
        const ssize_t n = ::read(fd, buf, sizeof buf);
        if (n > 0) {
          data.append(buf, static_cast<size_t>(n));
          writer_seen = true;
        } else if (n == 0 && (writer_seen || (p.revents & POLLHUP))) {
          break;  // the writer closed it
        } else if (n == 0) {
          std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
      }
      ::close(fd);
    });
  }
  std::string wait() {
    thread.join();
    return data;
  }
};

std::string slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
bool is_fifo(const std::string& p) { return std::filesystem::is_fifo(std::filesystem::symlink_status(p)); }
bool is_link(const std::string& p) { return std::filesystem::is_symlink(std::filesystem::symlink_status(p)); }
size_t entries(const std::filesystem::path& d) {
  return static_cast<size_t>(std::distance(std::filesystem::directory_iterator(d), {}));
}

}  // namespace

TEST_CASE("AtomicFile writes into a FIFO in place, never renames over it", "[core]") {
  test::ScratchDir dir("atomic-fifo");
  const std::string fifo = dir / "pipe";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  const std::string content = "{\"a\": 1}\n" + std::string(200000, 'x');  // more than a pipe buffer
  FifoReader reader(fifo);
  write_file_atomic(fifo, content);
  CHECK(reader.wait() == content);
  CHECK(is_fifo(fifo));
  CHECK(entries(dir.path) == 1);  // no temp file beside it
}

TEST_CASE("AtomicFile through a symlink to a FIFO: the link and the FIFO survive", "[core]") {
  test::ScratchDir dir("atomic-fifo-link");
  const std::string fifo = dir / "pipe", link = dir / "out.json";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  std::filesystem::create_symlink("pipe", link);  // relative, as `ln -s pipe out.json` makes it
  FifoReader reader(fifo);
  {
    // commit_together (eval's several outputs) takes the same path
    AtomicFile f(link);
    CHECK(f.streams());
    f.write("hello\n");
    commit_together({&f});
  }
  CHECK(reader.wait() == "hello\n");
  CHECK(is_link(link));
  CHECK(is_fifo(fifo));
  CHECK(entries(dir.path) == 2);
}

TEST_CASE("AtomicFile into /dev/null writes in place, the device stays a device", "[core]") {
  test::ScratchDir dir("atomic-null");
  // First through a symlink in the scratch folder: without the fix the link, not /dev/null, would
  // be replaced; the REQUIREs stop the test before /dev/null itself is touched.
  const std::string link = dir / "null.json";
  std::filesystem::create_symlink("/dev/null", link);
  write_file_atomic(link, "discarded");
  REQUIRE(is_link(link));
  REQUIRE(std::filesystem::is_character_file("/dev/null"));
  AtomicFile f("/dev/null");
  REQUIRE(f.streams());  // guard: only a streaming AtomicFile is ever committed to /dev/null
  f.write("also discarded");
  f.commit();
  CHECK(std::filesystem::is_character_file(std::filesystem::symlink_status("/dev/null")));
  CHECK(slurp("/dev/null").empty());
}

TEST_CASE("AtomicFile through a symlink to a regular file renames beside the target, the link survives", "[core]") {
  test::ScratchDir dir("atomic-link");
  std::filesystem::create_directories(dir.path / "store");
  const std::string target = dir / "store/real.json", link = dir / "out.json";
  { std::ofstream(target) << "old"; }
  std::filesystem::create_symlink("store/real.json", link);
  write_file_atomic(link, "new");
  CHECK(is_link(link));
  CHECK(std::filesystem::read_symlink(link) == "store/real.json");
  CHECK(slurp(target) == "new");
  CHECK(entries(dir.path / "store") == 1);  // the temp file went beside the target and was renamed
  CHECK(entries(dir.path) == 2);
  // a dangling link: the target is created, the link kept
  const std::string dangling = dir / "later.json";
  std::filesystem::create_symlink("store/later-target.json", dangling);
  write_file_atomic(dangling, "made");
  CHECK(is_link(dangling));
  CHECK(slurp(dir / "store/later-target.json") == "made");
}

TEST_CASE("'-' is standard output, and at most one output may be '-'", "[core]") {
  CHECK(writes_to_stdout("-"));
  CHECK_FALSE(writes_to_stdout(""));
  CHECK(AtomicFile("-").streams());
  test::ScratchDir dir("atomic-dash");
  CHECK_FALSE(writes_to_stdout(dir / "r.json"));
  CHECK(check_stdout_outputs({{"--json", "-"}, {"--csv", dir / "r.csv"}, {"--markdown", ""}}));
  CHECK_FALSE(check_stdout_outputs({{"--json", dir / "r.json"}, {"--csv", ""}}));
  CHECK_THROWS_AS(check_stdout_outputs({{"--json", "-"}, {"--csv", "-"}}), InputError);
  CHECK_THROWS_WITH(check_stdout_outputs({{"--json", "-"}, {"--csv", "-"}}),
                    Catch::Contains("--csv") && Catch::Contains("--json already is"));
}

}  // namespace LIPBENCH_UNITY_ID
