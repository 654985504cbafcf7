#pragma once
// Reading files back in tests: whole text files and JSON, and the check that a fixture exists.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>

namespace lipbench::test {

/// The whole file as bytes ("" when it cannot be opened).
inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

/// Fails the test unless the generated fixture `path` exists. A missing fixture means the ctest
/// setup test `make_fixtures` (tools/make_fixtures.py) did not run or failed; a test that skipped
/// itself then would pass without checking anything.
inline void require_fixture(const std::string& path) {
  INFO("fixture " << path << " is missing: it is written by tools/make_fixtures.py (ctest's make_fixtures setup test)");
  REQUIRE(std::filesystem::exists(path));
}

/// Ends the current test case as skipped, for a precondition of the machine only (no permission
/// to mount a tmpfs, say), never for a missing fixture. ctest then reports the test as "Skipped",
/// not "Passed": tests/CMakeLists.txt sets SKIP_REGULAR_EXPRESSION to this marker.
#define LIPBENCH_SKIP(reason)                      \
  do {                                             \
    WARN("LIPBENCH_TEST_SKIPPED: " << reason);     \
    return;                                        \
  } while (0)

/// Parses a JSON file; the test fails when the file cannot be opened.
inline nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in.good());
  return nlohmann::json::parse(in);
}

}  // namespace lipbench::test
