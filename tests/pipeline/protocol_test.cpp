// evaluate_predictions with a protocol preset, in-process, against numpy ports of each codebase's
// own evaluation script (tools/fixtures/protocol_fixtures.py, written from the peers' code;
// docs/METRICS.md "Protocol presets"), on the same files: the per-sequence values, the aggregates
// and the provenance; the metrics over several predictions of a sequence (conditions,
// `_sample_<k>` files); and the leaderboard with a preset. tests/cli/protocol_test.cpp keeps what
// the command line adds (the summary on stdout, the CSV, --sample's parsing, exit 2 with one line).
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/evaluate.hpp"
#include "pipeline/leaderboard.hpp"
#include "pipeline_test_util.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using nlohmann::json;
using namespace lipbench;
using lipbench::test::close_rel;
using lipbench::test::ScratchDir;

namespace {

/// The fixture folder, generated once per test process.
const test::FixtureDir fixtures("protocol-inproc", "protocol_fixtures.py");

json expected() { return test::read_json(fixtures() / "expected.json"); }

/// A request on the fixture's folders `data` and `pred`.
pipeline::EvalRequest request(const std::string& data, const std::string& pred) {
  return test::eval_request(fixtures() / data, fixtures() / pred);
}
/// The BIWI-like folder at 25 fps (`--data biwi --data-fps 25`).
pipeline::EvalRequest biwi_request(const std::string& pred) {
  auto r = request("biwi", pred);
  r.data_fps = 25;
  return r;
}
pipeline::EvalRequest with_protocol(pipeline::EvalRequest r, const std::string& protocol) {
  r.protocol = protocol;
  return r;
}

/// Every metric of `want` (aggregate and per sequence) against the result, and nothing else.
void check_against(const json& got, const json& want) {
  REQUIRE(want.at("aggregate").size() >= 1);
  CHECK(got.at("metrics").size() == want.at("aggregate").size());
  for (const auto& [name, value] : want.at("aggregate").items()) {
    INFO("aggregate " << name << " = " << got.at("metrics").at(name).at("value") << ", numpy port: " << value);
    CHECK(close_rel(got.at("metrics").at(name).at("value").get<double>(), value.get<double>()));
  }
  const json& seqs = got.at("sequences");
  REQUIRE(seqs.size() == want.at("sequences").size());
  for (const json& q : seqs) {
    const std::string id = q.at("id").get<std::string>();
    const json& w = want.at("sequences").at(id);
    REQUIRE(w.size() == want.at("aggregate").size());
    for (const auto& [name, value] : w.items()) {
      INFO(id << " " << name << " = " << q.at("metrics").at(name) << ", numpy port: " << value);
      CHECK(close_rel(q.at("metrics").at(name).get<double>(), value.get<double>()));
    }
  }
}

/// evaluate_predictions(r) throws one line containing every part of `parts`.
void check_refused(const pipeline::EvalRequest& r, const std::vector<std::string>& parts) {
  const std::string what = test::eval_error(r);
  INFO(what);
  for (const auto& p : parts) CHECK(what.find(p) != std::string::npos);
}

bool any_warning(const json& result, const std::string& part) {
  for (const auto& w : result.at("warnings"))
    if (w.get<std::string>().find(part) != std::string::npos) return true;
  return false;
}

pipeline::LeaderboardRequest leaderboard_request(const std::string& data, const std::string& split,
                                                 const std::vector<std::string>& methods, const std::string& out) {
  pipeline::LeaderboardRequest r;
  r.data = data;
  r.split = split;
  r.methods = methods;
  r.out = out;
  r.threads = 2;
  r.progress = false;
  r.predictions.progress = false;
  r.command_line = "lipbench leaderboard (in-process test)";
  return r;
}

const char* const kSampleMetrics = "diversity_facediffuser,mee_probtalk3d,ce_probtalk3d";

/// The sample metrics of `got` against the numpy port `want` (aggregate and per group), with
/// `groups` groups; ce_closest compared as the port names it.
void check_sample_metrics(const json& got, const json& want, size_t groups) {
  const json& sm = got.at("sample_metrics");
  REQUIRE(want.at("aggregate").size() == 3);
  for (const auto& [name, value] : want.at("aggregate").items()) {
    INFO(name << " = " << sm.at(name).at("value") << ", numpy port: " << value);
    CHECK(close_rel(sm.at(name).at("value").get<double>(), value.get<double>()));
  }
  REQUIRE(want.at("sequences").size() == groups);
  REQUIRE(sm.at("sequences").size() == groups);
  for (const auto& [key, w] : want.at("sequences").items()) {
    const json& q = sm.at("sequences").at(key);
    CHECK(q.at("predictions") == w.at("predictions"));
    for (const char* n : {"diversity_facediffuser", "mee_probtalk3d", "ce_probtalk3d"}) {
      INFO(key << " " << n);
      CHECK(close_rel(q.at(n).get<double>(), w.at(n).get<double>()));
    }
    CHECK(q.at("ce_closest") == w.at("ce_closest"));
  }
}

/// `--metrics lip_max --sample-metrics <all three>` on the fixture's `pred`.
pipeline::EvalRequest samples_request(const std::string& pred) {
  auto r = request("voca", pred);
  r.metrics = "lip_max";
  r.sample_metrics = kSampleMetrics;
  return r;
}

}  // namespace

