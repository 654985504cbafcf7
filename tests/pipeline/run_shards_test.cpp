// `lipbench run --shard K/N` in process (pipeline::run, pipeline/merge_runs.hpp): the shards of a
// split, run in any order into one folder and merged, give the unsharded run's files byte for byte
// (cmp) and its run.json but for the command; an eval of the merged folder is the eval of the
// unsharded one. The unsharded run is the oracle. Then the refusals of the merge and of a shard.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "core/atomic_file.hpp"
#include "io/safetensors.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/merge_runs.hpp"
#include "pipeline/run.hpp"
#include "test_errors.hpp"
#include "test_cache.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
namespace fs = std::filesystem;
using nlohmann::json;
using Records = std::vector<std::pair<std::string, json>>;

namespace {

/// lipbench synth's mini set (test split: 6 sequences of one subject, V = 1000) and the committed
/// tiny Imitator model (4 identity classes, none of them the test subject).
struct Setup {
  test::ScratchDir dir{"pipeline-run-shards"};
  std::string data = test::synth_dataset("mini");  // shared by the test processes (tests/test_cache.hpp)
};

Setup& setup() {
  static Setup s;
  return s;
}

pipeline::RunRequest request(const std::string& out, const std::string& rule) {
  pipeline::RunRequest q;
  q.model = test::kTinyModel;
  q.data = setup().data;
  q.split = "test";
  q.out = out;
  q.condition_rule = rule;
  q.threads = 1;
  q.progress = false;
  q.command_line = "lipbench run (unsharded)";
  return q;
}

std::set<std::string> entries(const std::string& dir) {
  std::set<std::string> s;
  for (const auto& e : fs::directory_iterator(dir)) s.insert(e.path().filename().string());
  return s;
}

std::set<std::string> npy_files(const std::string& dir) {
  std::set<std::string> s;
  for (const std::string& f : entries(dir))
    if (fs::path(f).extension() == ".npy") s.insert(f);
  return s;
}

/// cmp(1)'s verdict: the two files are byte for byte the same.
bool cmp_same(const std::string& a, const std::string& b) { return test::run("cmp -s '" + a + "' '" + b + "'").exit_code == 0; }

/// Runs shards `order` (1-based indices) of N into `out`.
void run_shards(const std::string& out, const std::string& rule, int n, const std::vector<int>& order) {
  for (int k : order) {
    pipeline::RunRequest q = request(out, rule);
    q.shard = pipeline::Shard{k, n};
    q.command_line = "lipbench run --shard " + std::to_string(k) + "/" + std::to_string(n);
    pipeline::run(q);
  }
}

Records records(const std::string& out, int n, const std::vector<int>& order) {
  Records r;
  for (int k : order) {
    const std::string f = out + "/" + pipeline::run_shard_record_name({k, n});
    r.emplace_back(f, test::read_json(f));
  }
  return r;
}

std::vector<int> reversed(int n) {
  std::vector<int> v;
  for (int k = n; k >= 1; --k) v.push_back(k);
  return v;
}

}  // namespace

TEST_CASE("run --shard: N shards in any order, merged, are the unsharded run (files by cmp, run.json, eval)",
          "[pipeline][run][shard][sweep]") {
  Setup& s = setup();
  for (const std::string rule : {pipeline::kRuleFixed, pipeline::kRuleSeenSelf}) {
    const std::string oracle = s.dir / ("oracle_" + rule);
    const pipeline::RunSummary whole = pipeline::run(request(oracle, rule));
    const std::set<std::string> want = npy_files(oracle);
    // 6 test sequences; under seen-self-unseen-all each has one file per training subject (4).
    REQUIRE(want.size() == (rule == pipeline::kRuleFixed ? 6u : 24u));
    for (int n : {1, 2, 3, 8}) {  // 8 > 6 sequences: shards 1, 4 and 7 are empty
      CAPTURE(rule, n);
      const std::string out = s.dir / ("sharded_" + rule + "_" + std::to_string(n));
      run_shards(out, rule, n, reversed(n));
      CHECK(npy_files(out) == want);
      for (const std::string& f : want) {
        CAPTURE(f);
        CHECK(cmp_same(oracle + "/" + f, out + "/" + f));
      }
      std::set<std::string> recs;
      for (int k = 1; k <= n; ++k) recs.insert(pipeline::run_shard_record_name({k, n}));
      std::set<std::string> listed = entries(out);
      for (const std::string& f : want) listed.erase(f);
      CHECK(listed == recs);  // no run.json yet, no temporary file left
      // Each shard holds floor(K·6/N) − floor((K−1)·6/N) sequences (docs/SCALE.md), worked by hand.
      size_t sum = 0;
      for (int k = 1; k <= n; ++k) {
        const json r = test::read_json(out + "/" + pipeline::run_shard_record_name({k, n}));
        const size_t share = static_cast<size_t>(k * 6 / n - (k - 1) * 6 / n);
        CHECK(r.at("shard").at("sequences").size() == share);
        CHECK(r.at("inputs").at("sequences") == share);
        sum += share;
      }
      CHECK(sum == 6);

      // Merged in two orders: the unsharded run.json byte for byte once the command is its own.
      std::vector<int> order = reversed(n);
      std::rotate(order.begin(), order.begin() + n / 2, order.end());
      for (const Records& given : {records(out, n, order), records(out, n, reversed(n))}) {
        const json merged = pipeline::merge_run_records(given, "lipbench run (unsharded)");
        CHECK(merged.dump(2) + "\n" == test::slurp(oracle + "/run.json"));
        CHECK(merged == whole.record);
      }
      json other = pipeline::merge_run_records(records(out, n, reversed(n)));  // no command given: shard 1's
      CHECK(other.at("lipbench").at("command") == "lipbench run --shard 1/" + std::to_string(n));
      other["lipbench"]["command"] = "lipbench run (unsharded)";
      CHECK(other == whole.record);

      if (n == 3) {
        // eval reads run.json: the merged folder scores as the unsharded folder, in the same place.
        write_file_atomic(out + "/run.json", pipeline::merge_run_records(records(out, n, order), "lipbench run (unsharded)").dump(2) + "\n");
        const std::string place = s.dir / ("eval_place_" + rule);
        auto eval_at = [&](const std::string& folder) {
          fs::rename(folder, place);
          pipeline::EvalRequest e;
          e.data = s.data;
          e.pred = place;
          e.split = "test";
          if (rule == pipeline::kRuleSeenSelf) e.condition = "all";
          e.threads = 1;
          e.progress = false;
          e.command_line = "lipbench eval";
          pipeline::EvalRun r = pipeline::evaluate_predictions(e);
          fs::rename(place, folder);
          return r;
        };
        const pipeline::EvalRun a = eval_at(oracle);
        const pipeline::EvalRun b = eval_at(out);
        CHECK(a.json.contains("prediction_provenance"));
        CHECK(a.json.dump(1) == b.json.dump(1));
        CHECK(a.notes == b.notes);
      }
    }
  }
}

