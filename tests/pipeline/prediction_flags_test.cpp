// prediction_conventions from the small PredictionFlags struct (pipeline/prediction_checks.hpp),
// and prediction_flags, which takes them from an EvalRequest (pipeline/evaluate.hpp).
#include <catch2/catch.hpp>

#include <string>

#include "core/error.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/prediction_checks.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::pipeline;

namespace {

PredictionFlags flags_with(const std::string& units, const std::string& resample) {
  PredictionFlags f;
  f.units = units;
  f.resample = resample;
  return f;
}

}  // namespace

TEST_CASE("prediction_conventions reads the prediction options", "[pipeline][prediction_checks]") {
  PredictionFlags f = flags_with("mm", "linear");
  f.offsets = true;
  f.fps = 25;
  f.fps_given = true;
  f.sanity_checks = false;
  const PredictionConventions c = prediction_conventions(f);
  CHECK(c.to_metres == 0.001);  // 1 mm = 1/1000 m
  CHECK(c.offsets);
  CHECK(c.fps == 25);
  CHECK(c.fps_given);
  CHECK_FALSE(c.checks);
  CHECK(c.resample.size() == 6);  // "linear"
  CHECK(prediction_conventions(flags_with("", "")).to_metres == 1.0);  // empty = metres
  CHECK(prediction_conventions(flags_with("cm", "")).to_metres == 0.01);
  CHECK(prediction_conventions(flags_with("m", "")).checks);
}

TEST_CASE("prediction_conventions refuses an unknown unit or resampling, naming the flag", "[pipeline][prediction_checks]") {
  const PredictionFlags km = flags_with("km", "");
  CHECK_THROWS_WITH(prediction_conventions(km), "pred_units: expected m, cm or mm, got 'km'");
  const PredictionFlags cubic = flags_with("m", "cubic");
  CHECK_THROWS_WITH(prediction_conventions(cubic), "pred_resample: expected linear, got 'cubic'");
}

TEST_CASE("prediction_flags takes the pred_* options of an EvalRequest", "[pipeline][prediction_checks]") {
  EvalRequest r;
  r.pred_offsets = true;
  r.pred_fps = 60;
  r.pred_fps_given = true;
  r.no_sanity_checks = true;
  const PredictionFlags f = prediction_flags(r);
  CHECK(f.offsets);
  CHECK(f.fps == 60);
  CHECK(f.fps_given);
  CHECK_FALSE(f.sanity_checks);
  CHECK(prediction_conventions(f).to_metres == 1.0);  // EvalRequest's default unit: metres
}

}  // namespace LIPBENCH_UNITY_ID