TEST_CASE("protocol imitator-vocaset gives Imitator's script's numbers (in-process)", "[pipeline][protocol]") {
  const json want = expected().at("imitator-vocaset");
  const json got = test::eval_result(with_protocol(request("voca", "pred30"), "imitator-vocaset"));
  check_against(got, want);
  const json& p = got.at("protocol");
  CHECK(p.at("name") == "imitator-vocaset");
  REQUIRE(p.at("source").size() == 3);
  CHECK(p.at("source")[0].at("repository") == "bala1144/Imitator");
  CHECK(p.at("source")[0].at("commit").get<std::string>().size() == 40);
  // The script's mean of running means (sorted sequence order) and its range over all orders.
  const json& rm = p.at("imitator_running_mean");
  REQUIRE(rm.size() == 3);
  for (const auto& [name, w] : want.at("imitator_running_mean").items()) {
    INFO(name);
    for (const char* k : {"in_sequence_order", "min_over_orders", "max_over_orders"})
      CHECK(close_rel(rm.at(name).at(k).get<double>(), w.at(k).get<double>()));
    CHECK(rm.at(name).at("min_over_orders").get<double>() < rm.at(name).at("max_over_orders").get<double>());
    // The running mean differs from the plain mean here (the values vary between sequences).
    CHECK(!close_rel(rm.at(name).at("in_sequence_order").get<double>(), got.at("metrics").at(name).at("value").get<double>(), 1e-6));
  }
  CHECK(got.at("metrics").at("lip_max").at("region").at("size") == 8);  // 9 entries, 13 twice
}

TEST_CASE("protocol codetalker-biwi gives CodeTalker's cal_metric.py numbers at 25 fps (in-process)", "[pipeline][protocol]") {
  const json want = expected().at("codetalker-biwi");
  const json got = test::eval_result(with_protocol(biwi_request("pred25"), "codetalker-biwi"));
  check_against(got, want);
  for (const json& q : got.at("sequences")) {
    CHECK(q.at("frames_dropped") == 2);  // the prediction cut to the ground truth's length, no stride
    CHECK(q.at("pred_frames").get<int>() == q.at("gt_frames").get<int>() + 2);
  }
  CHECK(got.at("pred").at("fps") == 25.0);
  const json& p = got.at("protocol");
  CHECK(p.at("regions").at("lips").at("regions") == "lips");
  CHECK(p.at("regions").at("upper_face").at("regions") == "upper_face");
  CHECK(p.at("regions").at("lips").at("matches_known") == false);  // not CodeTalker's BIWI lve.txt
  CHECK(p.at("regions").at("lips").at("known")[0].at("sha256") ==
        "e1e480069d386e98a8b6922e2fb556bb88c02c8c210d3ee40e37654e273a0916");
  CHECK(any_warning(got, "not the codebase's own"));
}

TEST_CASE("protocols codetalker-vocaset, facediffuser, 3diface, torchmetrics match their ports (in-process)",
          "[pipeline][protocol]") {
  const json e = expected();
  SECTION("codetalker-vocaset") {
    check_against(test::eval_result(with_protocol(request("voca", "pred30"), "codetalker-vocaset")), e.at("codetalker-vocaset"));
  }
  SECTION("3diface") {
    const json got = test::eval_result(with_protocol(request("voca", "pred30"), "3diface"));
    check_against(got, e.at("3diface"));
    CHECK(got.at("protocol").at("lip_source").at("upper") == 12);
    CHECK(got.at("metrics").at("lve_3diface").at("unit") == "mm^2");
    CHECK(got.at("metrics").at("lip_distance_bias").at("better") == "closer_to_zero");
  }
  SECTION("torchmetrics") {
    const json got = test::eval_result(with_protocol(request("voca", "pred30"), "torchmetrics"));
    check_against(got, e.at("torchmetrics"));
    // the merge of pull request #3090 into torchmetrics' master (not the pull request's branch commits)
    REQUIRE(got.at("protocol").at("source").size() == 2);
    for (const auto& s : got.at("protocol").at("source")) CHECK(s.at("commit") == "5b8b757c71d1b0f0f056c0df63e3fd772974e8b0");
  }
  SECTION("facediffuser") {
    auto r = biwi_request("pred25");
    test::with_pred_fps(r, 25);
    check_against(test::eval_result(with_protocol(r, "facediffuser")), e.at("facediffuser"));
  }
}

