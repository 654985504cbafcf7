// `lipbench ablate refs|stages --shard K/N` in process (pipeline::run_ablate,
// pipeline/merge_ablation.hpp): the shards of the sweep's jobs, run in any order into one folder,
// leave the unsharded sweep's predictions byte for byte (cmp), its results and logs but for the
// command, and merge into its table files byte for byte once the command is its own. The unsharded
// sweep is the oracle. Then the merge's and the shard's refusals.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "pipeline/ablate.hpp"
#include "pipeline/merge_ablation.hpp"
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

/// lipbench synth's mini set; the committed tiny Imitator model adapted to its test subject with a
/// few epochs (the sweep's cost, not its quality, is what these tests need small).
struct Setup {
  test::ScratchDir dir{"pipeline-ablate-shards"};
  std::string data = test::synth_dataset("mini");  // shared by the test processes (tests/test_cache.hpp)
};

Setup& setup() {
  static Setup s;
  return s;
}

pipeline::AblateRequest request(const std::string& kind, const std::string& out) {
  pipeline::AblateRequest r;
  r.kind = kind;
  r.adapt.model = test::kTinyModel;
  r.adapt.data = setup().data;
  r.adapt.subject = "SynthTalk_000006_TA";
  r.adapt.epochs = "3,3";
  r.adapt.threads = 1;
  r.adapt.progress = false;
  r.adapt.command_line = "lipbench ablate (unsharded)";
  r.refs_list = "1,3,2";  // not sorted: the rows keep this order, the shards split the sorted ids
  r.stage_refs = 2;
  r.out = out;
  r.progress = false;
  return r;
}

void run_shards(const std::string& kind, const std::string& out, int n, const std::vector<int>& order,
                const std::string& seed_text = "") {
  for (int k : order) {
    pipeline::AblateRequest r = request(kind, out);
    r.shard = pipeline::Shard{k, n};
    r.adapt.command_line = "lipbench ablate --shard " + std::to_string(k) + "/" + std::to_string(n);
    if (!seed_text.empty()) r.adapt.seed = std::stoull(seed_text);
    pipeline::run_ablate(r);
  }
}

Shards shard_files(const std::string& out, int n, const std::vector<int>& order) {
  Shards s;
  for (int k : order) {
    const std::string f = out + "/" + pipeline::ablation_shard_name({k, n});
    s.emplace_back(f, test::read_json(f));
  }
  return s;
}

std::set<std::string> tree(const std::string& dir) {
  std::set<std::string> s;
  for (const auto& e : fs::recursive_directory_iterator(dir)) s.insert(fs::relative(e.path(), dir).string());
  return s;
}

bool cmp_same(const std::string& a, const std::string& b) { return test::run("cmp -s '" + a + "' '" + b + "'").exit_code == 0; }

json without_command(json j) {
  for (const char* p : {"/lipbench/command", "/provenance/lipbench/command"})
    if (j.contains(json::json_pointer(p))) j[json::json_pointer(p)] = "";
  return j;
}

/// The oracle (the unsharded sweep, moved to `<place>.oracle`) against the shards of N run into
/// `place`, for each N in `counts`.
void check_against_oracle(const std::string& kind, const std::vector<int>& counts) {
  Setup& s = setup();
  const std::string place = s.dir / ("ablate_" + kind), oracle = place + ".oracle";
  pipeline::run_ablate(request(kind, place));
  fs::rename(place, oracle);
  const std::string stem = kind == "refs" ? "table1" : "table2";
  std::set<std::string> want = tree(oracle);
  for (const char* f : {".md", ".csv", ".tex", ".json"}) want.erase(stem + f);
  want.erase(kind == "refs" ? "figure1.png" : "figure2.png");
  for (int n : counts) {
    CAPTURE(kind, n);
    std::vector<int> order;
    for (int k = n; k >= 1; --k) order.push_back(k);
    run_shards(kind, place, n, order);
    std::set<std::string> got = tree(place);
    for (int k = 1; k <= n; ++k) CHECK(got.erase(pipeline::ablation_shard_name({k, n})) == 1);
    CHECK(got == want);  // the variants' outputs, nothing else (no temporary folder left)
    for (const std::string& f : want) {
      CAPTURE(f);
      if (fs::path(f).extension() == ".npy") CHECK(cmp_same(oracle + "/" + f, place + "/" + f));
      if (fs::path(f).extension() == ".json")  // results/<key>.json, logs/<key>.log.json
        CHECK(without_command(test::read_json(place + "/" + f)) == without_command(test::read_json(oracle + "/" + f)));
    }
    // Merged in run order and reversed: the four table files of the unsharded sweep, byte for byte.
    std::vector<int> up(order.rbegin(), order.rend());
    for (const Shards& given : {shard_files(place, n, order), shard_files(place, n, up)}) {
      const reports::AblationFiles t = pipeline::merge_ablation_files(given, "lipbench ablate (unsharded)");
      CHECK(t.markdown == test::slurp(oracle + "/" + stem + ".md"));
      CHECK(t.csv == test::slurp(oracle + "/" + stem + ".csv"));
      CHECK(t.latex == test::slurp(oracle + "/" + stem + ".tex"));
      CHECK(t.json == test::slurp(oracle + "/" + stem + ".json"));
      CHECK(pipeline::merge_ablation_results(given, "lipbench ablate (unsharded)").dump(1) + "\n" == t.json);
    }
    const json by_first = pipeline::merge_ablation_results(shard_files(place, n, order));
    CHECK(by_first.at("provenance").at("lipbench").at("command") == "lipbench ablate --shard 1/" + std::to_string(n));
    fs::remove_all(place);
  }
}

}  // namespace

