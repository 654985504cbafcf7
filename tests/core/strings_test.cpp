// core/strings.hpp: the list and field splitters.
#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "core/strings.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using V = std::vector<std::string>;

TEST_CASE("split_on keeps empty fields, split_commas drops them", "[core][strings]") {
  CHECK(split_on("M003_001_0_0", '_') == V{"M003", "001", "0", "0"});
  CHECK(split_on("a__b", '_') == V{"a", "", "b"});
  CHECK(split_on("_a_", '_') == V{"", "a", ""});
  CHECK(split_on("", ',') == V{""});
  CHECK(split_on("shape300,exp100,", ',') == V{"shape300", "exp100", ""});
  CHECK(split_on("no separator", ',') == V{"no separator"});
  CHECK(split_commas("static,,ridge,") == V{"static", "ridge"});
}

}  // namespace LIPBENCH_UNITY_ID