TEST_CASE("metric mtm gives Perceptual-3D-Talking-Head's MTM (in-process)", "[pipeline][protocol][mtm]") {
  const json want = expected().at("mtm");
  auto r = request("voca", "pred30");
  r.metrics = "mtm";
  const json got = test::eval_result(r);
  REQUIRE(want.at("sequences").size() == 6);
  REQUIRE(got.at("sequences").size() == 6);
  int defined = 0;
  for (const json& q : got.at("sequences")) {
    const json& w = want.at("sequences").at(q.at("id").get<std::string>());
    INFO(q.at("id") << ": " << q.at("metrics").at("mtm") << ", numpy port: " << w);
    if (w.is_null()) {
      CHECK(q.at("metrics").at("mtm").is_null());
    } else {
      ++defined;
      CHECK(close_rel(q.at("metrics").at("mtm").get<double>(), w.get<double>()));
    }
  }
  CHECK(defined == want.at("with_a_value").get<int>());
  CHECK(close_rel(got.at("metrics").at("mtm").at("value").get<double>(), want.at("aggregate").get<double>()));
  CHECK(got.at("metrics").at("mtm").at("aggregation") == "mean_over_sequences_with_a_value");
  CHECK(got.at("metrics").at("mtm").at("unit") == "frames");
}

TEST_CASE("a protocol refuses options that contradict the preset, and unknown presets (in-process)", "[pipeline][protocol]") {
  const auto base = request("voca", "pred30");
  auto metrics = with_protocol(base, "3diface");
  metrics.metrics = "lip_max";
  check_refused(metrics, {"metrics"});
  auto pair = with_protocol(base, "3diface");
  pair.lip_pair = "1,2";
  check_refused(pair, {"lip_pair"});
  auto upper = with_protocol(base, "codetalker-vocaset");
  upper.upper_face = "forehead";
  check_refused(upper, {"upper_face"});
  auto lips = with_protocol(base, "imitator-vocaset");
  lips.lips_region = "upper_face";
  check_refused(lips, {"lips_region"});
  auto fps = with_protocol(base, "codetalker-biwi");
  test::with_pred_fps(fps, 30);
  check_refused(fps, {"pred_fps"});
  check_refused(with_protocol(base, "codetalker-biwi"), {"25 fps"});  // 60 fps data without data_fps 25
  check_refused(with_protocol(base, "nope"), {"unknown protocol 'nope'"});
}

TEST_CASE("no protocol: no protocol block and no new dialect (in-process)", "[pipeline][protocol]") {
  const json got = test::eval_result(request("voca", "pred30"));
  CHECK(!got.contains("protocol"));
  CHECK(got.at("metrics").size() == 12);
  for (const char* n : {"lve_3diface", "dtw_face_3diface", "lip_distance_bias", "mtm"}) CHECK(!got.at("metrics").contains(n));
}

TEST_CASE("condition all with sample metrics gives FaceDiffuser's diversity and ProbTalk3D's MEE and CE (in-process)",
          "[pipeline][samples]") {
  const json want = expected().at("samples");
  auto r = samples_request("predc");
  r.condition = "all";
  const json got = test::eval_result(r);
  const json& sm = got.at("sample_metrics");
  REQUIRE(want.at("aggregate").size() == 3);
  for (const auto& [name, value] : want.at("aggregate").items()) {
    INFO(name << " = " << sm.at(name).at("value") << ", numpy port: " << value);
    CHECK(close_rel(sm.at(name).at("value").get<double>(), value.get<double>()));
  }
  REQUIRE(want.at("sequences").size() == 6);
  REQUIRE(sm.at("sequences").size() == 6);
  for (const auto& [id, w] : want.at("sequences").items()) {
    const json& q = sm.at("sequences").at(id);
    CHECK(q.at("predictions") == 3);
    for (const char* n : {"diversity_facediffuser", "mee_probtalk3d", "ce_probtalk3d"}) {
      INFO(id << " " << n);
      CHECK(close_rel(q.at(n).get<double>(), w.at(n).get<double>()));
    }
    CHECK(q.at("ce_closest") == w.at("ce_closest"));
  }
  CHECK(sm.at("mee_probtalk3d").at("aggregation") == "pooled_frames");
  // Without condition all there is one prediction per sequence: refused.
  auto one = request("voca", "pred30");
  one.sample_metrics = "diversity_facediffuser";
  check_refused(one, {"condition all"});
}

