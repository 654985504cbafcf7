// prediction_conventions from the small PredictionFlags struct (pipeline/prediction_checks.hpp),
// and prediction_flags, which takes them from an EvalRequest (pipeline/evaluate.hpp).
#include <catch2/catch.hpp>

#include "core/error.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/prediction_checks.hpp"

using namespace lipbench;
using namespace lipbench::pipeline;

TEST_CASE("prediction_conventions reads the prediction options", "[pipeline][prediction_checks]") {
  PredictionFlags f;
  f.units = "mm";
  f.offsets = true;
  f.fps = 25;
  f.fps_given = true;
  f.sanity_checks = false;
  f.resample = "linear";
  const PredictionConventions c = prediction_conventions(f);
  CHECK(c.units == "mm");
  CHECK(c.to_metres == 0.001);  // 1 mm = 1/1000 m
  CHECK(c.offsets);
  CHECK(c.fps == 25);
  CHECK(c.fps_given);
  CHECK_FALSE(c.checks);
  CHECK(c.resample == "linear");
  f.units = "";
  CHECK(prediction_conventions(f).to_metres == 1.0);  // empty = metres
  f.units = "cm";
  CHECK(prediction_conventions(f).to_metres == 0.01);
}

TEST_CASE("prediction_conventions refuses an unknown unit or resampling, naming the flag", "[pipeline][prediction_checks]") {
  PredictionFlags f;
  f.units = "km";
  try {
    prediction_conventions(f);
    FAIL("expected an InputError");
  } catch (const InputError& e) {
    CHECK(e.file() == "--pred-units");
  }
  f.units = "m";
  f.resample = "cubic";
  CHECK_THROWS_AS(prediction_conventions(f), InputError);
}

TEST_CASE("prediction_flags takes the pred_* options of an EvalRequest", "[pipeline][prediction_checks]") {
  EvalRequest r;
  r.pred_units = "cm";
  r.pred_offsets = true;
  r.pred_fps = 60;
  r.pred_fps_given = true;
  r.no_sanity_checks = true;
  r.pred_resample = "linear";
  const PredictionFlags f = prediction_flags(r);
  CHECK(f.units == "cm");
  CHECK(f.offsets);
  CHECK(f.fps == 60);
  CHECK(f.fps_given);
  CHECK_FALSE(f.sanity_checks);
  CHECK(f.resample == "linear");
  CHECK(prediction_conventions(r).to_metres == 0.01);
}
