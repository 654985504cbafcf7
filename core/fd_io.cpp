#include "core/fd_io.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "core/error.hpp"

namespace lipbench {

void write_all(int fd, const void* data, size_t n, const std::string& path) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = ::write(fd, p, std::min<size_t>(n, size_t{1} << 30));
    if (w < 0) {
      if (errno == EINTR) continue;
      throw IOError(path, std::string("cannot write: ") + std::strerror(errno));
    }
    if (w == 0) throw IOError(path, "cannot write: the system wrote nothing");
    p += w;
    n -= static_cast<size_t>(w);
  }
}

}  // namespace lipbench