TEST_CASE("the leaderboard with a protocol scores the methods as eval with it does (in-process)", "[pipeline][protocol]") {
  const ScratchDir& d = fixtures();
  ScratchDir out("protocol-lb");
  auto lbr = leaderboard_request(d / "voca", "test", {d / "pred30"}, out / "lb");
  lbr.predictions.protocol = "codetalker-vocaset";
  pipeline::run_leaderboard(lbr);
  const json lb = test::read_json(out / "lb/pred30.json");
  auto er = with_protocol(request("voca", "pred30"), "codetalker-vocaset");
  er.split = "test";
  const json ev = test::eval_result(er);
  CHECK(lb.at("protocol").at("name") == "codetalker-vocaset");
  REQUIRE(ev.at("metrics").size() == 2);
  REQUIRE(lb.at("metrics").size() == 2);
  for (const auto& [name, m] : ev.at("metrics").items()) CHECK(lb.at("metrics").at(name).at("value") == m.at("value"));
  auto bad = leaderboard_request(d / "voca", "test", {d / "pred30"}, out / "lb-bad");
  bad.predictions.protocol = "codetalker-vocaset";
  bad.metrics = "lip_max";
  CHECK_THAT(test::error_of([&] { pipeline::run_leaderboard(bad); }), Catch::Contains("metrics"));
}

TEST_CASE("_sample_<k> files: the sample metrics of the _condition_<k> folder and of the numpy port (in-process)",
          "[pipeline][samples]") {
  const json want = expected().at("samples_k");
  // No condition all: the samples of each sequence are its predictions.
  const json got = test::eval_result(samples_request("preds"));
  check_sample_metrics(got, want, 6);
  // The same files named _condition_<k>: the same values (ce_closest names the condition "0", "1", "2").
  auto byk = samples_request("predk");
  byk.condition = "all";
  const json byc = test::eval_result(byk);
  for (const char* n : {"diversity_facediffuser", "mee_probtalk3d", "ce_probtalk3d"})
    CHECK(got.at("sample_metrics").at(n).at("value") == byc.at("sample_metrics").at(n).at("value"));
  REQUIRE(byc.at("sample_metrics").at("sequences").size() == 6);
  for (const auto& [id, q] : got.at("sample_metrics").at("sequences").items()) {
    const json& c = byc.at("sample_metrics").at("sequences").at(id);
    for (const char* n : {"diversity_facediffuser", "mee_probtalk3d", "ce_probtalk3d"}) CHECK(q.at(n) == c.at(n));
    CHECK(std::to_string(q.at("ce_closest").get<int>()) == c.at("ce_closest").get<std::string>());
    CHECK(q.at("sequence") == id);
    CHECK(q.at("samples") == json::array({0, 1, 2}));
    CHECK(!c.contains("samples"));  // a folder without samples: the entries are as before
  }
  CHECK(got.at("sample_metrics").contains("predictions"));
  CHECK(!byc.at("sample_metrics").contains("predictions"));
}

TEST_CASE("_sample_<k> files: every sample scored, each weighing the same, and one sample on request (in-process)",
          "[pipeline][samples]") {
  const json want = expected().at("lip_max_samples");
  auto base = request("voca", "preds");
  base.metrics = "lip_max";
  const json all = test::eval_result(base);
  CHECK(close_rel(all.at("metrics").at("lip_max").at("value").get<double>(), want.at("mean_all").get<double>()));
  REQUIRE(want.at("per_sample").size() == 18);
  REQUIRE(all.at("sequences").size() == 18);
  for (const json& q : all.at("sequences")) {
    const std::string key = q.at("id").get<std::string>() + "_sample_" + std::to_string(q.at("sample").get<int>());
    INFO(key);
    CHECK(close_rel(q.at("metrics").at("lip_max").get<double>(), want.at("per_sample").at(key).get<double>()));
    CHECK(q.at("pred_file").get<std::string>().find(key + ".npy") != std::string::npos);
  }
  CHECK(all.at("pred").at("samples") == json::array({0, 1, 2}));
  CHECK(all.at("pred").at("sample_aggregation") == "each (sequence, condition, sample) is one item of the mean");
  CHECK(!all.at("pred").contains("sample"));

  auto r1 = base;
  r1.sample = 1;
  const json one = test::eval_result(r1);
  CHECK(close_rel(one.at("metrics").at("lip_max").at("value").get<double>(), want.at("mean_sample_1").get<double>()));
  REQUIRE(one.at("sequences").size() == 6);
  for (const json& q : one.at("sequences")) CHECK(q.at("sample") == 1);
  CHECK(one.at("pred").at("sample") == 1);
  CHECK(!one.at("pred").contains("sample_aggregation"));

  // A folder without samples: no sample keys anywhere.
  auto plain_r = request("voca", "pred30");
  plain_r.metrics = "lip_max";
  const json plain = test::eval_result(plain_r);
  CHECK(!plain.at("pred").contains("samples"));
  for (const json& q : plain.at("sequences")) CHECK(!q.contains("sample"));

  auto five = base;
  five.sample = 5;
  check_refused(five, {"sample", "has no sample 5 (has: 0, 1, 2)"});
  auto nosamples = request("voca", "predc");
  nosamples.metrics = "lip_max";
  nosamples.condition = "all";
  nosamples.sample = 1;
  check_refused(nosamples, {"sample", "holds no sample files"});
  auto both = r1;
  both.sample_metrics = "mee_probtalk3d";
  check_refused(both, {"sample_metrics", "sample"});
}

