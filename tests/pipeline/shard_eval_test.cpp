// eval --shard and merge in-process (pipeline/evaluate.hpp with EvalRequest::shard, pipeline/merge.hpp):
// the shards of a job, merged in any order, give the result JSON of the unsharded run itself (the
// independent oracle) byte for byte apart from lipbench.command; the shares follow the split of
// the sorted ids worked by hand; every refusal names the file and the field.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/sha256.hpp"
#include "io/npy.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/merge.hpp"
#include "pipeline_test_util.hpp"
#include "test_cache.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

/// The synthetic tiny set (train: 2 subjects × 2 sentences, val 1, test 1: 6 sequences) with the
/// static baseline's predictions of every split in pred/, and in pred_gaps/ the same without
/// SynthTalk_000001_TA_sentence02 (missing from train), with a prediction of an unknown sequence
/// (unmatched) and with SynthTalk_000002_TA_sentence01 as two _sample_<k> files; in pred_samples/
/// 10 _sample_<k> files of each training sequence, the baseline's prediction plus a different
/// deterministic ripple of about a millimetre each (the sample metrics need distinct samples).
std::string shard_data() {
  return test::cached_folder("shard_eval", sha256_file(LIPBENCH_BIN) + " pred_samples", [](const std::string& out) {
    auto ok = [](const std::string& args) {
      auto r = test::lipbench(args);
      INFO(args << "\n" << r.err);
      REQUIRE(r.exit_code == 0);
    };
    ok("synth --preset tiny --out " + out + "/tiny -q");
    ok("baseline fit static --data " + out + "/tiny --out " + out + "/static.safetensors --quiet");
    for (const char* split : {"train", "val", "test"})
      ok("baseline predict " + out + "/static.safetensors --data " + out + "/tiny --split " + split + " --quiet --out " + out +
         "/pred");
    fs::copy(out + "/pred", out + "/pred_gaps", fs::copy_options::recursive);
    const std::string g = out + "/pred_gaps/";
    fs::remove(g + "SynthTalk_000001_TA_sentence02.npy");
    fs::copy_file(out + "/pred/SynthTalk_000001_TA_sentence01.npy", g + "Nobody_000009_TA_sentence01.npy");
    fs::copy_file(out + "/pred/SynthTalk_000002_TA_sentence01.npy", g + "SynthTalk_000002_TA_sentence01_sample_0.npy");
    fs::copy_file(out + "/pred/SynthTalk_000002_TA_sentence02.npy", g + "SynthTalk_000002_TA_sentence01_sample_1.npy");
    fs::remove(g + "SynthTalk_000002_TA_sentence01.npy");
    fs::create_directories(out + "/pred_samples");
    for (const char* id : {"SynthTalk_000001_TA_sentence01", "SynthTalk_000001_TA_sentence02", "SynthTalk_000002_TA_sentence01",
                           "SynthTalk_000002_TA_sentence02"}) {
      const io::NdArray a = io::read_npy(out + "/pred/" + id + ".npy");
      const std::vector<float> v = a.to_float();
      for (int k = 0; k < 10; ++k) {
        std::vector<float> w(v.size());
        for (size_t i = 0; i < v.size(); ++i)
          w[i] = v[i] + static_cast<float>(1e-3 * std::sin(0.37 * static_cast<double>(i) + 1.3 * k));
        io::write_npy(out + "/pred_samples/" + id + "_sample_" + std::to_string(k) + ".npy", w.data(), a.shape);
      }
    }
  });
}

/// The result JSON as `eval --json` writes it, with lipbench.command blanked.
std::string without_command(nlohmann::json j) {
  REQUIRE(j["lipbench"].contains("command"));
  j["lipbench"]["command"] = "";
  return j.dump(2) + "\n";
}

std::vector<nlohmann::json> shards_of(pipeline::EvalRequest r, int n) {
  std::vector<nlohmann::json> out;
  for (int k = 1; k <= n; ++k) {
    r.shard = pipeline::Shard{k, n};
    out.push_back(pipeline::evaluate_predictions(r).json);
  }
  return out;
}

/// The shards' JSONs as merge inputs, given in the order `order` (indices into `shards`).
std::vector<pipeline::MergeInput> inputs_of(const std::vector<nlohmann::json>& shards, const std::vector<size_t>& order) {
  std::vector<pipeline::MergeInput> in;
  for (size_t i : order) in.push_back({"s" + std::to_string(i + 1) + ".json", shards[i]});
  return in;
}

std::vector<size_t> reversed(size_t n) {
  std::vector<size_t> o;
  for (size_t i = n; i-- > 0;) o.push_back(i);
  return o;
}

/// Every shard count of the brief on `r`: merged in reverse order equals the unsharded result.
void check_merges_exactly(const pipeline::EvalRequest& r) {
  const std::string whole = without_command(pipeline::evaluate_predictions(r).json);
  for (int n : {1, 2, 3, 20}) {
    INFO("N = " << n);
    const std::vector<nlohmann::json> shards = shards_of(r, n);
    REQUIRE(shards.size() == static_cast<size_t>(n));
    pipeline::MergeOutcome m = pipeline::merge_results(inputs_of(shards, reversed(shards.size())), "lipbench merge (test)");
    CHECK(m.kind == "eval shard");
    CHECK(m.json["lipbench"]["command"] == "lipbench merge (test)");
    CHECK(without_command(m.json) == whole);
  }
}

