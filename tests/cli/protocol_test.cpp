// `lipbench eval --protocol X` and the sample flags as a user runs them, on the files of
// tools/fixtures/protocol_fixtures.py (numpy ports of each codebase's own evaluation script;
// docs/METRICS.md "Protocol presets"): one preset end to end against its port, what the summary on
// stdout says, the CSV, --sample's parsing, --region, --sample-naming, exit 2 with one line, the
// leaderboard's --protocol-force. Every preset, sample metric and refusal is tested in-process in
// tests/pipeline/protocol_test.cpp.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using nlohmann::json;

using lipbench::test::ScratchDir;

namespace {

using lipbench::test::close_rel;

/// The fixture folder, generated once per test process.
const lipbench::test::FixtureDir fixtures("protocol", "protocol_fixtures.py");

json expected() { return lipbench::test::read_json(fixtures() / "expected.json"); }

/// Runs eval with `args`, returns the result JSON.
json eval_json(const std::string& args) { return lipbench::test::eval_json(fixtures(), args); }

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

}  // namespace

TEST_CASE("eval --protocol imitator-vocaset gives Imitator's script's numbers", "[cli][protocol]") {
  const ScratchDir& d = fixtures();
  const json want = expected().at("imitator-vocaset");
  const json got = eval_json("--data " + (d / "voca") + " --pred " + (d / "pred30") + " --protocol imitator-vocaset");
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

TEST_CASE("eval --protocol refuses flags that contradict the preset, and unknown presets, with exit 2 and one line", "[cli][protocol]") {
  const ScratchDir& d = fixtures();
  const std::string base = "eval --data " + (d / "voca") + " --pred " + (d / "pred30") + " --quiet ";
  struct Case {
    std::string args, flag;
  };
  // Two of the refusals (every one is checked in-process, tests/pipeline/protocol_test.cpp).
  const Case cases[] = {{"--protocol 3diface --metrics lip_max", "--metrics"}, {"--protocol nope", "unknown protocol 'nope'"}};
  for (const Case& c : cases) {
    auto r = lipbench::test::lipbench(base + c.args);
    INFO(c.args << ": " << r.err);
    CHECK(r.exit_code == 2);
    CHECK(r.err.find(c.flag) != std::string::npos);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);  // one line
  }
}

// ---- _sample_<k> files (tools/fixtures/protocol_fixtures.py, write_samples) ----------------------

namespace {

const char* kAllSampleMetrics = " --sample-metrics diversity_facediffuser,mee_probtalk3d,ce_probtalk3d";

/// Runs eval, expecting exit 2 and one line on stderr containing every part of `parts`.
void check_refused(const std::string& args, const std::vector<std::string>& parts) {
  auto r = lipbench::test::lipbench("eval " + args + " --quiet");
  INFO("eval " << args << "\n" << r.err);
  CHECK(r.exit_code == 2);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  for (const auto& p : parts) CHECK(r.err.find(p) != std::string::npos);
}

}  // namespace

TEST_CASE("eval's summary on stdout has a row per sample metric, with the JSON's value", "[cli][samples]") {
  const ScratchDir& d = fixtures();
  const std::string args = "eval --data " + (d / "voca") + " --pred " + (d / "preds") + " --metrics lip_max" + kAllSampleMetrics;
  auto r = lipbench::test::lipbench(args);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const json want = expected().at("samples_k");
  int rows = 0;
  std::istringstream lines(r.out);
  for (std::string line; std::getline(lines, line);) {
    std::istringstream f(line);
    std::string name, value;
    f >> name >> value;
    if (name != "diversity_facediffuser" && name != "mee_probtalk3d" && name != "ce_probtalk3d") continue;
    INFO(line);
    ++rows;
    CHECK(close_rel(std::stod(value), want.at("aggregate").at(name).get<double>(), 1e-5));  // the table prints 6 digits
    CHECK_THAT(line, Catch::Matchers::Contains("(samples)"));
  }
  CHECK(rows == 3);
}

TEST_CASE("eval --sample K scores one sample, --csv says the sample of each row, --sample takes only numbers",
          "[cli][samples]") {
  const ScratchDir& d = fixtures();
  const json want = expected().at("lip_max_samples");
  const std::string base = "--data " + (d / "voca") + " --pred " + (d / "preds") + " --metrics lip_max";
  const json one = eval_json(base + " --sample 1");
  CHECK(close_rel(one.at("metrics").at("lip_max").at("value").get<double>(), want.at("mean_sample_1").get<double>()));
  CHECK(one.at("pred").at("sample") == 1);

  // The CSV says the sample of each row.
  const std::string csv = d / "samples.csv";
  auto r = lipbench::test::lipbench("eval " + base + " --csv " + csv + " --quiet");
  REQUIRE(r.exit_code == 0);
  std::ifstream in(csv);
  REQUIRE(in.good());
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK(text.rfind("id,subject,sample,frames,frames_dropped,lip_max\n", 0) == 0);
  CHECK(text.find("FaceTalk_170728_03272_TA_sentence22,FaceTalk_170728_03272_TA,2,") != std::string::npos);

  check_refused(base + " --sample -1", {"--sample", "not a sample number"});
  check_refused(base + " --sample x", {"--sample", "not a sample number"});
}