TEST_CASE("_condition_<c>_sample_<k> files: sample metrics per (sequence, condition) (in-process)", "[pipeline][samples]") {
  auto all_r = samples_request("predcs");
  all_r.condition = "all";
  const json got = test::eval_result(all_r);
  check_sample_metrics(got, expected().at("samples_cs"), 12);
  const json& q = got.at("sample_metrics").at("sequences").at("FaceTalk_170728_03272_TA_sentence22_condition_B");
  CHECK(q.at("condition") == "B");
  CHECK(q.at("samples") == json::array({0, 1}));
  CHECK(got.at("sequences").size() == 30);  // 6 sequences × (3 + 2) samples
  // One condition: its samples only.
  auto a_r = samples_request("predcs");
  a_r.condition = "A";
  const json a = test::eval_result(a_r);
  REQUIRE(a.at("sample_metrics").at("sequences").size() == 6);
  const json& qa = a.at("sample_metrics").at("sequences").at("FaceTalk_170728_03272_TA_sentence22_condition_A");
  const json want = expected();
  const json& wa = want.at("samples_cs").at("sequences").at("FaceTalk_170728_03272_TA_sentence22_condition_A");
  CHECK(close_rel(qa.at("mee_probtalk3d").get<double>(), wa.at("mee_probtalk3d").get<double>()));
  CHECK(a.at("sequences").size() == 18);
  // Several conditions and none chosen: refused as before.
  auto none = request("voca", "predcs");
  none.metrics = "lip_max";
  check_refused(none, {"several conditions (A, B)", "condition NAME, or condition all to score every one"});
}

TEST_CASE("sample folders that cannot be read unambiguously are refused (in-process)", "[pipeline][samples]") {
  const std::string sid = "FaceTalk_170728_03272_TA_sentence22";
  auto folder = [](const std::string& pred) {
    auto r = request("voca", pred);
    r.metrics = "lip_max";
    return r;
  };
  check_refused(folder("bad_mixed"), {"bad_mixed", "sequence '" + sid + "' has both sample files",
                                      "without a sample number (" + sid + ".npy)"});
  check_refused(folder("bad_mixed_cond"), {"sequence '" + sid + "' condition 'A' has both sample files", sid + "_condition_A.npy"});
  check_refused(folder("bad_dup"), {"bad_dup", "has sample 1 twice", sid + "_sample_01.npy", sid + "_sample_1.npy"});
  check_refused(folder("bad_k"), {sid + "_sample_x.npy", "sample number 'x' is not a whole number"});
}

TEST_CASE("sample_naming facediffuser reads FaceDiffuser's _condition_<subject>_<k> files as samples (in-process)",
          "[pipeline][samples]") {
  auto fd = samples_request("predfd");
  fd.sample_naming = "facediffuser";
  const json got = test::eval_result(fd);
  // The preds/ files, numbered from 1: the same values as preds/ and the numpy port.
  const json want = expected().at("samples_k");
  const json& sm = got.at("sample_metrics");
  REQUIRE(sm.at("sequences").size() == 6);
  for (const auto& [name, value] : want.at("aggregate").items())
    CHECK(close_rel(sm.at(name).at("value").get<double>(), value.get<double>()));
  REQUIRE(want.at("sequences").size() == 6);
  for (const auto& [id, w] : want.at("sequences").items()) {
    const json& q = sm.at("sequences").at(id + "_condition_FaceTalk_170904_00128_TA");
    CHECK(q.at("samples") == json::array({1, 2, 3}));
    CHECK(q.at("ce_closest").get<int>() == w.at("ce_closest").get<int>() + 1);
    CHECK(close_rel(q.at("ce_probtalk3d").get<double>(), w.at("ce_probtalk3d").get<double>()));
  }
  auto two_r = request("voca", "predfd");
  two_r.metrics = "lip_max";
  two_r.sample_naming = "facediffuser";
  two_r.sample = 2;
  const json two = test::eval_result(two_r);
  const json lm = expected().at("lip_max_samples");
  CHECK(close_rel(two.at("metrics").at("lip_max").at("value").get<double>(), lm.at("mean_sample_1").get<double>()));
  // By default the trailing number stays part of the condition name (3 conditions per sequence).
  auto plain_r = request("voca", "predfd");
  plain_r.metrics = "lip_max";
  plain_r.condition = "all";
  const json plain = test::eval_result(plain_r);
  CHECK(!plain.at("pred").contains("samples"));
  CHECK(plain.at("pred").at("conditions").size() == 3);
  auto other = request("voca", "predfd");
  other.metrics = "lip_max";
  other.sample_naming = "other";
  check_refused(other, {"sample_naming", "unknown naming 'other'"});
}

