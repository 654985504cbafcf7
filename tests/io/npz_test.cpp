// .npz reading against archives written by numpy (np.savez, np.savez_compressed), a zip64
// archive numpy reads, and corrupted ones (tools/fixtures/npy_fixtures.py).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "core/error.hpp"
#include "io/npz.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::io;
using Catch::Contains;

namespace {

std::string fx(const std::string& name) { return test::fixture("npy/" + name); }

const nlohmann::json& expected() {
  static const nlohmann::json j = [] {
    std::ifstream f(fx("expected.json"));
    REQUIRE(f.good());
    return nlohmann::json::parse(f);
  }();
  return j;
}

void check_member(const NdArray& a, const std::string& key) {
  INFO(key);
  REQUIRE(expected().contains(key));
  const auto& e = expected()[key];
  CHECK(a.shape == e["shape"].get<std::vector<int64_t>>());
  CHECK(a.dtype.descr() == e["descr"].get<std::string>());
  const auto values = e["values"].get<std::vector<double>>();
  const auto d = a.to_double();
  REQUIRE(d.size() == values.size());
  for (size_t i = 0; i < d.size(); ++i) CHECK(d[i] == values[i]);
  const auto f = a.to_float();
  const auto v32 = e["values_f32"].get<std::vector<double>>();
  for (size_t i = 0; i < f.size(); ++i) CHECK(f[i] == static_cast<float>(v32[i]));
}

/// True when `p` lies inside a memory mapping of `file` (read from /proc/self/maps).
bool inside_mapping_of(const void* p, const std::string& file) {
  const std::string want = std::filesystem::canonical(file).string();
  std::ifstream maps("/proc/self/maps");
  std::string line;
  const auto addr = reinterpret_cast<uintptr_t>(p);
  while (std::getline(maps, line)) {
    std::istringstream ls(line);
    std::string range, perms, off, dev, inode, path;
    ls >> range >> perms >> off >> dev >> inode;
    std::getline(ls, path);
    path.erase(0, path.find_first_not_of(' '));
    const size_t dash = range.find('-');
    const uintptr_t lo = std::stoull(range.substr(0, dash), nullptr, 16);
    const uintptr_t hi = std::stoull(range.substr(dash + 1), nullptr, 16);
    if (addr >= lo && addr < hi && path == want) return true;
  }
  return false;
}

std::string slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

}  // namespace

TEST_CASE("read_npz matches numpy for np.savez, np.savez_compressed and zip64", "[npz]") {
  for (const std::string name : {"savez.npz", "savez_compressed.npz"}) {
    auto arrs = read_npz(fx(name));
    REQUIRE(arrs.size() == 3);
    for (const std::string k : {"a", "b", "c"}) {
      REQUIRE(arrs.count(k) == 1);
      check_member(arrs.at(k), name + ":" + k);
      CHECK(arrs.at(k).source == fx(name) + "[" + k + ".npy]");
    }
    CHECK(arrs.at("c").fortran_order);
    CHECK(list_npz(fx(name)) == std::vector<std::string>{"a", "b", "c"});
  }
  auto z = read_npz(fx("zip64.npz"));
  REQUIRE(z.size() == 2);
  check_member(z.at("a"), "zip64.npz:a");
  check_member(z.at("b"), "zip64.npz:b");
  CHECK(list_npz(fx("zip64.npz")) == std::vector<std::string>{"a", "b"});
}

TEST_CASE("stored npz members point into the archive's map, deflated ones are owned", "[npz]") {
  const auto size = std::filesystem::file_size(fx("savez.npz"));
  auto arrs = read_npz(fx("savez.npz"));
  // A stored member's bytes appear verbatim in the archive; owner keeps the map alive.
  const std::string file = slurp(fx("savez.npz"));
  REQUIRE(file.size() == size);
  const NdArray& a = arrs.at("a");
  CHECK(file.find(std::string(reinterpret_cast<const char*>(a.bytes), a.nbytes)) != std::string::npos);
  CHECK(a.owner != nullptr);
  CHECK(inside_mapping_of(a.bytes, fx("savez.npz")));
  auto c = read_npz(fx("savez_compressed.npz"));
  CHECK_FALSE(inside_mapping_of(c.at("a").bytes, fx("savez_compressed.npz")));
  CHECK(c.at("a").to_double() == arrs.at("a").to_double());
}

TEST_CASE("malformed npz archives are FormatErrors naming the file, member and problem", "[npz]") {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"bad_crc_stored.npz", "member 'a.npy': CRC-32 mismatch"},
      {"bad_crc_deflated.npz", "member 'b.npy': CRC-32 mismatch"},
      {"bomb_size.npz", "member 'b.npy': declared size 4294967280 bytes cannot come from"},
      {"truncated.npz", "no end-of-central-directory record"},
      {"truncated_tail.npz", "no end-of-central-directory record"},
      {"garbage.npz", "no end-of-central-directory record"},
      {"lying_member.npz", "member 'huge.npy': npy data is truncated: shape (1000000000000, 125) of <f8 needs "
                           "1000000000000000 bytes"},
      {"not_npy_member.npz", "member 'readme.txt' is not an .npy array"},
      {"bzip2_member.npz", "member 'x.npy': unsupported compression method 12"},
      {"object_member.npz", "member 'o.npy': dtype '|O': object arrays"},
      {"d_f4_le_c.npy", "not a zip/npz archive"},
      {"empty.npy", "not a zip/npz archive (0 bytes, too short)"},
  };
  for (const auto& [name, problem] : cases) {
    const std::string p = fx(name);
    INFO(name);
    CHECK_THROWS_AS(read_npz(p), FormatError);
    CHECK_THROWS_WITH(read_npz(p), Contains(p + ": ") && Contains(problem));
  }
  const std::string p = fx("corrupt_deflate.npz");
  CHECK_THROWS_AS(read_npz(p), FormatError);
  CHECK_THROWS_WITH(read_npz(p), Contains(p + ": member 'b.npy': ") &&
                                     (Contains("corrupt compressed data") || Contains("CRC-32 mismatch")));
  CHECK_THROWS_AS(list_npz(fx("truncated.npz")), FormatError);
  CHECK_THROWS_AS(read_npz(fx("does_not_exist.npz")), InputError);
}

TEST_CASE("every truncation and random corruption of an npz fails cleanly", "[npz]") {
  test::ScratchDir d("npz-fuzz");
  for (const std::string name : {"savez.npz", "savez_compressed.npz", "zip64.npz"}) {
    const std::string good = slurp(fx(name));
    int serial = 0;
    for (size_t n = 0; n < good.size(); n += 11) {
      const std::string p = d / (std::to_string(serial++) + "p.npz");
      std::ofstream(p, std::ios::binary) << good.substr(0, n);
      INFO(name << " prefix " << n);
      CHECK_THROWS_AS(read_npz(p), FormatError);
    }
    std::mt19937 rng(777);
    int refused = 0;
    for (int trial = 0; trial < 150; ++trial) {
      std::string b = good;
      for (int k = 0; k < 3; ++k) b[rng() % b.size()] = static_cast<char>(rng() % 256);
      const std::string p = d / (std::to_string(serial++) + "m.npz");
      std::ofstream(p, std::ios::binary) << b;
      try {
        auto arrs = read_npz(p);
        for (auto& [k, a] : arrs) (void)a.to_double();  // whatever was accepted is consistent
      } catch (const FormatError&) {
        ++refused;
      }
    }
    INFO(name);
    CHECK(refused > 50);
  }
}

}  // namespace LIPBENCH_UNITY_ID
