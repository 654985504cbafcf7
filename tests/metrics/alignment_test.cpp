// Frame alignment (METRICS.md "Frame alignment"): G[::k] for an integer fps ratio, then truncation
// of both to the shorter sequence.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "core/error.hpp"
#include "metrics/alignment.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using lipbench::InputError;
using lipbench::VertexArray;
using lipbench::metrics::align_frames;

namespace {

// T frames of V vertices whose every coordinate is the frame number (so strides are visible).
VertexArray numbered(int64_t T, int64_t V) {
  std::vector<float> buf(static_cast<size_t>(T * V * 3));
  for (int64_t t = 0; t < T; ++t)
    for (int64_t i = 0; i < V * 3; ++i) buf[static_cast<size_t>(t * V * 3 + i)] = static_cast<float>(t);
  return VertexArray::from_vector(std::move(buf), T, V);
}

}  // namespace

TEST_CASE("60 fps ground truth is strided gt[::2] without copying", "[metrics][alignment]") {
  VertexArray gt = numbered(10, 4), pred = numbered(5, 4);
  auto a = align_frames(pred, 30.0, gt, 60.0);
  REQUIRE(a.gt.frames == 5);
  REQUIRE(a.pred.frames == 5);
  CHECK(a.gt_stride == 2);
  CHECK(a.pred_stride == 1);
  CHECK(a.frames_dropped == 0);
  CHECK(a.pred_frames_in == 5);
  CHECK(a.gt_frames_in == 10);
  CHECK(a.fps == 30.0);
  CHECK(a.policy == "gt[::2], truncate to shorter");
  CHECK(a.gt.data == gt.data);  // a view
  CHECK(a.pred.data == pred.data);
  for (int64_t t = 0; t < 5; ++t) {
    CHECK(a.gt.frame(t)[0] == static_cast<float>(2 * t));  // frames 0, 2, 4, 6, 8
    CHECK(a.gt.frame(t)[11] == static_cast<float>(2 * t));
    CHECK(a.pred.frame(t)[0] == static_cast<float>(t));
  }
}

TEST_CASE("alignment truncates the longer side", "[metrics][alignment]") {
  SECTION("ground truth longer: 13 frames at 60 fps -> 7 strided, prediction has 5") {
    auto a = align_frames(numbered(5, 2), 30.0, numbered(13, 2), 60.0);
    CHECK(a.gt.frames == 5);
    CHECK(a.pred.frames == 5);
    CHECK(a.frames_dropped == 2);
    CHECK(a.gt.frame(4)[0] == 8.0f);
  }
  SECTION("prediction longer: 7 frames at 60 fps -> 4 strided (0,2,4,6), prediction has 5") {
    auto a = align_frames(numbered(5, 2), 30.0, numbered(7, 2), 60.0);
    CHECK(a.gt.frames == 4);
    CHECK(a.pred.frames == 4);
    CHECK(a.frames_dropped == 1);
    CHECK(a.gt.frame(3)[0] == 6.0f);
    CHECK(a.pred.frame(3)[0] == 3.0f);
  }
  SECTION("odd count: 11 frames at 60 fps -> 6 strided") {
    auto a = align_frames(numbered(6, 2), 30.0, numbered(11, 2), 60.0);
    CHECK(a.gt.frames == 6);
    CHECK(a.frames_dropped == 0);
    CHECK(a.gt.frame(5)[0] == 10.0f);
  }
}

TEST_CASE("equal frame rates only truncate", "[metrics][alignment]") {
  auto a = align_frames(numbered(8, 3), 30.0, numbered(6, 3), 30.0);
  CHECK(a.gt_stride == 1);
  CHECK(a.pred_stride == 1);
  CHECK(a.gt.frames == 6);
  CHECK(a.pred.frames == 6);
  CHECK(a.frames_dropped == 2);
  CHECK(a.policy == "same frame rate, truncate to shorter");
  CHECK(a.pred.frame(5)[0] == 5.0f);
}

TEST_CASE("a faster prediction is strided instead", "[metrics][alignment]") {
  auto a = align_frames(numbered(12, 2), 90.0, numbered(3, 2), 30.0);
  CHECK(a.pred_stride == 3);
  CHECK(a.gt_stride == 1);
  CHECK(a.pred.frames == 3);  // 12 frames at 90 fps -> 0, 3, 6, 9 -> truncated to 3
  CHECK(a.frames_dropped == 1);
  CHECK(a.fps == 30.0);
  CHECK(a.pred.frame(2)[0] == 6.0f);
  CHECK(a.policy == "pred[::3], truncate to shorter");
}

TEST_CASE("ratios within 1e-9 of an integer count as integer", "[metrics][alignment]") {
  auto a = align_frames(numbered(5, 1), 30.0, numbered(10, 1), 60.0 + 1e-12);
  CHECK(a.gt_stride == 2);
}

TEST_CASE("non-integer frame-rate ratios and bad rates are rejected", "[metrics][alignment]") {
  VertexArray x = numbered(4, 2);
  try {
    align_frames(x, 30.0, x, 25.0);
    FAIL("expected InputError");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()) == "frame rates: 30 and 25 are not in an integer ratio; resample first");
    CHECK(e.names_input());  // an in-memory input: a caller that knows the file re-locates it
    CHECK(e.file() == "frame rates");
  }
  CHECK_THROWS_AS(align_frames(x, 30.0, x, 59.9), InputError);
  CHECK_THROWS_AS(align_frames(x, 0.0, x, 60.0), InputError);
  CHECK_THROWS_AS(align_frames(x, 30.0, x, -60.0), InputError);
  CHECK_THROWS_AS(align_frames(x, std::numeric_limits<double>::quiet_NaN(), x, 60.0), InputError);
  CHECK_THROWS_AS(align_frames(x, 30.0, x, std::numeric_limits<double>::infinity()), InputError);
}

TEST_CASE("empty inputs align to empty views", "[metrics][alignment]") {
  auto a = align_frames(numbered(0, 2), 30.0, numbered(6, 2), 60.0);
  CHECK(a.pred.frames == 0);
  CHECK(a.gt.frames == 0);
  CHECK(a.frames_dropped == 3);
}

}  // namespace LIPBENCH_UNITY_ID
