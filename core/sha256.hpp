#pragma once
/// \file sha256.hpp
/// SHA-256 (FIPS 180-4) for provenance hashes of regions and input files.
///
///   Sha256 h; h.update(buf, n); std::string hex = h.hex();
///   std::string model = sha256_file("imitator.safetensors");   // libcrypto where the machine has it
///
/// Two engines compute the same digest. lipbench's own code (portable, about 200 MB/s) is what
/// small inputs use: a region's indices, eval's manifest. Large inputs (whole files, buffers of
/// 1 MiB and more) go through OpenSSL's libcrypto.so.3, loaded on first use with dlopen
/// (lazy/lazy.hpp, try_symbol): its SHA-NI / AVX2 code hashes 1.5 GB/s and more. Where
/// libcrypto.so.3 cannot be loaded, or lacks a function, lipbench's own code is used: the digest
/// is the same, only slower. docs/RUNNER.md "Model hash" has the figures.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>

namespace lipbench {

enum class Sha256Engine {
  builtin,  ///< lipbench's own implementation
  fastest,  ///< OpenSSL's libcrypto when it can be loaded, else builtin
};

class Sha256 {
 public:
  explicit Sha256(Sha256Engine engine = Sha256Engine::builtin);
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void update(const void* data, size_t n);
  /// Finishes and returns the 32-byte digest; the object must not be updated afterwards.
  std::array<uint8_t, 32> digest();
  /// Finishes and returns the digest as 64 lowercase hex characters.
  std::string hex();
  /// True when libcrypto computes this digest (Sha256Engine::fastest on a machine that has it).
  bool uses_libcrypto() const noexcept { return ctx_ != nullptr; }

 private:
  void block(const uint8_t* p);
  void* ctx_ = nullptr;  ///< libcrypto's EVP_MD_CTX, or null for the built-in code
  std::array<uint32_t, 8> h_;
  std::array<uint8_t, 64> buf_{};
  size_t buf_len_ = 0;
  uint64_t total_ = 0;
};

/// What Sha256Engine::fastest is on this machine: "libcrypto (OpenSSL 3.0.19 ...)" or
/// "lipbench (libcrypto.so.3 not loadable)".
std::string sha256_fastest_engine();

/// Digest of a buffer; buffers of 1 MiB and more with the fastest engine.
std::string sha256_hex(const void* data, size_t n);
/// Hash of a whole file, streamed, with the fastest engine. \throw InputError when it cannot be read.
std::string sha256_file(const std::string& path);
/// The same for an open file descriptor, read from its current offset to the end (not closed).
/// `stop`, when given, is polled between reads: once it is true, an empty string is returned.
/// `path` names the file in errors. \throw InputError when it cannot be read.
std::string sha256_fd(int fd, const std::string& path, const std::atomic<bool>* stop = nullptr);

}  // namespace lipbench
