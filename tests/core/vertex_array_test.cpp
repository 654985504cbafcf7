#include <catch2/catch.hpp>
#include <vector>

#include "core/vertex_array.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

TEST_CASE("VertexArray views stride frames without copying", "[core]") {
  const int64_t T = 5, V = 2;
  std::vector<float> buf(T * V * 3);
  for (size_t i = 0; i < buf.size(); ++i) buf[i] = static_cast<float>(i);
  VertexArray a = VertexArray::from_vector(buf, T, V);
  VertexArray h = a.every(2);  // frames 0, 2, 4 as numpy's a[::2]
  REQUIRE(h.frames == 3);
  CHECK(h.frame(1) == a.frame(2));
  CHECK(h.frame_matrix(2)(1, 2) == Approx(4 * 6 + 5));
  CHECK(a.every(3).frames == 2);  // len(range(0,5,3))
  CHECK(a.first(10).frames == 5);
  CHECK(a.first(2).to_vector() == std::vector<float>(buf.begin(), buf.begin() + 12));
  CHECK_THROWS(a.every(0));
}

}  // namespace LIPBENCH_UNITY_ID