TEST_CASE("ablate refs --shard: 1, 2, 3 and 5 shards (3 jobs) merged are the unsharded Table 1", "[pipeline][ablate][shard][render]") {
  check_against_oracle("refs", {1, 2, 3, 5});
}

TEST_CASE("ablate stages --shard: 1, 2 and 3 shards (2 jobs) merged are the unsharded Table 2", "[pipeline][ablate][shard][render]") {
  check_against_oracle("stages", {1, 2, 3});
}

TEST_CASE("ablate --shard: the jobs of each kind, and the refusals of the merge and of a shard", "[pipeline][ablate][shard][render]") {
  Setup& s = setup();
  // The jobs, by hand: refs one per count in the order given, stages the initial style and the two-stage run.
  const std::vector<pipeline::AblationJob> refs = pipeline::ablation_jobs("refs", "1,4,10,20");
  REQUIRE(refs.size() == 4);
  CHECK(refs[2].id == "refs_10");
  CHECK(refs[2].rows == std::vector<std::string>{"refs_10"});
  const std::vector<pipeline::AblationJob> stages = pipeline::ablation_jobs("stages", "");
  REQUIRE(stages.size() == 2);
  CHECK(stages[1].id == "stages");
  CHECK(stages[1].rows == std::vector<std::string>{"stage_style", "stage_basis"});
  CHECK(test::catch_error([] { pipeline::ablation_jobs("refs", "1,4,1"); }).what.find("given twice") != std::string::npos);

  const std::string out = s.dir / "refusals";
  run_shards("refs", out, 3, {1, 2, 3});
  const Shards all = shard_files(out, 3, {1, 2, 3});
  auto refused = [](const Shards& g) { return test::catch_error([&] { pipeline::merge_ablation_files(g); }); };

  Shards twice = all;
  twice.push_back({s.dir / "copy.json", all[0].second});
  test::Caught c = refused(twice);
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains(s.dir / "copy.json") && Catch::Contains("shard.index") && Catch::Contains("overlap"));

  c = refused({all[0], all[2]});
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains(out + "/ablation.shard-0002-of-0003.json") && Catch::Contains("missing"));

  // A shard of another seed (another reference draw): named with the first field that differs.
  const std::string seeded = s.dir / "refusals_seed";
  run_shards("refs", seeded, 3, {2}, "7");
  const std::string f2 = seeded + "/" + pipeline::ablation_shard_name({2, 3});
  c = refused({all[0], {f2, test::read_json(f2)}, all[2]});
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains(f2) && Catch::Contains("provenance.") && Catch::Contains("differs"));

  const std::string two = s.dir / "refusals_two";
  run_shards("refs", two, 2, {2});
  const std::string t2 = two + "/" + pipeline::ablation_shard_name({2, 2});
  c = refused({all[0], {t2, test::read_json(t2)}});
  CHECK_THAT(c.what, Catch::Contains(t2) && Catch::Contains("shard.count"));

  Shards moved = all;
  moved[0].second["results"]["refs_3"] = moved[1].second["results"].begin().value();
  CHECK_THAT(refused(moved).what, Catch::Contains("results.refs_3"));
  Shards lost = all;
  lost[1].second["results"].erase(lost[1].second["results"].begin());
  CHECK_THAT(refused(lost).what, Catch::Contains(all[1].first) && Catch::Contains("missing"));
  Shards table = all;
  table[0] = {out + "/results/refs_1.json", test::read_json(out + "/results/refs_1.json")};
  CHECK_THAT(refused(table).what, Catch::Contains(out + "/results/refs_1.json") && Catch::Contains("format"));
  CHECK_NOTHROW(pipeline::merge_ablation_files(all));

  // A shard into a folder holding a complete sweep, or the shards of another split: refused, nothing written.
  const std::string whole = s.dir / "complete";
  pipeline::run_ablate(request("stages", whole));
  const std::set<std::string> before = tree(whole);
  pipeline::AblateRequest r = request("stages", whole);
  r.shard = pipeline::Shard{1, 2};
  c = test::catch_error([&] { pipeline::run_ablate(r); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains(whole + "/figure2.png") && Catch::Contains("complete sweep"));
  CHECK(tree(whole) == before);
  pipeline::AblateRequest o = request("refs", out);
  o.shard = pipeline::Shard{1, 2};
  c = test::catch_error([&] { pipeline::run_ablate(o); });
  CHECK_THAT(c.what, Catch::Contains(out + "/ablation.shard-0001-of-0003.json") && Catch::Contains("another split"));
}

}  // namespace LIPBENCH_UNITY_ID
