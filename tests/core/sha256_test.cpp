#include <catch2/catch.hpp>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"
#include "core/sha256.hpp"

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