std::string merge_error(const std::vector<pipeline::MergeInput>& in) {
  return test::error_of([&] { pipeline::merge_results(in, "lipbench merge (test)"); });
}

}  // namespace

TEST_CASE("merged eval shards equal the unsharded result: every sequence, no split", "[pipeline][shard][merge]") {
  const std::string dir = shard_data();
  check_merges_exactly(test::eval_request(dir + "/tiny", dir + "/pred"));
}

TEST_CASE("merged eval shards equal the unsharded result with --split, missing, unmatched and samples",
          "[pipeline][shard][merge]") {
  const std::string dir = shard_data();
  pipeline::EvalRequest r = test::eval_request(dir + "/tiny", dir + "/pred_gaps");
  r.split = "train";
  const nlohmann::json whole = pipeline::evaluate_predictions(r).json;
  // What the fixture was made to hold, so that the merges below check something.
  REQUIRE(whole["missing"] == nlohmann::json::array({"SynthTalk_000001_TA_sentence02"}));
  REQUIRE(whole["unmatched"] == nlohmann::json::array({"Nobody_000009_TA_sentence01"}));
  REQUIRE(whole["sequences"].size() == 4);  // 2 single files + 2 samples of one sequence
  REQUIRE(whole["pred"]["samples"] == nlohmann::json::array({0, 1}));
  check_merges_exactly(r);
  r.split.clear();
  check_merges_exactly(r);
}

TEST_CASE("merged eval shards equal the unsharded result with a protocol and with pooled metrics", "[pipeline][shard][merge]") {
  const std::string dir = shard_data();
  pipeline::EvalRequest r = test::eval_request(dir + "/tiny", dir + "/pred");
  r.protocol = "imitator-vocaset";  // Imitator's running mean over the sequences in order
  REQUIRE(pipeline::evaluate_predictions(r).json["protocol"].contains("imitator_running_mean"));
  check_merges_exactly(r);
  r.protocol = "codetalker-vocaset";  // lve_codetalker pooled over the frames of every sequence
  check_merges_exactly(r);
  r.protocol.clear();
  r.metrics = "lve_codetalker,mve_pooled,lip_max";
  const nlohmann::json whole = pipeline::evaluate_predictions(r).json;
  REQUIRE(whole["metrics"]["lve_codetalker"]["aggregation"] == "pooled_frames");
  check_merges_exactly(r);
}

TEST_CASE("merged eval shards equal the unsharded result with the sample metrics", "[pipeline][shard][merge]") {
  const std::string dir = shard_data();
  pipeline::EvalRequest r = test::eval_request(dir + "/tiny", dir + "/pred_samples");
  r.split = "train";
  // ProbTalk3D's shuffles run through the groups in turn: a shard draws the orders of the groups
  // before its own, so its groups get the unsharded run's orders.
  r.sample_metrics = "diversity_facediffuser,diversity_probtalk3d,mee_probtalk3d,ce_probtalk3d";
  const nlohmann::json whole = pipeline::evaluate_predictions(r).json;
  REQUIRE(whole["sample_metrics"]["sequences"].size() == 4);
  REQUIRE(whole["sample_metrics"]["diversity_probtalk3d"]["value"].get<double>() > 0);
  check_merges_exactly(r);
}

TEST_CASE("eval --shard holds the shard's share of the sorted ids, missing and unmatched included", "[pipeline][shard]") {
  const std::string dir = shard_data();
  pipeline::EvalRequest r = test::eval_request(dir + "/tiny", dir + "/pred_gaps");
  r.split = "train";
  // The job's ids, sorted: the 4 of train (one of them missing) and the unmatched one, 5 in all.
  const std::vector<std::string> ids{"Nobody_000009_TA_sentence01", "SynthTalk_000001_TA_sentence01",
                                     "SynthTalk_000001_TA_sentence02", "SynthTalk_000002_TA_sentence01",
                                     "SynthTalk_000002_TA_sentence02"};
  // 3 shards of 5 ids: floor(k * 5 / 3) for k = 0..3 is 0, 1, 3, 5 (worked by hand).
  const std::vector<nlohmann::json> s = shards_of(r, 3);
  CHECK(s[0]["shard"]["shard_ids"] == nlohmann::json(std::vector<std::string>{ids[0]}));
  CHECK(s[1]["shard"]["shard_ids"] == nlohmann::json(std::vector<std::string>{ids[1], ids[2]}));
  CHECK(s[2]["shard"]["shard_ids"] == nlohmann::json(std::vector<std::string>{ids[3], ids[4]}));
  CHECK(s[0]["unmatched"] == nlohmann::json::array({ids[0]}));
  CHECK(s[0]["sequences"].empty());
  CHECK(s[1]["missing"] == nlohmann::json::array({ids[2]}));
  CHECK(s[1]["sequences"].size() == 1);
  CHECK(s[2]["sequences"].size() == 3);  // both samples of sentence01 and sentence02
  std::string joined;
  for (const auto& id : ids) joined += id + "\n";
  for (const auto& j : s) {
    CHECK(j["shard"]["ids"] == 5);
    CHECK(j["shard"]["ids_sha256"] == sha256_hex(joined.data(), joined.size()));
    CHECK(j["shard"]["count"] == 3);
  }
  CHECK(s[2]["shard"]["index"] == 3);
  // Without --shard there is no shard block: eval's result is unchanged.
  CHECK_FALSE(pipeline::evaluate_predictions(r).json.contains("shard"));
}

