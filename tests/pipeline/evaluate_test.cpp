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
    CHECK(e.file() == "--split");
  }
}
