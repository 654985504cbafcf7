#include "core/sha256.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <vector>

#include "core/error.hpp"
#include "lazy/lazy.hpp"

namespace lipbench {
namespace {
constexpr std::array<uint32_t, 64> kK = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2};

inline uint32_t rotr(uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }

// OpenSSL's libcrypto, loaded on first use (lazy/lazy.hpp): the few EVP functions a digest needs,
// declared here so that building needs no OpenSSL headers (their prototypes are OpenSSL 3's
// <openssl/evp.h> and <openssl/crypto.h>; the EVP API is stable across 1.1 and 3).
constinit lazy::Library g_libcrypto("libcrypto.so.3");

struct Evp {
  void* (*ctx_new)() = nullptr;                                          // EVP_MD_CTX_new
  void (*ctx_free)(void*) = nullptr;                                     // EVP_MD_CTX_free
  const void* (*sha256)() = nullptr;                                     // EVP_sha256
  int (*init)(void*, const void*, void*) = nullptr;                      // EVP_DigestInit_ex
  int (*update)(void*, const void*, size_t) = nullptr;                   // EVP_DigestUpdate
  int (*final)(void*, unsigned char*, unsigned int*) = nullptr;          // EVP_DigestFinal_ex
  const char* (*version)(int) = nullptr;                                 // OpenSSL_version
  bool ok = false;
};

template <class F>
void bind(F& f, const char* name, bool& ok) {
  void* p = g_libcrypto.try_symbol(name);
  if (p == nullptr) ok = false;
  f = reinterpret_cast<F>(p);
}

/// The functions, or nullptr when libcrypto.so.3 cannot be loaded or lacks one of them.
const Evp* evp() {
  static const Evp e = [] {
    Evp r;
    r.ok = true;
    bind(r.ctx_new, "EVP_MD_CTX_new", r.ok);
    if (!r.ok) return r;  // not loadable: the other names are not looked up
    bind(r.ctx_free, "EVP_MD_CTX_free", r.ok);
    bind(r.sha256, "EVP_sha256", r.ok);
    bind(r.init, "EVP_DigestInit_ex", r.ok);
    bind(r.update, "EVP_DigestUpdate", r.ok);
    bind(r.final, "EVP_DigestFinal_ex", r.ok);
    bind(r.version, "OpenSSL_version", r.ok);
    return r;
  }();
  return e.ok ? &e : nullptr;
}

/// Buffers this large and larger are worth loading libcrypto for (about 1 ms, once per process).
constexpr size_t kFastestFrom = size_t(1) << 20;

}  // namespace

Sha256::Sha256(Sha256Engine engine)
    : h_{0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19} {
  if (engine != Sha256Engine::fastest) return;
  const Evp* e = evp();
  if (e == nullptr) return;
  ctx_ = e->ctx_new();
  if (ctx_ != nullptr && e->init(ctx_, e->sha256(), nullptr) != 1) {
    e->ctx_free(ctx_);
    ctx_ = nullptr;  // the built-in code then
  }
}

Sha256::~Sha256() {
  if (ctx_ != nullptr) evp()->ctx_free(ctx_);
}

void Sha256::block(const uint8_t* p) {
  uint32_t w[64];
  for (int i = 0; i < 16; ++i)
    w[i] = (uint32_t(p[4 * i]) << 24) | (uint32_t(p[4 * i + 1]) << 16) | (uint32_t(p[4 * i + 2]) << 8) |
           uint32_t(p[4 * i + 3]);
  for (int i = 16; i < 64; ++i) {
    uint32_t s0 = rotr(w[i - 15], 7) ^ rotr(w[i - 15], 18) ^ (w[i - 15] >> 3);
    uint32_t s1 = rotr(w[i - 2], 17) ^ rotr(w[i - 2], 19) ^ (w[i - 2] >> 10);
    w[i] = w[i - 16] + s0 + w[i - 7] + s1;
  }
  uint32_t a = h_[0], b = h_[1], c = h_[2], d = h_[3], e = h_[4], f = h_[5], g = h_[6], h = h_[7];
  for (int i = 0; i < 64; ++i) {
    uint32_t S1 = rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25);
    uint32_t ch = (e & f) ^ (~e & g);
    uint32_t t1 = h + S1 + ch + kK[i] + w[i];
    uint32_t S0 = rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22);
    uint32_t mj = (a & b) ^ (a & c) ^ (b & c);
    uint32_t t2 = S0 + mj;
    h = g; g = f; f = e; e = d + t1; d = c; c = b; b = a; a = t1 + t2;
  }
  h_[0] += a; h_[1] += b; h_[2] += c; h_[3] += d; h_[4] += e; h_[5] += f; h_[6] += g; h_[7] += h;
}