TEST_CASE("merge refuses shards that do not make one job, naming the file and the field", "[pipeline][shard][merge]") {
  const std::string dir = shard_data();
  pipeline::EvalRequest r = test::eval_request(dir + "/tiny", dir + "/pred");
  r.split = "train";
  const std::vector<nlohmann::json> s = shards_of(r, 2);
  auto one_other = [&](const std::function<void(pipeline::EvalRequest&)>& change) {
    pipeline::EvalRequest o = r;
    change(o);
    o.shard = pipeline::Shard{2, 2};
    return std::vector<pipeline::MergeInput>{{"s1.json", s[0]}, {"other.json", pipeline::evaluate_predictions(o).json}};
  };
  CHECK_THAT(merge_error({{"s1.json", s[0]}, {"again.json", s[0]}}),
             Contains("again.json: shard.index: shard 1/2 is also s1.json (the shards overlap)"));
  CHECK_THAT(merge_error({{"s2.json", s[1]}}), Contains("s2.json: shard.index: shard 1/2 is missing (given: 2)"));
  {
    pipeline::EvalRequest o = r;
    o.shard = pipeline::Shard{2, 3};
    CHECK_THAT(merge_error({{"s1.json", s[0]}, {"other.json", pipeline::evaluate_predictions(o).json}}),
               Contains("other.json: shard.count: 3 shards, but s1.json is of 2"));
  }
  CHECK_THAT(merge_error(one_other([](auto& o) { o.protocol = "imitator-vocaset"; })), Contains("other.json: protocol: "));
  CHECK_THAT(merge_error(one_other([](auto& o) { o.metrics = "lip_max"; })), Contains("other.json: metrics: "));
  CHECK_THAT(merge_error(one_other([](auto& o) { o.lips_region = "nose"; })), Contains("other.json: regions.lips"));
  CHECK_THAT(merge_error(one_other([](auto& o) { o.no_sanity_checks = true; })), Contains("other.json: pred.sanity_checks: "));
  CHECK_THAT(merge_error(one_other([](auto& o) { o.split = "val"; })), Contains("other.json: data.sha256: "));
  auto edited = [&](const std::function<void(nlohmann::json&)>& edit) {
    nlohmann::json j = s[1];
    edit(j);
    return std::vector<pipeline::MergeInput>{{"s1.json", s[0]}, {"edited.json", j}};
  };
  CHECK_THAT(merge_error(edited([](auto& j) { j["lipbench"]["version"] = "0.0.1"; })),
             Contains("edited.json: lipbench.version: 0.0.1, but this lipbench is "));
  CHECK_THAT(merge_error(edited([](auto& j) {
               j["shard"]["context"]["prediction_provenance"] = {{"model_sha256", "ab"}};
             })),
             Contains("edited.json: prediction_provenance.model_sha256: ab, but s1.json has null"));
  CHECK_THAT(merge_error(edited([](auto& j) { j["shard"]["context"]["data"]["sha256"] = "00"; })),
             Contains("edited.json: data.sha256: "));
  CHECK_THAT(merge_error(edited([](auto& j) { j["shard"]["context"]["regions"]["lips"]["sha256"] = "00"; })),
             Contains("edited.json: regions.lips.sha256: "));
  CHECK_THAT(merge_error(edited([](auto& j) { j["shard"]["shard_ids"].push_back("SynthTalk_000001_TA_sentence01"); })),
             Contains("edited.json: shard.shard_ids: sequence 'SynthTalk_000001_TA_sentence01' is also in s1.json"));
  CHECK_THAT(merge_error(edited([](auto& j) {
               j["shard"]["shard_ids"].erase(j["shard"]["shard_ids"].size() - 1);
               j["shard"]["scored"]["sequences"].erase(j["shard"]["scored"]["sequences"].size() - 1);
             })),
             Contains("shard.shard_ids: the shards hold 3 sequence ids, not the job's 4 (a sequence is missing)"));
  nlohmann::json plain = pipeline::evaluate_predictions(r).json;
  CHECK_THAT(merge_error({{"plain.json", plain}}), Contains("plain.json: shard: missing: not a shard result"));
  CHECK_THAT(merge_error({{"s1.json", s[0]}, {"plain.json", plain}}), Contains("plain.json: shard: not an eval shard result"));
}

}  // namespace LIPBENCH_UNITY_ID
