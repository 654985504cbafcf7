// pipeline::evaluate_predictions in-process: the same numbers as the numpy reference, and what it
// has to say comes back in the result (notes, warnings) — nothing is printed, nothing is written.
#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "core/error.hpp"
#include "pipeline/evaluate.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;

namespace {

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in.good());
  return nlohmann::json::parse(in);
}

/// Runs `f` with stderr and stdout redirected to files; returns what was written to them.
template <class F>
std::string captured_output(F&& f) {
  test::ScratchDir tmp("capture");
  const std::string path = tmp / "out";
  std::fflush(stderr);
  std::fflush(stdout);
  const int saved_err = ::dup(2), saved_out = ::dup(1);
  std::FILE* sink = std::fopen(path.c_str(), "w");
  REQUIRE(sink != nullptr);
  ::dup2(::fileno(sink), 2);
  ::dup2(::fileno(sink), 1);
  try {
    f();
  } catch (...) {
    std::fflush(stderr);
    ::dup2(saved_err, 2);
    ::dup2(saved_out, 1);
    throw;
  }
  std::fflush(stderr);
  std::fflush(stdout);
  ::dup2(saved_err, 2);
  ::dup2(saved_out, 1);
  ::close(saved_err);
  ::close(saved_out);
  std::fclose(sink);
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

pipeline::EvalRequest request() {
  pipeline::EvalRequest r;
  r.data = test::fixture("dataset/faceformer");
  r.pred = test::fixture("eval/pred");
  r.threads = 2;
  r.command_line = "pipeline test";
  return r;
}

}  // namespace

TEST_CASE("evaluate_predictions equals the numpy reference and prints nothing", "[pipeline][eval]") {
  const pipeline::EvalRequest r = request();
  pipeline::EvalRun run;
  const std::string printed = captured_output([&] { run = pipeline::evaluate_predictions(r); });
  CHECK(printed.empty());
  const auto exp = read_json(test::fixture("eval/expected.json"));
  REQUIRE(exp["summary"].size() >= 10);
  for (auto& [name, v] : exp["summary"].items()) {
    INFO(name);
    REQUIRE(run.json["metrics"].contains(name));
    CHECK(run.json["metrics"][name]["value"].get<double>() == Approx(v.get<double>()).epsilon(1e-6));
  }
  CHECK(run.json["lipbench"]["command"] == "pipeline test");  // from the request, not a global
  CHECK(run.method == "pred");
  REQUIRE(run.notes.size() == 1);
  CHECK_THAT(run.notes[0], Contains("data: " + r.data + " (faceformer layout"));
  CHECK(run.warnings.empty());
}

TEST_CASE("evaluate_predictions returns its warnings: FDD skipped without the upper-face regions", "[pipeline][eval]") {
  pipeline::EvalRequest r = request();
  r.upper_face = "no_such_region";
  pipeline::EvalRun run;
  const std::string printed = captured_output([&] { run = pipeline::evaluate_predictions(r); });
  CHECK(printed.empty());
  REQUIRE(run.warnings.size() == 1);
  CHECK_THAT(run.warnings[0], Contains("no upper-face regions 'no_such_region'") && Contains("FDD metrics skipped"));
  CHECK_FALSE(run.json["metrics"].contains("fdd_codetalker"));
  CHECK(run.json["metrics"].contains("lip_max"));
  // Asked for by name, the missing region is an error naming it, not a warning.
  r.metrics = "fdd_abs";
  CHECK_THROWS_WITH(pipeline::evaluate_predictions(r), Contains("no_such_region"));
}

TEST_CASE("split_sequence_ids names --split for an unknown split", "[pipeline][eval]") {
  Dataset d;
  d.path = "somewhere";
  try {
    pipeline::split_sequence_ids(d, "nope", "somewhere");
    FAIL("expected InputError");
  } catch (const InputError& e) {
    CHECK(e.file() == "split");
  }
}

TEST_CASE("preset_fits: each preset's layouts and ground-truth rate", "[pipeline][protocol]") {
  using pipeline::preset_fits;
  using pipeline::protocol_preset;
  for (const char* name : {"imitator-vocaset", "codetalker-vocaset", "3diface"}) {
    INFO(name);
    const auto& p = protocol_preset(name);
    CHECK(preset_fits(p, "vocaset_raw", 60));
    CHECK(preset_fits(p, "faceformer", 60));
    CHECK(preset_fits(p, "h5", 60));
    CHECK_FALSE(preset_fits(p, "faceformer", 25));
    CHECK_FALSE(preset_fits(p, "biwi", 25));
    CHECK_FALSE(preset_fits(p, "multiface", 30));
  }
  const auto& biwi = protocol_preset("codetalker-biwi");
  CHECK(preset_fits(biwi, "biwi", 25));
  CHECK(preset_fits(biwi, "faceformer", 25));  // a BIWI-like folder read with --data-fps 25
  CHECK_FALSE(preset_fits(biwi, "faceformer", 60));
  CHECK_FALSE(preset_fits(biwi, "multiface", 25));
  const auto& fd = protocol_preset("facediffuser");
  for (const char* layout : {"vocaset_raw", "faceformer", "biwi", "multiface"}) CHECK(preset_fits(fd, layout, 30));
  CHECK_FALSE(preset_fits(fd, "scantalk", 25));
  for (const char* layout : {"scantalk", "external", "biwi"}) CHECK(preset_fits(protocol_preset("torchmetrics"), layout, 17));
}

TEST_CASE("protocol_alignment_text: the preset's text at its rates, what was done at others", "[pipeline][protocol]") {
  const auto& im = pipeline::protocol_preset("imitator-vocaset");
  const std::pair<double, std::pair<int64_t, int64_t>> r30{30.0, {2, 1}}, r60{60.0, {1, 1}}, r120{120.0, {1, 2}};
  CHECK(pipeline::protocol_alignment_text(im, 60, {r30, r30}) ==
        "ground truth read with [::2] (60 -> 30 fps), then cut to the prediction's length (lipbench: both to the shorter)");
  CHECK(pipeline::protocol_alignment_text(im, 60, {r60}) ==
        "Imitator's script reads the ground truth with [::2] (60 -> 30 fps) and cuts it to the prediction's length; "
        "here: 60 fps ground truth, 60 fps predictions, no stride, both cut to the shorter");
  CHECK(pipeline::protocol_alignment_text(im, 60, {r30, r120, r30}) ==
        "Imitator's script reads the ground truth with [::2] (60 -> 30 fps) and cuts it to the prediction's length; "
        "here: 60 fps ground truth, 30 fps predictions, ground truth read with [::2]; 120 fps predictions, "
        "predictions read with [::2], both cut to the shorter");
  // A text that holds at any rate stays as it is.
  const auto& tm = pipeline::protocol_preset("torchmetrics");
  CHECK(pipeline::protocol_alignment_text(tm, 25, {r60}) == tm.alignment);
}

}  // namespace LIPBENCH_UNITY_ID