TEST_CASE("a protocol on data the preset was not made for is refused, naming the preset that fits (in-process)",
          "[pipeline][protocol]") {
  // The case: a BIWI-layout folder (biwib/, 25 fps) with a VOCASET preset.
  auto biwib = request("biwib", "predb");
  biwib.split = "test-a";
  check_refused(with_protocol(biwib, "codetalker-vocaset"),
                {"protocol: protocol codetalker-vocaset is for VOCASET (60 fps ground truth read [::2]); this data is "
                 "biwi at 25 fps: use protocol codetalker-biwi (also fit: facediffuser, torchmetrics)",
                 "protocol_force"});
  check_refused(with_protocol(request("biwib", "predb"), "imitator-vocaset"), {"use protocol codetalker-biwi"});
  check_refused(with_protocol(request("biwib", "predb"), "3diface"), {"is for VOCASET"});
  // A BIWI preset on 60 fps VOCASET-like data: the VOCASET preset of the same codebase first.
  check_refused(with_protocol(request("voca", "pred30"), "codetalker-biwi"),
                {"this data is faceformer at 60 fps: use protocol codetalker-vocaset", "data_fps 25"});
  auto force = request("voca", "pred30");
  force.protocol_force = true;
  check_refused(force, {"protocol_force", "needs protocol"});
}

TEST_CASE("protocol_force scores anyway, with a warning and the alignment that was done (in-process)", "[pipeline][protocol]") {
  const json want = expected().at("imitator-forced-25");
  auto r = with_protocol(biwi_request("pred25"), "imitator-vocaset");
  test::with_pred_fps(r, 25);
  r.protocol_force = true;
  const json got = test::eval_result(r);
  check_against(got, want);  // Imitator's formulas at 25 fps, no stride, both cut to the shorter
  const json& p = got.at("protocol");
  CHECK(p.at("forced") == true);
  CHECK(p.at("made_for") == "VOCASET (60 fps ground truth read [::2])");
  CHECK(p.at("alignment") ==
        "Imitator's script reads the ground truth with [::2] (60 -> 30 fps) and cuts it to the prediction's length; "
        "here: 25 fps ground truth, 25 fps predictions, no stride, both cut to the shorter");
  CHECK(any_warning(got, "was forced (--protocol-force) on faceformer data at 25 fps"));
}

TEST_CASE("the protocol block's alignment: the preset's text at its rates, what was done at others (in-process)",
          "[pipeline][protocol]") {
  // At the rates the presets were made for, the text (and the block) is as before.
  const json im = test::eval_result(with_protocol(request("voca", "pred30"), "imitator-vocaset"));
  CHECK(im.at("protocol").at("alignment") ==
        "ground truth read with [::2] (60 -> 30 fps), then cut to the prediction's length (lipbench: both to the shorter)");
  CHECK(!im.at("protocol").contains("forced"));
  CHECK(!im.at("protocol").contains("conditions"));
  const json ct = test::eval_result(with_protocol(biwi_request("pred25"), "codetalker-biwi"));
  CHECK(ct.at("protocol").at("alignment") ==
        "no stride (25 fps ground truth and predictions); the prediction cut to the ground truth's length (lipbench: both "
        "to the shorter)");
  // 60 fps predictions on 60 fps ground truth: no [::2], and the record says so.
  auto p60r = with_protocol(request("voca", "pred30"), "imitator-vocaset");
  test::with_pred_fps(p60r, 60);
  p60r.no_sanity_checks = true;
  const json p60 = test::eval_result(p60r);
  CHECK(p60.at("protocol").at("alignment") ==
        "Imitator's script reads the ground truth with [::2] (60 -> 30 fps) and cuts it to the prediction's length; "
        "here: 60 fps ground truth, 60 fps predictions, no stride, both cut to the shorter");
}