TEST_CASE("eval --sample-naming facediffuser reads FaceDiffuser's _condition_<subject>_<k> files as samples", "[cli][samples]") {
  const ScratchDir& d = fixtures();
  const json got = eval_json("--data " + (d / "voca") + " --pred " + (d / "predfd") + " --metrics lip_max --sample-naming facediffuser");
  CHECK(got.at("pred").at("samples") == json::array({1, 2, 3}));
}

TEST_CASE("inspect reports the samples of a prediction folder", "[cli][samples]") {
  const ScratchDir& d = fixtures();
  auto r = lipbench::test::lipbench("inspect " + (d / "predcs") + " --json");
  REQUIRE(r.exit_code == 0);
  const json j = json::parse(r.out);
  CHECK(j.at("files") == 30);
  CHECK(j.at("sample_numbers") == json::array({0, 1, 2}));
  CHECK(j.at("sampled_sequences") == 12);
  CHECK(j.at("samples_per_sequence") == json({{"min", 2}, {"max", 3}}));
  auto p = lipbench::test::lipbench("inspect " + (d / "pred30") + " --json");
  REQUIRE(p.exit_code == 0);
  CHECK(!json::parse(p.out).contains("sample_numbers"));
  auto fd = lipbench::test::lipbench("inspect " + (d / "predfd") + " --json --sample-naming facediffuser");
  REQUIRE(fd.exit_code == 0);
  CHECK(json::parse(fd.out).at("sample_numbers") == json::array({1, 2, 3}));
}

// ---- issue 25: presets that fit the data and say what they did -----------------------------------

TEST_CASE("eval --protocol codetalker-biwi on Test-B: the summary line and the note say every condition is scored",
          "[cli][protocol]") {
  const ScratchDir& d = fixtures();
  auto r = lipbench::test::lipbench("eval --data " + (d / "biwib") + " --pred " + (d / "predb") + " --protocol codetalker-biwi");
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.rfind("3 sequences x 2 conditions (6 predictions), ", 0) == 0);
  CHECK(r.err.find("every condition is scored") != std::string::npos);
}

TEST_CASE("eval --region NAME=FILE is repeatable", "[cli][protocol]") {
  const ScratchDir& d = fixtures();
  const std::string lve = d / "fd_regions/lve.txt", fdd = d / "fd_regions/fdd.txt";
  const json got = eval_json("--data " + (d / "voca") + " --pred " + (d / "pred30") + " --protocol facediffuser --region lips=" +
                             lve + " --region upper_face=" + fdd);
  CHECK(got.at("region_files") == json({{"lips", lve}, {"upper_face", fdd}}));
}

TEST_CASE("eval's summary line counts sequences and samples separately", "[cli][samples]") {
  const ScratchDir& d = fixtures();
  auto r = lipbench::test::lipbench("eval --data " + (d / "voca") + " --pred " + (d / "preds") + " --metrics lip_max");
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.rfind("6 sequences x 3 samples (18 predictions), ", 0) == 0);
  auto cs = lipbench::test::lipbench("eval --data " + (d / "voca") + " --pred " + (d / "predcs") +
                                     " --metrics lip_max --condition all");
  REQUIRE(cs.exit_code == 0);
  CHECK(cs.out.rfind("6 sequences x 2 conditions x 2-3 samples (30 predictions), ", 0) == 0);
  auto one = lipbench::test::lipbench("eval --data " + (d / "voca") + " --pred " + (d / "pred30") + " --metrics lip_max");
  REQUIRE(one.exit_code == 0);
  CHECK(one.out.rfind("6 sequences, ", 0) == 0);
}

TEST_CASE("leaderboard --protocol refuses data the preset was not made for unless --protocol-force", "[cli][protocol]") {
  const ScratchDir& d = fixtures();
  const std::string base = "leaderboard --data " + (d / "biwib") + " --split test-b --condition all --methods " + (d / "predb") +
                           " --protocol imitator-vocaset --quiet --out ";
  auto refused = lipbench::test::lipbench(base + (d / "lb-misfit"));
  CHECK(refused.exit_code == 2);
  CHECK(refused.err.find("protocol imitator-vocaset is for VOCASET") != std::string::npos);
  auto forced = lipbench::test::lipbench(base + (d / "lb-forced") + " --protocol-force");
  INFO(forced.err);
  REQUIRE(forced.exit_code == 0);
  const json lb = lipbench::test::read_json(d / "lb-forced/predb.json");
  CHECK(lb.at("protocol").at("forced") == true);
}

}  // namespace LIPBENCH_UNITY_ID
