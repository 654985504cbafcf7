// `lipbench leaderboard --shard K/N` in process (pipeline::run_leaderboard,
// pipeline/merge_leaderboard.hpp): the shards of the methods (baselines, a prediction folder, a
// model run first), run in any order into one folder and merged, give the unsharded leaderboard's
// files byte for byte once the command is its own, and its <method>.json but for the command. The
// unsharded leaderboard is the oracle. Then the merge's refusals.
#include <catch2/catch.hpp>

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "pipeline/leaderboard.hpp"
#include "pipeline/merge_leaderboard.hpp"
#include "pipeline/run.hpp"
#include "test_errors.hpp"
#include "test_cache.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
namespace fs = std::filesystem;
using nlohmann::json;
using Shards = std::vector<std::pair<std::string, json>>;

namespace {

/// lipbench synth's mini set and the tiny model's predictions of its test split (a prediction folder).
struct Setup {
  test::ScratchDir dir{"pipeline-leaderboard-shards"};
  std::string data, pred;
  Setup() {
    data = test::synth_dataset("mini");  // shared by the test processes (tests/test_cache.hpp)
    pred = dir / "tiny_pred";
    pipeline::RunRequest q;
    q.model = test::kTinyModel;
    q.data = data;
    q.split = "test";
    q.out = pred;
    q.threads = 1;
    q.progress = false;
    pipeline::run(q);
  }
};

Setup& setup() {
  static Setup s;
  return s;
}

pipeline::LeaderboardRequest request(const std::string& out) {
  pipeline::LeaderboardRequest r;
  r.data = setup().data;
  // A prediction folder twice: the second is named tiny_pred_2 whichever shard scores it.
  r.methods = {"static", setup().pred, "mean", setup().pred + "/"};
  r.models = {{"tiny", test::kTinyModel}};
  r.out = out;
  r.threads = 1;
  r.progress = false;
  r.command_line = "lipbench leaderboard (unsharded)";
  return r;
}

void run_shards(const std::string& out, int n, const std::vector<int>& order, const std::string& metrics = "all") {
  for (int k : order) {
    pipeline::LeaderboardRequest r = request(out);
    r.metrics = metrics;
    r.shard = pipeline::Shard{k, n};
    r.command_line = "lipbench leaderboard --shard " + std::to_string(k) + "/" + std::to_string(n);
    pipeline::run_leaderboard(r);
  }
}

Shards shard_files(const std::string& out, int n, const std::vector<int>& order) {
  Shards s;
  for (int k : order) {
    const std::string f = out + "/" + pipeline::leaderboard_shard_name({k, n});
    s.emplace_back(f, test::read_json(f));
  }
  return s;
}

std::set<std::string> top_files(const std::string& dir) {
  std::set<std::string> s;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file()) s.insert(e.path().filename().string());
  return s;
}

json without_command(json j) {
  j["lipbench"]["command"] = "";
  return j;
}

}  // namespace

TEST_CASE("leaderboard --shard: 1, 2, 3 and 7 shards (5 methods) merged are the unsharded leaderboard",
          "[pipeline][leaderboard][shard][sweep]") {
  Setup& s = setup();
  CHECK(pipeline::leaderboard_method_ids(request("x")) ==
        std::vector<std::string>{"static", s.pred, "mean", s.pred + "/", "model:tiny"});
  const std::string place = s.dir / "lb", oracle = place + ".oracle";
  pipeline::run_leaderboard(request(place));
  fs::rename(place, oracle);
  std::set<std::string> results = top_files(oracle);
  for (const char* f : {"leaderboard.md", "leaderboard.csv", "leaderboard.json"}) CHECK(results.erase(f) == 1);
  CHECK(results == std::set<std::string>{"static.json", "tiny_pred.json", "mean.json", "tiny_pred_2.json", "tiny.json"});
  for (int n : {1, 2, 3, 7}) {
    CAPTURE(n);
    std::vector<int> order;
    for (int k = n; k >= 1; --k) order.push_back(k);
    run_shards(place, n, order);
    std::set<std::string> got = top_files(place);
    for (int k = 1; k <= n; ++k) CHECK(got.erase(pipeline::leaderboard_shard_name({k, n})) == 1);
    CHECK(got == results);
    for (const std::string& f : results) {
      CAPTURE(f);
      CHECK(without_command(test::read_json(place + "/" + f)) == without_command(test::read_json(oracle + "/" + f)));
    }
    std::vector<int> up(order.rbegin(), order.rend());
    for (const Shards& given : {shard_files(place, n, order), shard_files(place, n, up)}) {
      const pipeline::LeaderboardFiles f = pipeline::merge_leaderboard_files(given, "lipbench leaderboard (unsharded)");
      CHECK(f.markdown == test::slurp(oracle + "/leaderboard.md"));
      CHECK(f.csv == test::slurp(oracle + "/leaderboard.csv"));
      CHECK(f.json == test::slurp(oracle + "/leaderboard.json"));
      CHECK(pipeline::merge_leaderboards(given, "lipbench leaderboard (unsharded)").dump(2) + "\n" == f.json);
    }
    fs::remove_all(place);
  }
}

TEST_CASE("leaderboard --shard: the merge refuses overlapping, missing and foreign shards, naming file and field",
          "[pipeline][leaderboard][shard]") {
  Setup& s = setup();
  const std::string out = s.dir / "refusals";
  run_shards(out, 3, {1, 2, 3});
  const Shards all = shard_files(out, 3, {1, 2, 3});
  auto refused = [](const Shards& g) { return test::catch_error([&] { pipeline::merge_leaderboard_files(g); }); };
  CHECK_NOTHROW(pipeline::merge_leaderboard_files(all));

  Shards twice = all;
  twice.push_back({s.dir / "copy.json", all[2].second});
  test::Caught c = refused(twice);
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains(s.dir / "copy.json") && Catch::Contains("shard.index"));

  c = refused({all[1], all[2]});
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains(out + "/leaderboard.shard-0001-of-0003.json") && Catch::Contains("missing"));

  const std::string other = s.dir / "refusals_metrics";
  run_shards(other, 3, {2}, "lip_max");
  const std::string f2 = other + "/" + pipeline::leaderboard_shard_name({2, 3});
  c = refused({all[0], {f2, test::read_json(f2)}, all[2]});
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains(f2) && Catch::Contains("settings.metrics") && Catch::Contains("differs"));

  Shards stolen = all;
  const std::string id = all[1].second["rows"].begin().key();
  stolen[0].second["rows"][id] = all[1].second["rows"][id];
  CHECK_THAT(refused(stolen).what, Catch::Contains("rows." + id));
  Shards wrong = all;
  wrong[0].second["shard"]["kind"] = "run";
  CHECK_THAT(refused(wrong).what, Catch::Contains(all[0].first) && Catch::Contains("shard.kind"));
  c = refused({all[0], {out + "/static.json", test::read_json(out + "/" + all[0].second["rows"].begin().value()["name"].get<std::string>() + ".json")}});
  CHECK_THAT(c.what, Catch::Contains(out + "/static.json") && Catch::Contains("format"));
}

}  // namespace LIPBENCH_UNITY_ID