TEST_CASE("protocol codetalker-biwi on Test-B scores every condition with cal_metric.py's formulas (in-process)",
          "[pipeline][protocol]") {
  const json want = expected().at("codetalker-biwi-testb");
  const auto req = with_protocol(request("biwib", "predb"), "codetalker-biwi");
  const auto run = pipeline::evaluate_predictions(req);
  const json& got = run.json;
  REQUIRE(got.at("sequences").size() == 6);  // 3 Test-B sequences x conditions F2, M3
  for (const json& q : got.at("sequences")) {
    const std::string key = q.at("id").get<std::string>() + "_condition_" + q.at("condition").get<std::string>();
    INFO(key);
    for (const char* m : {"lve_codetalker", "fdd_codetalker"})
      CHECK(close_rel(q.at("metrics").at(m).get<double>(), want.at("files").at(key).at(m).get<double>()));
  }
  const json& p = got.at("protocol");
  for (const char* m : {"lve_codetalker", "fdd_codetalker"}) {
    INFO(m);
    CHECK(close_rel(got.at("metrics").at(m).at("value").get<double>(), want.at("aggregate").at(m).get<double>()));
    CHECK(close_rel(p.at("condition_aggregate").at(m).get<double>(), want.at("aggregate").at(m).get<double>()));
    REQUIRE(p.at("conditions").size() == 2);
    for (const char* c : {"F2", "M3"}) {
      CHECK(close_rel(p.at("conditions").at(c).at(m).get<double>(), want.at("conditions").at(c).at(m).get<double>()));
      CHECK(p.at("conditions").at(c).at("files") == 3);
    }
  }
  CHECK(p.at("condition_selection").get<std::string>().find("every condition") != std::string::npos);
  CHECK(got.at("pred").at("conditions") == json::array({"F2", "M3"}));
  CHECK(test::any_contains(run.notes, "every condition is scored"));  // the note the CLI prints
  // One condition on request: its files only, the means of that condition.
  auto f2r = req;
  f2r.condition = "F2";
  const json f2 = test::eval_result(f2r);
  CHECK(f2.at("sequences").size() == 3);
  CHECK(close_rel(f2.at("metrics").at("lve_codetalker").at("value").get<double>(),
                  want.at("conditions").at("F2").at("lve_codetalker").get<double>()));
  CHECK(!f2.at("protocol").contains("conditions"));
}

TEST_CASE("protocol facediffuser on a VOCASET-like folder with region files lips=lve.txt, upper_face=fdd.txt (in-process)",
          "[pipeline][protocol]") {
  const ScratchDir& d = fixtures();
  const json want = expected().at("facediffuser-voca");  // the script's formulas on gt[::2]
  const std::string lve = d / "fd_regions/lve.txt", fdd = d / "fd_regions/fdd.txt";
  const auto base = with_protocol(request("voca", "pred30"), "facediffuser");
  auto two = base;
  two.region_files = {"lips=" + lve, "upper_face=" + fdd};
  const json got = test::eval_result(two);
  check_against(got, want);
  CHECK(got.at("region_files") == json({{"lips", lve}, {"upper_face", fdd}}));
  CHECK(got.at("metrics").at("lve_codetalker").at("region").at("source") == lve);
  CHECK(got.at("protocol").at("regions").at("lips").at("files") == json::array({lve}));
  CHECK(got.at("protocol").at("regions").at("upper_face").at("files") == json::array({fdd}));
  // The comma list is the same.
  auto list_r = base;
  list_r.region_files = {"lips=" + lve + ",upper_face=" + fdd};
  const json list = test::eval_result(list_r);
  for (const auto& [name, m] : got.at("metrics").items()) CHECK(list.at("metrics").at(name).at("value") == m.at("value"));
  auto bare = base;
  bare.region_files = {"lips"};
  check_refused(bare, {"region", "expected NAME=FILE"});
  // A region the preset reads but the folder does not name: the hint is --region.
  auto forced = with_protocol(biwi_request("pred25"), "codetalker-vocaset");
  test::with_pred_fps(forced, 25);
  forced.protocol_force = true;
  check_refused(forced, {"no region 'forehead' (has: lips, upper_face), which protocol codetalker-vocaset reads; pass region "
                         "forehead=FILE"});
  auto none = base;
  none.region_files = {"lips=" + (d / "fd_regions/none.txt")};
  check_refused(none, {"none.txt", "region file not found"});
  // Without region files the message names the data's own regions, and nothing appended to them.
  const std::string what = test::eval_error(forced);
  CHECK(what.find(": no region 'forehead'") != std::string::npos);
  CHECK(what.find(" + ") == std::string::npos);
}

