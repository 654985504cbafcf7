// pipeline/run_provenance.hpp run_record: the model's SHA-256 from a hash already under way
// (RunRecordRequest::model_sha256, what `lipbench run` fills from a FileHashTask) or, without
// one, from the file itself (hashlib's digest).
#include <catch2/catch.hpp>

#include <future>
#include <string>

#include "core/file_hash.hpp"
#include "pipeline/run_provenance.hpp"
#include "test_files.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

namespace {

pipeline::RunRecordRequest request() {
  pipeline::RunRecordRequest q;
  q.model = test::kTinyModel;
  q.first_token = "zeros";
  q.command_line = "lipbench run ...";
  q.style = "2";
  q.inputs = {{"audio", "a.wav"}, {"template", "t.npy"}};
  return q;
}

}  // namespace

TEST_CASE("run_record takes the model hash from the task started at load, else hashes the file", "[pipeline][provenance]") {
  const std::string want = test::hashlib_sha256(test::kTinyModel);
  SECTION("without a precomputed hash") {
    CHECK(pipeline::run_record(request()).at("model").at("sha256") == want);
  }
  SECTION("from a FileHashTask") {
    FileHashTask t(test::kTinyModel);
    pipeline::RunRecordRequest q = request();
    q.model_sha256 = t.result();
    CHECK(pipeline::run_record(q).at("model").at("sha256") == want);
  }
  SECTION("the precomputed value is what is recorded (the file is not hashed again)") {
    std::promise<std::string> p;
    p.set_value(std::string(64, 'e'));
    pipeline::RunRecordRequest q = request();
    q.model_sha256 = p.get_future().share();
    CHECK(pipeline::run_record(q).at("model").at("sha256") == std::string(64, 'e'));
  }
  SECTION("a hash that failed fails the record with its error") {
    FileHashTask t("/nonexistent/model.safetensors");
    pipeline::RunRecordRequest q = request();
    q.model_sha256 = t.result();
    CHECK_THROWS_WITH(pipeline::run_record(q), Catch::Contains("/nonexistent/model.safetensors"));
  }
}

}  // namespace LIPBENCH_UNITY_ID
