#pragma once
/// \file sha256.hpp
/// SHA-256 (FIPS 180-4) for provenance hashes of regions and input files.
///
///   Sha256 h; h.update(buf, n); std::string hex = h.hex();
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

namespace lipbench {

class Sha256 {
 public:
  Sha256();
  void update(const void* data, size_t n);
  /// Finishes and returns the 32-byte digest; the object must not be updated afterwards.
  std::array<uint8_t, 32> digest();
  /// Finishes and returns the digest as 64 lowercase hex characters.
  std::string hex();

 private:
  void block(const uint8_t* p);
  std::array<uint32_t, 8> h_;
  std::array<uint8_t, 64> buf_{};
  size_t buf_len_ = 0;
  uint64_t total_ = 0;
};

std::string sha256_hex(const void* data, size_t n);
/// Hash of a whole file, streamed. \throw InputError when it cannot be read.
std::string sha256_file(const std::string& path);

}  // namespace lipbench