TEST_CASE("facediffuser's known regions include its Multiface masks, and a mismatch names every known file (in-process)",
          "[pipeline][protocol]") {
  auto r = with_protocol(biwi_request("pred25"), "facediffuser");
  test::with_pred_fps(r, 25);
  const json got = test::eval_result(r);
  // SHA-256 of the sorted unique indices (little-endian int32) of FaceDiffuser's
  // data/multiface/regions/weighted_mouth_mask.txt > 0.1 (1438 vertices) and forehead_mask.txt > 0.4
  // (656) @ 8d480dfc40df9af93b96cace5336b506f7b787bb, as its compute_objective_metrics.py thresholds
  // them, computed with numpy + hashlib from the files.
  const std::pair<const char*, const char*> multiface[] = {
      {"lips", "f13c0bd47c797cb65018a162433d74fa350cad43ea00e1a674b083f93c47d9cc"},
      {"upper_face", "ff3d3f7717402ea78fe3861b67e8ca250e395901f6ea11a14e9accd34d2017c6"}};
  for (const auto& [role, sha] : multiface) {
    INFO(role);
    const json& known = got.at("protocol").at("regions").at(role).at("known");
    REQUIRE(known.size() == 3);
    bool found = false;
    for (const json& k : known)
      found = found || (k.at("sha256") == sha && k.at("file").get<std::string>().find("data/multiface/regions/") != std::string::npos);
    CHECK(found);
    std::string warning;
    for (const auto& w : got.at("warnings"))
      if (w.get<std::string>().find(std::string("region '") + role + "'") != std::string::npos) warning = w.get<std::string>();
    for (const json& k : known) CHECK(warning.find(k.at("file").get<std::string>()) != std::string::npos);
  }
}

TEST_CASE("the result records the prediction files' dtype and whether they were rounded to float32 (in-process)",
          "[pipeline][eval]") {
  auto r64 = request("voca", "pred64");
  r64.metrics = "lip_max";
  const json f64 = test::eval_result(r64);
  CHECK(f64.at("pred").at("dtype") == "float64");
  CHECK(f64.at("pred").at("rounded_to_float32") == true);
  auto r32 = request("voca", "pred30");
  r32.metrics = "lip_max";
  const json f32 = test::eval_result(r32);
  CHECK(f32.at("pred").at("dtype") == "float32");
  CHECK(f32.at("pred").at("rounded_to_float32") == false);
}

TEST_CASE("without a split, a warning when the predictions do not cover the sequences they should (in-process)",
          "[pipeline][eval]") {
  // voca/: FaceTalk_170728_03272_TA is a training subject (sentences 1-40), FaceTalk_170809_00138_TA a
  // test subject (21-40); each has sentences 22-24. predcov/: 2 test sequences, so the reference is
  // split 'test' (3 sequences); predcov2/: those and a training sequence, in no single split, so all 6.
  auto lip_max = [](const std::string& pred) {
    auto r = request("voca", pred);
    r.metrics = "lip_max";
    return test::eval_result(r);
  };
  const json one = lip_max("predcov");
  const json& c = one.at("coverage");
  CHECK(c.at("reference") == "split 'test'");
  CHECK(c.at("reference_split") == "test");
  CHECK(c.at("reference_sequences") == 3);
  CHECK(c.at("covered") == 2);
  CHECK(c.at("uncovered") == json::array({"FaceTalk_170809_00138_TA_sentence24"}));
  CHECK(c.at("split").is_null());  // the keys of before are kept
  CHECK(one.at("missing").empty());
  bool warned = false;
  for (const auto& w : one.at("warnings"))
    warned = warned || w.get<std::string>().rfind("predictions cover 2 of the 3 sequences of split 'test' of ", 0) == 0;
  CHECK(warned);
  const json two = lip_max("predcov2");
  CHECK(two.at("coverage").at("reference") == "all sequences");
  CHECK(two.at("coverage").at("reference_sequences") == 6);
  CHECK(two.at("coverage").at("uncovered").size() == 3);
  // A folder covering everything gives no warning.
  const json all = lip_max("pred30");
  CHECK(all.at("coverage").at("uncovered").empty());
  for (const auto& w : all.at("warnings")) CHECK(w.get<std::string>().find("predictions cover") == std::string::npos);
}

TEST_CASE("the leaderboard with a protocol refuses data the preset was not made for unless forced (in-process)",
          "[pipeline][protocol]") {
  const ScratchDir& d = fixtures();
  ScratchDir out("protocol-lb-misfit");
  auto r = leaderboard_request(d / "biwib", "test-b", {d / "predb"}, out / "lb-misfit");
  r.predictions.condition = "all";
  r.predictions.protocol = "imitator-vocaset";
  CHECK_THAT(test::error_of([&] { pipeline::run_leaderboard(r); }), Catch::Contains("protocol imitator-vocaset is for VOCASET"));
  r.out = out / "lb-forced";
  r.predictions.protocol_force = true;
  pipeline::run_leaderboard(r);
  const json lb = test::read_json(out / "lb-forced/predb.json");
  CHECK(lb.at("protocol").at("forced") == true);
}

}  // namespace LIPBENCH_UNITY_ID