TEST_CASE("run --shard: a re-run of a shard replaces its own files with the same bytes, and eval of an unmerged folder notes it",
          "[pipeline][run][shard]") {
  Setup& s = setup();
  const std::string out = s.dir / "rerun";
  run_shards(out, pipeline::kRuleFixed, 2, {2});
  const std::string rec = out + "/" + pipeline::run_shard_record_name({2, 2});
  const std::string first = test::slurp(rec);
  std::map<std::string, std::string> bytes;
  for (const std::string& f : npy_files(out)) bytes[f] = test::slurp(out + "/" + f);
  CHECK(bytes.size() == 3);
  fs::remove(out + "/" + bytes.begin()->first);  // as if interrupted after the others
  run_shards(out, pipeline::kRuleFixed, 2, {2});
  CHECK(test::slurp(rec) == first);
  for (const auto& [f, b] : bytes) CHECK(test::slurp(out + "/" + f) == b);

  pipeline::EvalRequest e;
  e.data = s.data;
  e.pred = out;
  e.split = "test";
  e.progress = false;
  const pipeline::EvalRun r = pipeline::evaluate_predictions(e);
  CHECK_FALSE(r.json.contains("prediction_provenance"));
  bool noted = false;
  for (const std::string& n : r.notes) noted |= n.find("no run.json") != std::string::npos && n.find("lipbench merge") != std::string::npos;
  CHECK(noted);
}

