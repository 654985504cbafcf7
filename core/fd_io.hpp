#pragma once
/// \file fd_io.hpp
/// Writing a whole buffer to a file descriptor, the one loop every writer of lipbench uses
/// (npy, safetensors, the synthetic dataset, atomic files).
///
///   int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
///   write_all(fd, header.data(), header.size(), "out/x.npy");   // errors name the final path
#include <cstddef>
#include <string>

namespace lipbench {

/// Writes the `n` bytes at `data` to `fd`: retries after EINTR, continues after short writes, and
/// writes at most 1 GiB per call (Linux's write(2) moves at most 0x7ffff000 bytes; a smaller,
/// fixed step keeps the loop the same on every system).
/// \throw IOError(path, "cannot write: <strerror>") for a failed write (ENOSPC, EIO, ...), and
///        IOError(path, "cannot write: the system wrote nothing") when write(2) returns 0 for a
///        non-empty request (it would otherwise loop for ever). `path` is the file the user knows,
///        e.g. the final path of an AtomicFile. The descriptor is left open either way.
void write_all(int fd, const void* data, size_t n, const std::string& path);

}  // namespace lipbench
