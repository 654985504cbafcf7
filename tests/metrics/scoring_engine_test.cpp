// The threaded scoring engine (metrics/scoring_engine.hpp): predictions come from a
// PredictionSource the caller implements, each loaded once and handed back once scored.
#include <catch2/catch.hpp>

#include <atomic>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "metrics/scoring_engine.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using lipbench::InputError;
using lipbench::VertexArray;
using namespace lipbench::metrics;

namespace {

constexpr int64_t kV = 2;

// T frames of V vertices, every coordinate `value`.
VertexArray filled(int64_t T, float value) {
  return VertexArray::from_vector(std::vector<float>(static_cast<size_t>(T * kV * 3), value), T, kV);
}

// The ground truth plus (0.003, 0.004, 0) m on every vertex: |P - G| = 0.005 m everywhere (3-4-5).
VertexArray shifted(int64_t T) {
  std::vector<float> v(static_cast<size_t>(T * kV * 3), 0.0f);
  for (size_t i = 0; i < v.size(); i += 3) {
    v[i] = 0.003f;
    v[i + 1] = 0.004f;
  }
  return VertexArray::from_vector(std::move(v), T, kV);
}

// Two predictions at `fps`; counts what the engine asks of it.
struct CountingSource final : PredictionSource {
  explicit CountingSource(double pred_fps) : fps(pred_fps) {}
  LoadedPrediction load(size_t i) override {
    ++loads[i];
    return {shifted(2), fps};
  }
  void scored(size_t i, const LoadedPrediction& p, const AlignedPair& a) override {
    ++scores[i];
    kept_frames[i] = a.gt.frames;
    kept_stride[i] = a.gt_stride;
    kept_pred_frames[i] = p.vertices.frames;
  }
  double fps;
  std::atomic<int> loads[2] = {0, 0};
  std::atomic<int> scores[2] = {0, 0};
  int64_t kept_frames[2] = {0, 0}, kept_stride[2] = {0, 0}, kept_pred_frames[2] = {0, 0};
};

std::vector<EvalItem> two_items(const VertexArray& gt) {
  std::vector<EvalItem> items(2);
  for (size_t i = 0; i < items.size(); ++i) {
    items[i].id = "s" + std::to_string(i);
    items[i].subject = "subject";
    items[i].gt = gt;
    items[i].gt_source = "gt" + std::to_string(i) + ".npy";
    items[i].pred_source = "p" + std::to_string(i) + ".npy";
  }
  return items;
}

}  // namespace

TEST_CASE("score_items loads each prediction once from its source and hands it back scored", "[metrics][engine]") {
  const VertexArray gt = filled(4, 0.0f);  // 4 frames at 60 fps; the predictions are 2 at 30 fps
  const std::vector<EvalItem> items = two_items(gt);
  ScoreSettings s;
  s.metrics = {"l2_face", "mve"};
  for (int threads : {1, 2}) {
    CountingSource source(30);
    EvalOptions opt;
    opt.gt_fps = 60;
    opt.pred_fps = 30;
    opt.threads = threads;
    opt.progress = false;
    const EvalOutcome out = score_items(items, source, s, opt);
    REQUIRE(out.sequences.size() == 2);
    for (size_t i = 0; i < 2; ++i) {
      CHECK(source.loads[i].load() == 1);
      CHECK(source.scores[i].load() == 1);
      CHECK(source.kept_frames[i] == 2);  // gt[::2] of 4 frames, as many as the prediction has
      CHECK(source.kept_stride[i] == 2);
      CHECK(source.kept_pred_frames[i] == 2);
      CHECK(out.sequences[i].pred_source == items[i].pred_source);
    }
    CHECK(out.summary.at("l2_face") == Approx(5.0).epsilon(1e-6));  // 0.005 m in mm
    CHECK(out.summary.at("mve") == Approx(0.005).epsilon(1e-6));
  }
}

TEST_CASE("score_items names the prediction whose rate cannot be aligned", "[metrics][engine]") {
  const VertexArray gt = filled(4, 0.0f);
  const std::vector<EvalItem> items = two_items(gt);
  ScoreSettings s;
  s.metrics = {"l2_face"};
  CountingSource source(25);  // 25 fps against 60 fps: no integer ratio
  EvalOptions opt;
  opt.gt_fps = 60;
  opt.progress = false;
  try {
    score_items(items, source, s, opt);
    FAIL("expected an InputError");
  } catch (const InputError& e) {
    CHECK(e.file() == "p0.npy");  // the first failing item in item order
    CHECK(std::string(e.reason()).find("25") != std::string::npos);
  }
  CHECK(source.scores[0].load() == 0);
}

// One-frame predictions: after alignment a sequence too short for velocity_error (at least 2).
struct OneFrameSource final : PredictionSource {
  LoadedPrediction load(size_t) override { return {shifted(1), 60}; }
};

TEST_CASE("score_items places a sequence's error in its prediction file, and leaves the options' errors alone",
          "[metrics][engine]") {
  const VertexArray gt = filled(4, 0.0f);
  const std::vector<EvalItem> items = two_items(gt);
  EvalOptions opt;
  opt.gt_fps = 60;
  opt.progress = false;
  OneFrameSource source;
  ScoreSettings s;
  s.metrics = {"velocity_error"};
  try {
    score_items(items, source, s, opt);
    FAIL("expected an InputError");
  } catch (const InputError& e) {
    // The scorer knows only "the sequence" (an InputName); the engine knows the file it came from.
    CHECK(e.file() == "p0.npy");
    CHECK(!e.names_input());
    CHECK(std::string(e.what()) == "p0.npy: sequence: velocity_error needs at least 2 frames, got 1");
  }
  // A metric that needs a region the settings lack is the option's fault, not the file's.
  s.metrics = {"lip_max"};
  try {
    score_items(items, source, s, opt);
    FAIL("expected an OptionError");
  } catch (const lipbench::OptionError& e) {
    CHECK(e.option() == "metrics");
    CHECK(std::string(e.what()) == "metrics: metric lip_max needs the lip region");
  }
}

}  // namespace LIPBENCH_UNITY_ID
