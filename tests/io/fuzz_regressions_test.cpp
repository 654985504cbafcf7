// Regression tests for the findings of the libFuzzer targets (fuzz/, bench/fuzz.sh,
// docs/RELIABILITY.md "Fuzzing"). Each committed input under tests/fixtures/fuzz/<target>/ is fed
// to the real reader, which must give the specific lipbench error naming the file and the
// problem (or, where the input is valid, the right result) — never crash or throw anything else.
#include <catch2/catch.hpp>

#include <string>

#include "io/h5store.hpp"
#include "io/regions.hpp"
#include "test_errors.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using lipbench::test::catch_error;

namespace {

std::string fuzz_fixture(const std::string& target, const std::string& name) {
  return std::string(LIPBENCH_SOURCE_DIR) + "/tests/fixtures/fuzz/" + target + "/" + name;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

}  // namespace

// ---------------------------------------------------------------------------------- fuzz_h5attrs
// Files written by h5py (the fuzzer's inputs describe stores; these are the same attributes,
// minimised by hand).

TEST_CASE("fuzz_h5attrs: non-UTF-8 attribute name and value give printable JSON", "[io][fuzz]") {
  // crash-non-utf8-summary.fuzz: h5_summary() kept the raw bytes and `inspect --json`'s dump()
  // threw nlohmann::json::type_error 316. Invalid bytes are now U+FFFD.
  const std::string path = fuzz_fixture("fuzz_h5attrs", "non_utf8_attr.h5");
  nlohmann::json j = lipbench::io::h5_summary(path);
  std::string text;
  REQUIRE_NOTHROW(text = j.dump(2));
  const auto& attrs = j.at("attributes");
  REQUIRE(attrs.contains("name\xEF\xBF\xBD"));
  CHECK(attrs.at("name\xEF\xBF\xBD").get<std::string>() == "\xEF\xBF\xBD" "abc");
  CHECK(attrs.at("format").get<std::string>() == "lipbench-store");
}

TEST_CASE("fuzz_h5attrs: integer attributes beyond int64 are errors or doubles, not UB", "[io][fuzz]") {
  // Each was cast from double to long long/int64 for a message or the summary (undefined for
  // 2^64 - 1, UBSan float-cast-overflow).
  SECTION("format_version") {
    const std::string path = fuzz_fixture("fuzz_h5attrs", "huge_format_version.h5");
    auto e = catch_error([&] { (void)lipbench::io::read_store(path); });
    CHECK(e.kind == "FormatError");
    CHECK(contains(e.what, path + ": "));
    CHECK(contains(e.what, "format_version 1.84467e+19 is not supported"));
  }
  SECTION("lip_pair") {
    const std::string path = fuzz_fixture("fuzz_h5attrs", "huge_lip_pair.h5");
    auto e = catch_error([&] { (void)lipbench::io::read_store(path); });
    CHECK(e.kind == "FormatError");
    CHECK(contains(e.what, path + ": /regions: lip_pair index 1.84467e+19 is out of range"));
  }
  SECTION("original_size") {
    const std::string path = fuzz_fixture("fuzz_h5attrs", "huge_original_size.h5");
    auto e = catch_error([&] { (void)lipbench::io::read_store(path); });
    CHECK(e.kind == "FormatError");
    CHECK(contains(e.what, path + ": /regions/lips: original_size 1.84467e+19 is too large"));
  }
  SECTION("summary of a uint64 attribute") {
    const std::string path = fuzz_fixture("fuzz_h5attrs", "huge_int_attr.h5");
    nlohmann::json j = lipbench::io::h5_summary(path);
    CHECK(j.at("attributes").at("big").get<double>() == Approx(18446744073709551615.0));
  }
}

// ---------------------------------------------------------------------------------- fuzz_regions

TEST_CASE("fuzz_regions: a non-integer lip_pair entry in a region pickle names the file", "[io][fuzz]") {
  // lip_pair_str.pkl = pickle.dumps({'lips': [1, 2], 'lip_pair': ['a', 1]}, protocol=2). The
  // entry went through PyValue::as_int(), whose FormatError has no file ("expected int, got str").
  const std::string path = fuzz_fixture("fuzz_regions", "lip_pair_str.pkl");
  auto e = catch_error([&] { (void)lipbench::io::read_regions(path); });
  CHECK(e.kind == "FormatError");
  CHECK(e.what == path + ": lip_pair must hold two vertex indices, got a str entry");
}

}  // namespace LIPBENCH_UNITY_ID
