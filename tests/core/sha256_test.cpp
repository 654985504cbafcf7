#include <catch2/catch.hpp>

#include <dlfcn.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"
#include "core/error.hpp"
#include "core/sha256.hpp"
#include "lazy/lazy.hpp"
#include "test_files.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

// Expected digests: FIPS 180-4 examples / Python's hashlib (independent of this code).
TEST_CASE("sha256 matches the FIPS 180-4 test vectors", "[core]") {
  CHECK(sha256_hex("", 0) == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  CHECK(sha256_hex("abc", 3) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  std::string two = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  CHECK(sha256_hex(two.data(), two.size()) ==
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  std::string million(1000000, 'a');
  CHECK(sha256_hex(million.data(), million.size()) ==
        "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST_CASE("sha256 gives the same digest however the input is split", "[core]") {
  std::string s(1000, 'x');
  for (size_t i = 0; i < s.size(); ++i) s[i] = static_cast<char>(i * 31 + 7);
  std::string whole = sha256_hex(s.data(), s.size());
  for (size_t cut : {1u, 55u, 56u, 63u, 64u, 65u, 500u}) {
    Sha256 h;
    h.update(s.data(), cut);
    h.update(s.data() + cut, s.size() - cut);
    CHECK(h.hex() == whole);
  }
}

TEST_CASE("Region sorts, de-duplicates and records it", "[core]") {
  Region r = Region::from_indices("lips", {5, 3, 3, 9, 5}, "masks.pkl");
  CHECK(r.indices == std::vector<int32_t>{3, 5, 9});
  CHECK(r.original_size == 5);
  CHECK(r.deduplicated());
  // hashlib.sha256(np.array([3,5,9], '<i4').tobytes()).hexdigest()
  CHECK(r.sha256() == "7516dc6a91e44f841899fd760d98b57f3b9418463acf6f12300aa9c586648ac4");
  CHECK_THROWS(Region::from_indices("bad", {-1, 2}, "f"));
}

namespace {

/// Deterministic bytes (a 32-bit LCG's high bytes), the same as the hashlib script below computes.
std::string lcg_bytes(size_t n) {
  std::string s(n, '\0');
  uint32_t x = 12345;
  for (size_t i = 0; i < n; ++i) {
    x = x * 1664525u + 1013904223u;
    s[i] = static_cast<char>(x >> 24);
  }
  return s;
}

/// Python's hashlib digests of lcg_bytes(n) for each n (an implementation independent of
/// lipbench's own code), written to files and hashed there.
std::vector<std::string> hashlib_digests(const test::ScratchDir& dir, const std::vector<size_t>& sizes) {
  std::string args;
  for (size_t n : sizes) {
    const std::string path = dir / ("b" + std::to_string(n));
    std::ofstream(path, std::ios::binary) << lcg_bytes(n);
    args += " " + path;
  }
  const std::string script = dir / "hash.py";
  std::ofstream(script) << "import hashlib, sys\n"
                           "for p in sys.argv[1:]:\n"
                           "    print(hashlib.sha256(open(p, 'rb').read()).hexdigest())\n";
  const test::RunResult r = test::run(std::string(LIPBENCH_PYTHON) + " " + script + args);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  std::vector<std::string> out;
  std::istringstream lines(r.out);
  for (std::string l; std::getline(lines, l);) out.push_back(l);
  REQUIRE(out.size() == sizes.size());
  return out;
}

std::string hash_in_pieces(Sha256Engine e, const std::string& s, size_t piece) {
  Sha256 h(e);
  for (size_t i = 0; i < s.size(); i += piece) h.update(s.data() + i, std::min(piece, s.size() - i));
  return h.hex();
}

}  // namespace

// Both engines, whole and in odd pieces, buffers and files, against hashlib: empty, around the
// 64-byte block and 56-byte padding boundaries, around sha256_hex's 1 MiB switch, and 5 MiB.
TEST_CASE("sha256: the built-in code and libcrypto give hashlib's digests", "[core][sha256]") {
  const std::vector<size_t> sizes = {0, 1, 3, 55, 56, 63, 64, 65, 119, 120, 1000, 65539, (1u << 20) - 1, 1u << 20,
                                     (1u << 20) + 17, 5u * (1u << 20) + 11};
  test::ScratchDir dir("sha256");
  const std::vector<std::string> want = hashlib_digests(dir, sizes);
  for (size_t k = 0; k < sizes.size(); ++k) {
    const std::string s = lcg_bytes(sizes[k]);
    INFO("size " << sizes[k]);
    for (Sha256Engine e : {Sha256Engine::builtin, Sha256Engine::fastest}) {
      INFO("engine " << (e == Sha256Engine::builtin ? "builtin" : "fastest"));
      Sha256 whole(e);
      whole.update(s.data(), s.size());
      CHECK(whole.hex() == want[k]);
      CHECK(hash_in_pieces(e, s, 7) == want[k]);
      CHECK(hash_in_pieces(e, s, 4099) == want[k]);
    }
    CHECK(sha256_hex(s.data(), s.size()) == want[k]);
    CHECK(sha256_file(dir / ("b" + std::to_string(sizes[k]))) == want[k]);
  }
  CHECK_THROWS_AS(sha256_file(dir / "missing"), InputError);
}

// Where libcrypto.so.3 can be loaded (Debian's libssl3, run.sh), the fast engine is libcrypto;
// where it cannot, the built-in code: the digests above are the same either way.
TEST_CASE("sha256: the fast engine is libcrypto exactly where libcrypto.so.3 loads", "[core][sha256]") {
  void* h = ::dlopen("libcrypto.so.3", RTLD_NOW | RTLD_LOCAL);
  const bool loadable = h != nullptr && ::dlsym(h, "EVP_DigestUpdate") != nullptr;
  Sha256 fast(Sha256Engine::fastest), own(Sha256Engine::builtin);
  CHECK(fast.uses_libcrypto() == loadable);
  CHECK_FALSE(own.uses_libcrypto());
  CHECK_THAT(sha256_fastest_engine(), Catch::StartsWith(loadable ? "libcrypto (OpenSSL " : "lipbench ("));
  if (h != nullptr) ::dlclose(h);
}

// The fallback's mechanism: an optional library that is missing, or lacks a function, gives
// nullptr instead of ending the process; a name that resolves outside the library (libc's
// malloc, found through libcrypto's dependencies) is not taken for the library's.
TEST_CASE("lazy::Library::try_symbol returns nullptr instead of exiting", "[core][lazy]") {
  static constinit lazy::Library missing("liblipbench-no-such-library.so.0");
  CHECK(missing.try_symbol("EVP_sha256") == nullptr);
  CHECK(missing.try_symbol("EVP_sha256") == nullptr);  // the failed load is remembered, still no exit
  static constinit lazy::Library crypto("libcrypto.so.3");
  if (::dlopen("libcrypto.so.3", RTLD_NOW | RTLD_LOCAL | RTLD_NOLOAD) == nullptr &&
      ::dlopen("libcrypto.so.3", RTLD_NOW | RTLD_LOCAL) == nullptr)
    LIPBENCH_SKIP("libcrypto.so.3 is not installed (Debian's libssl3)");
  CHECK(crypto.try_symbol("EVP_DigestUpdate") != nullptr);
  CHECK(crypto.try_symbol("lipbench_no_such_function") == nullptr);
  CHECK(crypto.try_symbol("malloc") == nullptr);
}

}  // namespace LIPBENCH_UNITY_ID