TEST_CASE("run --shard: the merge refuses overlapping, missing, foreign and incomplete shards, naming file and field",
          "[pipeline][run][shard]") {
  Setup& s = setup();
  const std::string out = s.dir / "refusals";
  run_shards(out, pipeline::kRuleFixed, 3, {1, 2, 3});
  const Records all = records(out, 3, {1, 2, 3});
  auto refused = [](const Records& r) { return test::catch_error([&] { pipeline::merge_run_records(r); }); };

  // The same shard twice: overlap.
  Records twice = all;
  twice.push_back(all[1]);
  twice.back().first = s.dir / "copy_of_shard_2.json";
  test::Caught c = refused(twice);
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains("shard.index") && Catch::Contains("overlap"));

  // A missing shard: the file it would be is named.
  c = refused({all[0], all[2]});
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains(out + "/run.shard-0002-of-0003.json") && Catch::Contains("missing"));

  // Shards of two splits into N.
  const std::string two = s.dir / "refusals_two";
  run_shards(two, pipeline::kRuleFixed, 2, {2});
  c = refused({all[0], all[1], {two + "/" + pipeline::run_shard_record_name({2, 2}), test::read_json(two + "/" + pipeline::run_shard_record_name({2, 2}))}});
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains("run.shard-0002-of-0002.json") && Catch::Contains("shard.count"));

  // A shard of another model (the same path, other bytes: its hash differs) and of another condition.
  const std::string model = s.dir / "model.safetensors";
  fs::copy_file(test::kTinyModel, model, fs::copy_options::overwrite_existing);
  const std::string other = s.dir / "refusals_model";
  pipeline::RunRequest q = request(other, pipeline::kRuleFixed);
  q.model = model;
  q.shard = pipeline::Shard{1, 3};
  pipeline::run(q);
  {
    io::SafeTensors st = io::SafeTensors::open(test::kTinyModel);
    std::vector<io::TensorToWrite> w;
    for (const auto& [name, v] : st.tensors()) w.push_back({name, v.shape, v.to_float()});
    std::map<std::string, std::string> meta = st.metadata();
    meta["note"] = "another model";
    io::write_safetensors(model, w, meta);
  }
  q.shard = pipeline::Shard{2, 3};
  pipeline::run(q);
  fs::copy_file(out + "/run.shard-0003-of-0003.json", other + "/run.shard-0003-of-0003.json");
  for (const std::string& f : npy_files(out)) fs::copy_file(out + "/" + f, other + "/" + f, fs::copy_options::skip_existing);
  c = refused(records(other, 3, {1, 2, 3}));
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains(other + "/run.shard-0002-of-0003.json") && Catch::Contains("model.sha256") &&
                         Catch::Contains("differs"));
  const std::string cond = s.dir / "refusals_condition";
  pipeline::RunRequest q3 = request(cond, pipeline::kRuleFixed);
  q3.condition = "3";
  q3.shard = pipeline::Shard{3, 3};
  pipeline::run(q3);
  c = refused({all[0], all[1], {cond + "/run.shard-0003-of-0003.json", test::read_json(cond + "/run.shard-0003-of-0003.json")}});
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains("run.shard-0003-of-0003.json") && Catch::Contains("differs"));

  // Not a shard record (the unsharded run.json), another command's shard.
  const std::string oracle = s.dir / "refusals_oracle";
  pipeline::run(request(oracle, pipeline::kRuleFixed));
  c = refused({all[0], {oracle + "/run.json", test::read_json(oracle + "/run.json")}});
  CHECK_THAT(c.what, Catch::Contains(oracle + "/run.json") && Catch::Contains("shard"));
  Records foreign = all;
  foreign[1].second["shard"]["kind"] = "ablate";
  CHECK_THAT(refused(foreign).what, Catch::Contains("shard.kind"));

  // A shard whose sequences are not its share, a sequence in two shards.
  Records moved = all;
  moved[0].second["shard"]["sequences"][0] = "SynthTalk_000006_TA_sentence99";
  CHECK_THAT(refused(moved).what, Catch::Contains("shard.sequences"));
  Records dup = all;
  dup[1].second["shard"]["sequences"][0] = all[0].second["shard"]["sequences"][0];
  CHECK_THAT(refused(dup).what, Catch::Contains("shard.sequences") && Catch::Contains("overlap"));

  // A prediction missing from the folder, and one that no shard wrote.
  const std::string lost = out + "/" + all[1].second["shard"]["files"][0].get<std::string>();
  fs::rename(lost, lost + ".away");
  c = refused(all);
  CHECK_THAT(c.what, Catch::Contains(lost) && Catch::Contains("missing"));
  fs::rename(lost + ".away", lost);
  fs::copy_file(lost, out + "/stray.npy");
  c = refused(all);
  CHECK_THAT(c.what, Catch::Contains(out + "/stray.npy") && Catch::Contains("none of the shards"));
  fs::remove(out + "/stray.npy");
  CHECK_NOTHROW(pipeline::merge_run_records(all));
}

TEST_CASE("run --shard: refused with --audio, into a folder holding a complete run or another split's shards", "[pipeline][run][shard]") {
  Setup& s = setup();
  pipeline::RunRequest a = request(s.dir / "audio.npy", "");
  a.data.clear();
  a.audio = "x.wav";
  a.templ = "t.npy";
  a.shard = pipeline::Shard{1, 2};
  test::Caught c = test::catch_error([&] { pipeline::run(a); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains("shard") && Catch::Contains("data"));

  const std::string whole = s.dir / "complete";
  pipeline::run(request(whole, pipeline::kRuleFixed));
  const std::set<std::string> before = entries(whole);
  pipeline::RunRequest q = request(whole, pipeline::kRuleFixed);
  q.shard = pipeline::Shard{1, 2};
  c = test::catch_error([&] { pipeline::run(q); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains(whole + "/run.json"));
  CHECK(entries(whole) == before);
  q.force = true;  // --force: the shard is added and the stale run.json removed
  pipeline::run(q);
  CHECK_FALSE(fs::exists(whole + "/run.json"));
  CHECK(fs::exists(whole + "/run.shard-0001-of-0002.json"));

  const std::string mixed = s.dir / "mixed";
  run_shards(mixed, pipeline::kRuleFixed, 3, {1});
  const std::set<std::string> had = entries(mixed);
  pipeline::RunRequest m = request(mixed, pipeline::kRuleFixed);
  m.shard = pipeline::Shard{2, 4};
  c = test::catch_error([&] { pipeline::run(m); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains(mixed + "/run.shard-0001-of-0003.json") && Catch::Contains("another split"));
  CHECK(entries(mixed) == had);
}

}  // namespace LIPBENCH_UNITY_ID