void Sha256::update(const void* data, size_t n) {
  if (ctx_ != nullptr) {
    if (n > 0 && evp()->update(ctx_, data, n) != 1) throw std::runtime_error("libcrypto: EVP_DigestUpdate failed");
    return;
  }
  auto p = static_cast<const uint8_t*>(data);
  total_ += n;
  if (buf_len_ > 0) {
    size_t take = std::min(n, 64 - buf_len_);
    std::memcpy(buf_.data() + buf_len_, p, take);
    buf_len_ += take; p += take; n -= take;
    if (buf_len_ == 64) { block(buf_.data()); buf_len_ = 0; }
  }
  while (n >= 64) { block(p); p += 64; n -= 64; }
  if (n > 0) { std::memcpy(buf_.data(), p, n); buf_len_ = n; }
}

std::array<uint8_t, 32> Sha256::digest() {
  if (ctx_ != nullptr) {
    std::array<uint8_t, 32> out{};
    unsigned int len = 0;
    if (evp()->final(ctx_, out.data(), &len) != 1 || len != out.size())
      throw std::runtime_error("libcrypto: EVP_DigestFinal_ex failed");
    return out;
  }
  uint64_t bits = total_ * 8;
  uint8_t pad = 0x80;
  update(&pad, 1);
  uint8_t zero = 0;
  while (buf_len_ != 56) update(&zero, 1);
  uint8_t len[8];
  for (int i = 0; i < 8; ++i) len[i] = static_cast<uint8_t>(bits >> (56 - 8 * i));
  update(len, 8);
  std::array<uint8_t, 32> out{};
  for (int i = 0; i < 8; ++i)
    for (int k = 0; k < 4; ++k) out[4 * i + k] = static_cast<uint8_t>(h_[i] >> (24 - 8 * k));
  return out;
}

std::string Sha256::hex() {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (uint8_t b : digest()) { s += d[b >> 4]; s += d[b & 15]; }
  return s;
}

std::string sha256_fastest_engine() {
  if (const Evp* e = evp()) return std::string("libcrypto (") + e->version(0) + ")";
  return "lipbench (libcrypto.so.3 not loadable)";
}

std::string sha256_hex(const void* data, size_t n) {
  Sha256 h(n >= kFastestFrom ? Sha256Engine::fastest : Sha256Engine::builtin);
  h.update(data, n);
  return h.hex();
}

std::string sha256_fd(int fd, const std::string& path, const std::atomic<bool>* stop) {
  ::posix_fadvise(fd, 0, 0, POSIX_FADV_SEQUENTIAL);
  Sha256 h(Sha256Engine::fastest);
  // 256 KiB: the chunk the kernel copies stays in the core's L2 cache while it is hashed.
  std::vector<char> buf(size_t(1) << 18);
  for (;;) {
    if (stop != nullptr && stop->load(std::memory_order_relaxed)) return {};
    const ssize_t n = ::read(fd, buf.data(), buf.size());
    if (n == 0) break;
    if (n < 0) {
      if (errno == EINTR) continue;
      throw InputError(path, std::string("read error while hashing: ") + std::strerror(errno));
    }
    h.update(buf.data(), static_cast<size_t>(n));
  }
  return h.hex();
}

std::string sha256_file(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw InputError(path, "cannot open for hashing");
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  return sha256_fd(fd, path, nullptr);
}

}  // namespace lipbench
