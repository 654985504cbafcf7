// core/fd_io.hpp: write_all, against files read back and a device that is always full.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "core/error.hpp"
#include "core/fd_io.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

TEST_CASE("write_all writes every byte and names the path on failure", "[core][fd_io]") {
  const std::string path = (std::filesystem::temp_directory_path() / ("lipbench_fd_io_" + std::to_string(::getpid()))).string();
  std::string data(3 * 1024 * 1024 + 7, '\0');  // larger than a pipe or page: several write() calls may be needed
  for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<char>(i * 131 % 251);
  int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  REQUIRE(fd >= 0);
  write_all(fd, data.data(), data.size(), path);
  write_all(fd, "", 0, path);  // nothing to write: no call, no error
  REQUIRE(::close(fd) == 0);
  std::ifstream in(path, std::ios::binary);
  std::ostringstream back;
  back << in.rdbuf();
  CHECK(back.str() == data);
  std::remove(path.c_str());

  // /dev/full fails every write with ENOSPC: an IOError naming the path the caller gave
  // (Linux always has it: a container without it is a broken set-up, not a reason to pass unchecked.)
  fd = ::open("/dev/full", O_WRONLY | O_CLOEXEC);
  INFO("cannot open /dev/full: " << std::strerror(errno));
  REQUIRE(fd >= 0);
  CHECK_THROWS_AS(write_all(fd, data.data(), 10, "out/x.npy"), IOError);
  CHECK_THROWS_WITH(write_all(fd, data.data(), 10, "out/x.npy"),
                    Catch::Contains("out/x.npy: cannot write: No space left on device"));
  ::close(fd);

  // a closed descriptor: EBADF
  CHECK_THROWS_WITH(write_all(fd, data.data(), 10, "y.bin"), Catch::Contains("y.bin: cannot write:"));
}

}  // namespace LIPBENCH_UNITY_ID
