// core/huge_pages.hpp: advice only, so the values are what a plain vector holds.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdint>
#include <vector>

#include "core/huge_pages.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

TEST_CASE("huge_vector holds n zeros whatever its size, and the advice takes anything", "[core][huge_pages]") {
  for (const size_t n : {size_t{0}, size_t{1}, size_t{1000}, (size_t{5} << 20) / sizeof(float), (size_t{9} << 20) / sizeof(float) + 3}) {
    INFO(n);
    std::vector<float> v = huge_vector<float>(n);
    REQUIRE(v.size() == n);
    CHECK(std::all_of(v.begin(), v.end(), [](float x) { return x == 0.0f; }));
    for (size_t i = 0; i < n; i += 4096) v[i] = static_cast<float>(i);  // writable
    if (n > 0) CHECK(v[0] == 0.0f);
  }
  advise_huge_pages(nullptr, size_t{64} << 20);
  std::vector<uint8_t> small(100);
  advise_huge_pages(small.data(), small.size());
  CHECK(small[0] == 0);
}

}  // namespace LIPBENCH_UNITY_ID
