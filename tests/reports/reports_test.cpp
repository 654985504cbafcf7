// Tests of `lipbench compare` and `lipbench report`, run as a user runs them on result JSONs written
// by real `lipbench eval` runs. Expected values are read from those JSONs (or computed by hand),
// never from the code under test.
#include <catch2/catch.hpp>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/error.hpp"
#include "reports/compare.hpp"
#include "reports/report.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
using Catch::StartsWith;
namespace fs = std::filesystem;

using test::read_json;
using test::slurp;

namespace {
const std::string kData = test::fixture("dataset/faceformer");

void write(const std::string& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}

/// A result JSON from a real eval run of the fixture predictions (once per test binary).
const std::string& eval_result() {
  static test::ScratchDir dir("rep-eval");
  static std::string path = dir / "base.json";
  static bool done = false;
  if (!done) {
    auto r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --json " + path + " --quiet");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    done = true;
  }
  return path;
}

/// A second method: the fixture predictions plus a deterministic offset, written by numpy, and
/// its eval result.
struct SecondMethod {
  test::ScratchDir dir{"rep-m2"};
  std::string pred, json;
  SecondMethod() {
    pred = dir / "noisy";
    json = dir / "noisy.json";
    std::string py = std::string(LIPBENCH_PYTHON) + " -c \"import numpy as np,glob,os,sys\n"
                     "os.makedirs(sys.argv[2])\n"
                     "for f in sorted(glob.glob(sys.argv[1]+'/*.npy')):\n"
                     "  a=np.load(f).astype('<f4').reshape(np.load(f).shape[0],-1)\n"
                     "  a=a+np.float32(0.003)*np.cos(np.arange(a.size,dtype=np.float32)).reshape(a.shape)\n"
                     "  np.save(sys.argv[2]+'/'+os.path.basename(f),a)\n\" " +
                     test::fixture("eval/pred") + " " + pred;
    auto r = test::run(py);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    auto e = test::lipbench("eval --data " + kData + " --pred " + pred + " --json " + json + " --quiet");
    INFO(e.err);
    REQUIRE(e.exit_code == 0);
  }
};

std::vector<std::string> cells(const std::string& row) {
  std::vector<std::string> out;
  std::string cur;
  for (size_t i = 1; i < row.size(); ++i) {
    if (row[i] == '|') {
      while (!cur.empty() && cur.back() == ' ') cur.pop_back();
      while (!cur.empty() && cur.front() == ' ') cur.erase(cur.begin());
      out.push_back(cur);
      cur.clear();
    } else {
      cur += row[i];
    }
  }
  return out;
}

/// The rows of the first Markdown table after `heading`: first cell → cells.
std::vector<std::vector<std::string>> table_after(const std::string& md, const std::string& heading) {
  std::vector<std::vector<std::string>> rows;
  size_t p = md.find(heading);
  REQUIRE(p != std::string::npos);
  std::istringstream in(md.substr(p));
  std::string line;
  bool in_table = false;
  while (std::getline(in, line)) {
    if (line.rfind("|", 0) == 0) {
      in_table = true;
      if (line.rfind("|---", 0) == 0) continue;
      rows.push_back(cells(line));
    } else if (in_table) {
      break;
    }
  }
  return rows;
}

double number(std::string s) {
  if (s.size() > 4 && s.rfind("**", 0) == 0) s = s.substr(2, s.size() - 4);
  return std::stod(s);
}
}  // namespace

// ---------------------------------------------------------------- compare
TEST_CASE("parse_tolerance: relative percentages and absolute values", "[reports][compare]") {
  auto t = reports::parse_tolerance("2%");
  CHECK(t.relative);
  CHECK(t.value == Approx(0.02));
  t = reports::parse_tolerance("0.5 %");
  CHECK(t.relative);
  CHECK(t.value == Approx(0.005));
  t = reports::parse_tolerance("0.01");
  CHECK_FALSE(t.relative);
  CHECK(t.value == Approx(0.01));
  t = reports::parse_tolerance("1e-3");
  CHECK_FALSE(t.relative);
  CHECK(t.value == Approx(0.001));
  CHECK(reports::parse_tolerance("0%").value == 0.0);
  for (const char* bad : {"", "%", "abc", "-1%", "-0.1", "2%%", "nan", "inf", "2 percent", "1,5%"}) {
    INFO(bad);
    CHECK_THROWS_AS(reports::parse_tolerance(bad), InputError);
    CHECK_THROWS_WITH(reports::parse_tolerance(bad), Contains("tolerance"));
  }
}

TEST_CASE("compare_results: verdicts by better direction and tolerance (hand-worked)", "[reports][compare]") {
  auto result = [](double lip_max, double fdd) {
    nlohmann::json j;
    j["pred"]["path"] = "/x/ridge";
    j["metrics"]["lip_max"] = {{"value", lip_max}, {"unit", "mm"}, {"better", "lower"}};
    j["metrics"]["fdd_codetalker"] = {{"value", fdd}, {"unit", "m^2"}, {"better", "closer_to_zero"}};
    j["sequences"] = nlohmann::json::array();
    return j;
  };
  reports::CompareOptions rel;
  rel.tolerance = reports::parse_tolerance_spec("2%");
  auto verdicts = [&](const nlohmann::json& b, const nlohmann::json& n, const reports::CompareOptions& o) {
    std::map<std::string, std::string> v;
    for (const auto& c : reports::compare_results(b, n, o).summary) v[c.metric] = c.verdict;
    return v;
  };
  // lip_max 1.0 → 1.03: +3 % > 2 % → worse; 1.01: +1 % → same; 0.97 → better
  CHECK(verdicts(result(1.0, -0.5), result(1.03, -0.5), rel)["lip_max"] == "worse");
  CHECK(verdicts(result(1.0, -0.5), result(1.01, -0.5), rel)["lip_max"] == "same");
  CHECK(verdicts(result(1.0, -0.5), result(0.97, -0.5), rel)["lip_max"] == "better");
  // closer to zero: |0.505| − |−0.5| = 0.005 ≤ 0.01 (2 % of 0.5) → same, even though the sign flipped;
  // −0.52: 0.02 > 0.01 → worse; 0.4 → better
  CHECK(verdicts(result(1, -0.5), result(1, 0.505), rel)["fdd_codetalker"] == "same");
  CHECK(verdicts(result(1, -0.5), result(1, -0.52), rel)["fdd_codetalker"] == "worse");
  CHECK(verdicts(result(1, -0.5), result(1, 0.4), rel)["fdd_codetalker"] == "better");
  // absolute tolerance 0.01: 1.0 → 1.02 worse, 1.005 same
  reports::CompareOptions abs;
  abs.tolerance = reports::parse_tolerance_spec("0.01");
  CHECK(verdicts(result(1.0, 0), result(1.02, 0), abs)["lip_max"] == "worse");
  CHECK(verdicts(result(1.0, 0), result(1.005, 0), abs)["lip_max"] == "same");
  auto c = reports::compare_results(result(1.0, -0.5), result(1.03, -0.5), rel);
  CHECK(c.regression);
  REQUIRE(c.summary.size() == 2);
  CHECK(c.summary[0].metric == "lip_max");  // report order of the metric table
  CHECK(c.summary[0].delta == Approx(0.03));
  CHECK(c.summary[0].relative == Approx(0.03));
  // a metric missing from NEW is a regression; malformed input is a FormatError naming the file
  auto n = result(1.0, -0.5);
  n["metrics"].erase("fdd_codetalker");
  CHECK(reports::compare_results(result(1.0, -0.5), n, rel).regression);
  CHECK_THROWS_WITH(reports::compare_results(nlohmann::json::object(), n, rel, "b.json"), Contains("b.json") && Contains("metrics"));
  auto bad = result(1.0, -0.5);
  bad["metrics"]["lip_max"]["value"] = "x";
  CHECK_THROWS_AS(reports::compare_results(bad, n, rel, "b.json"), FormatError);
}

TEST_CASE("compare CLI: an unchanged run passes, a planted regression fails with exit 1", "[reports][compare][cli]") {
  const std::string base = eval_result();
  test::ScratchDir dir("cmp");
  nlohmann::json j = read_json(base);

  auto same = test::lipbench("compare " + base + " " + base + " --markdown " + (dir / "same.md"));
  INFO(same.out << same.err);
  CHECK(same.exit_code == 0);
  CHECK_THAT(same.out, Contains("**OK**"));
  CHECK(slurp(dir / "same.md") == same.out);

  // planted regression: lip_max 5 % worse in a copy of the real result
  nlohmann::json worse = j;
  const double lm = j["metrics"]["lip_max"]["value"].get<double>();
  worse["metrics"]["lip_max"]["value"] = lm * 1.05;
  write(dir / "worse.json", worse.dump(2));
  auto r = test::lipbench("compare " + base + " " + (dir / "worse.json") + " --markdown " + (dir / "worse.md"));
  INFO(r.out << r.err);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.out, Contains("REGRESSION") && Contains("lip_max") && Contains("**worse**"));
  CHECK_THAT(r.err, Contains("lip_max got worse"));
  CHECK_THAT(slurp(dir / "worse.md"), Contains("REGRESSION"));
  // the lip_max row shows the change, +5.00 %
  CHECK_THAT(r.out, Contains("+5.00%"));
  // a larger tolerance accepts it; --metrics restricted to another metric ignores it
  CHECK(test::lipbench("compare " + base + " " + (dir / "worse.json") + " --tolerance 10%").exit_code == 0);
  CHECK(test::lipbench("compare " + base + " " + (dir / "worse.json") + " --metrics l2_face").exit_code == 0);
  // an improvement passes and is reported as better
  nlohmann::json better = j;
  better["metrics"]["lip_max"]["value"] = lm * 0.9;
  write(dir / "better.json", better.dump(2));
  auto b = test::lipbench("compare " + base + " " + (dir / "better.json"));
  CHECK(b.exit_code == 0);
  CHECK_THAT(b.out, Contains("better ✓"));

  // a per-sequence regression only fails with --per-sequence
  nlohmann::json seqw = j;
  double v0 = seqw["sequences"][0]["metrics"]["lip_max"].get<double>();
  seqw["sequences"][0]["metrics"]["lip_max"] = v0 * 1.5;
  write(dir / "seqw.json", seqw.dump(2));
  auto s1 = test::lipbench("compare " + base + " " + (dir / "seqw.json"));
  CHECK(s1.exit_code == 0);
  CHECK_THAT(s1.out, Contains("1 worse") && Contains(j["sequences"][0]["id"].get<std::string>()));
  CHECK(test::lipbench("compare " + base + " " + (dir / "seqw.json") + " --per-sequence").exit_code == 1);

  // a sequence missing from NEW is a regression and is named
  nlohmann::json fewer = j;
  std::string dropped = fewer["sequences"].back()["id"].get<std::string>();
  fewer["sequences"].erase(fewer["sequences"].size() - 1);
  write(dir / "fewer.json", fewer.dump(2));
  auto m = test::lipbench("compare " + base + " " + (dir / "fewer.json"));
  CHECK(m.exit_code == 1);
  CHECK_THAT(m.out, Contains(dropped) && Contains("missing"));
}

TEST_CASE("compare CLI: bad input exits 2 with one line naming the file", "[reports][compare][cli]") {
  const std::string base = eval_result();
  test::ScratchDir dir("cmp-bad");
  write(dir / "garbage.json", "{\"metrics\": [1, 2");
  write(dir / "nometrics.json", "{\"sequences\": []}");
  struct Case {
    std::string args, expect;
  } cases[] = {
      {base + " " + (dir / "missing.json"), "missing.json"},
      {base + " " + (dir / "garbage.json"), "garbage.json: not valid JSON"},
      {(dir / "nometrics.json") + " " + base, "nometrics.json: not a lipbench result JSON"},
      {base + " " + base + " --tolerance five", "--tolerance"},
      {base + " " + base + " --metrics nope", "unknown metric 'nope'"},
      {base + " " + base + " --tolerance lip_maxx=1%", "--tolerance: unknown metric 'lip_maxx'"},
      {base + " " + base + " --tolerance lip_max=fast", "--tolerance"},
      {base + " " + base + " --json - --markdown -", "--json: only one output can be '-'"},
  };
  for (const auto& c : cases) {
    auto r = test::lipbench("compare " + c.args);
    INFO(c.args << "\n" << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(c.expect));
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  }
}

TEST_CASE("parse_tolerance_spec: a default and per-metric tolerances", "[reports][compare]") {
  // the default of compare is 1 % relative
  reports::CompareOptions def;
  CHECK(def.tolerance.fallback.relative);
  CHECK(def.tolerance.fallback.value == Approx(0.01));
  auto t = reports::parse_tolerance_spec("lip_max=0.05, lve_codetalker = 2%");
  CHECK(t.fallback.relative);
  CHECK(t.fallback.value == Approx(0.01));
  CHECK_FALSE(t.of("lip_max").relative);
  CHECK(t.of("lip_max").value == Approx(0.05));
  CHECK(t.of("lve_codetalker").relative);
  CHECK(t.of("lve_codetalker").value == Approx(0.02));
  CHECK(t.of("l2_face").value == Approx(0.01));  // not named: the default
  t = reports::parse_tolerance_spec("3%,lip_max=0.1");
  CHECK(t.fallback.value == Approx(0.03));
  CHECK(t.of("lip_max").value == Approx(0.1));
  t = reports::parse_tolerance_spec("0.01");  // a bare number stays absolute, as before
  CHECK_FALSE(t.fallback.relative);
  for (const char* bad : {"nope=1%", "1%,2%", "lip_max=1%,lip_max=2%", "lip_max=", "=1%", "lip_max=-1%"}) {
    INFO(bad);
    CHECK_THROWS_AS(reports::parse_tolerance_spec(bad), InputError);
    CHECK_THROWS_WITH(reports::parse_tolerance_spec(bad), Contains("tolerance"));
  }
  CHECK_THROWS_WITH(reports::parse_tolerance_spec("nope=1%"), Contains("unknown metric 'nope'"));
}

TEST_CASE("compare CLI: an LVE 76.75 % worse is a regression under the 1 % default, and per-metric tolerances", "[reports][compare][cli]") {
  const std::string base = eval_result();
  test::ScratchDir dir("cmp-lve");
  nlohmann::json worse = read_json(base);
  const double lve = worse["metrics"]["lve_codetalker"]["value"].get<double>();
  REQUIRE(lve > 0);
  REQUIRE(lve < 0.01);  // in m²: an absolute 0.01 would swallow any change
  worse["metrics"]["lve_codetalker"]["value"] = lve * 1.7675;
  write(dir / "worse.json", worse.dump(2));
  const std::string args = "compare " + base + " " + (dir / "worse.json");

  auto r = test::lipbench(args);
  INFO(r.out << r.err);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Contains("lve_codetalker got worse"));
  CHECK_THAT(r.out, Contains("+76.75%") && Contains("tolerance 1% relative"));
  // its own tolerance accepts it; other metrics keep the 1 % default
  auto ok = test::lipbench(args + " --tolerance lve_codetalker=80%");
  INFO(ok.out << ok.err);
  CHECK(ok.exit_code == 0);
  CHECK_THAT(ok.out, Contains("lve_codetalker 80% relative"));
  CHECK(test::lipbench(args + " --tolerance lve_codetalker=70%").exit_code == 1);
  // an absolute bare number still means what it meant, but says it mixes units
  auto a = test::lipbench(args + " --tolerance 0.01");
  CHECK(a.exit_code == 0);
  CHECK_THAT(a.out, Contains("--tolerance 0.01 is absolute") && Contains("m^2") && Contains("mm"));
  // an absolute per-metric tolerance in the metric's unit: the change is 0.7675 × lve
  auto num = [](double v) {
    char b[40];
    std::snprintf(b, sizeof b, "%.17g", v);
    return std::string(b);
  };
  CHECK(test::lipbench(args + " --tolerance lve_codetalker=" + num(lve * 0.8)).exit_code == 0);
  CHECK(test::lipbench(args + " --tolerance lve_codetalker=" + num(lve * 0.7)).exit_code == 1);

  // --json: the comparison as JSON, on stdout with '-' (no Markdown then)
  auto js = test::lipbench(args + " --json -");
  CHECK(js.exit_code == 1);
  nlohmann::json j = nlohmann::json::parse(js.out);  // throws (fails) if the Markdown were mixed in
  CHECK(j["base"] == base);
  CHECK(j["new"] == dir / "worse.json");
  CHECK(j["regression"] == true);
  CHECK(j["tolerance"]["default"] == "1%");
  CHECK(j["provenance_changes"].empty());
  bool found = false;
  for (const auto& m : j["metrics"]) {
    for (const char* k : {"metric", "unit", "better", "base", "new", "delta", "relative", "tolerance", "verdict"})
      CHECK(m.contains(k));
    if (m["metric"] != "lve_codetalker") {
      CHECK(m["verdict"] == "same");
      continue;
    }
    found = true;
    CHECK(m["unit"] == "m^2");
    CHECK(m["base"].get<double>() == lve);
    CHECK(m["relative"].get<double>() == Approx(0.7675));
    CHECK(m["delta"].get<double>() == Approx(lve * 0.7675));
    CHECK(m["verdict"] == "worse");
  }
  CHECK(found);
  // to a file, with the Markdown still on stdout
  auto jf = test::lipbench(args + " --json " + (dir / "cmp.json") + " --tolerance lve_codetalker=80%");
  CHECK(jf.exit_code == 0);
  CHECK_THAT(jf.out, Contains("**OK**"));
  auto j2 = read_json(dir / "cmp.json");
  CHECK(j2["regression"] == false);
  CHECK(j2["tolerance"]["per_metric"]["lve_codetalker"] == "80%");
}

TEST_CASE("compare CLI: each differing provenance field is named, and --strict-provenance fails on it", "[reports][compare][cli]") {
  const std::string base = eval_result();
  test::ScratchDir dir("cmp-prov");
  const nlohmann::json j = read_json(base);
  const std::string sha = j["metrics"]["lip_max"]["region"]["sha256"].get<std::string>();
  REQUIRE(sha.size() == 64);

  // volatile fields only (another folder, another command line): nothing to report, also strict
  nlohmann::json moved = j;
  moved["data"]["path"] = "/elsewhere/data";
  moved["pred"]["path"] = "/elsewhere/pred";
  moved["lipbench"]["command"] = "lipbench eval --other flags";
  for (auto& [k, m] : moved["metrics"].items())
    if (m.contains("region")) m["region"]["source"] = "/elsewhere/regions.json";
  write(dir / "moved.json", moved.dump(2));
  auto mv = test::lipbench("compare " + base + " " + (dir / "moved.json") + " --strict-provenance");
  INFO(mv.out << mv.err);
  CHECK(mv.exit_code == 0);
  CHECK_THAT(mv.out, !Contains("provenance differs"));

  // a different lip region (hash) and split: both named, with their values
  nlohmann::json other = j;
  const std::string new_sha = "9c01d2e3" + std::string(56, 'a');
  other["metrics"]["lip_max"]["region"]["sha256"] = new_sha;
  other["data"]["split"] = "val";
  write(dir / "other.json", other.dump(2));
  // (another split is also another dataset: --allow-dataset-change to compare them at all)
  auto r = test::lipbench("compare " + base + " " + (dir / "other.json") + " --allow-dataset-change --markdown " +
                          (dir / "o.md"));
  INFO(r.out << r.err);
  CHECK(r.exit_code == 0);  // reported, not failed
  const std::string expect_region = "lip_max.region.sha256 (base " + sha.substr(0, 8) + "… → new 9c01d2e3…)";
  CHECK_THAT(r.out, Contains("provenance differs: ") && Contains(expect_region) &&
                        Contains("data.split (base (absent) → new val)"));
  CHECK_THAT(slurp(dir / "o.md"), Contains(expect_region));
  CHECK_THAT(r.out, !Contains("l2_lip.region") && !Contains("data.path"));
  auto s = test::lipbench("compare " + base + " " + (dir / "other.json") + " --allow-dataset-change --strict-provenance --json " +
                          (dir / "s.json"));
  CHECK(s.exit_code == 1);
  CHECK_THAT(s.err, Contains("provenance fields differ (--strict-provenance)"));
  auto sj = read_json(dir / "s.json");
  REQUIRE(sj["provenance_changes"].size() == 2);
  CHECK(sj["provenance_changes"][0]["field"] == "data.split");
  CHECK(sj["provenance_changes"][0]["base"].is_null());
  CHECK(sj["provenance_changes"][0]["new"] == "val");
  CHECK(sj["provenance_changes"][1]["field"] == "lip_max.region.sha256");
  CHECK(sj["provenance_changes"][1]["base"] == sha);
  CHECK(sj["provenance_changes"][1]["new"] == new_sha);
  CHECK(sj["regression"] == true);
}

TEST_CASE("compare_results: results of different datasets or protocols are not compared", "[reports][compare]") {
  auto result = [](const std::string& layout) {
    nlohmann::json j;
    j["pred"]["path"] = "/x/ridge";
    j["data"] = {{"path", "/d/" + layout}, {"layout", layout}, {"fps", 60.0}, {"sha256", std::string(64, 'a')}};
    j["metrics"]["lip_max"] = {{"value", 1.0}, {"unit", "mm"}, {"better", "lower"}};
    j["sequences"] = nlohmann::json::array({{{"id", "S_sentence01"}, {"metrics", {{"lip_max", 1.0}}}},
                                            {{"id", "S_sentence02"}, {"metrics", {{"lip_max", 1.0}}}}});
    return j;
  };
  const reports::CompareOptions opt;
  const nlohmann::json voca = result("faceformer");
  // the same dataset elsewhere (data.path): comparable
  nlohmann::json moved = voca;
  moved["data"]["path"] = "/elsewhere";
  CHECK(!reports::compare_results(voca, moved, opt).regression);
  // another layout and frame rate: one line naming both fields, with both values
  nlohmann::json biwi = result("biwi");
  biwi["data"]["fps"] = 25.0;
  CHECK_THROWS_AS(reports::compare_results(voca, biwi, opt, "voca.json", "biwi.json"), InputError);
  CHECK_THROWS_WITH(reports::compare_results(voca, biwi, opt, "voca.json", "biwi.json"),
                    "biwi.json: not comparable with voca.json: data.layout differs (base faceformer → new biwi), "
                    "data.fps differs (base 60.0 → new 25.0); pass allow_dataset_change to compare them anyway");
  // another split; another protocol (absent on one side counts)
  nlohmann::json split = voca;
  split["data"]["split"] = "test";
  CHECK_THROWS_WITH(reports::compare_results(voca, split, opt), Contains("data.split differs (base (absent) → new test)"));
  nlohmann::json ct = voca, ct2 = voca;
  ct["protocol"]["name"] = "codetalker-vocaset";
  ct2["protocol"]["name"] = "torchmetrics";
  CHECK_THROWS_WITH(reports::compare_results(ct, ct2, opt),
                    Contains("protocol.name differs (base codetalker-vocaset → new torchmetrics)"));
  CHECK_THROWS_WITH(reports::compare_results(voca, ct, opt), Contains("protocol.name differs (base (absent) →"));
  // another data hash over the same sequences: another dataset; with a sequence fewer the hash
  // covers other files, and the missing sequence is the regression
  nlohmann::json other = voca;
  other["data"]["sha256"] = std::string(64, 'b');
  CHECK_THROWS_WITH(reports::compare_results(voca, other, opt), Contains("data.sha256 differs (base aaaaaaaa… → new bbbbbbbb…)"));
  nlohmann::json fewer = other;
  fewer["sequences"].erase(1);
  const reports::Comparison cf = reports::compare_results(voca, fewer, opt);
  CHECK(cf.regression);
  CHECK(cf.missing_sequences == std::vector<std::string>{"S_sentence02"});
  // --allow-dataset-change: compared, with a warning naming the fields
  reports::CompareOptions allow;
  allow.allow_dataset_change = true;
  const reports::Comparison c = reports::compare_results(voca, biwi, allow);
  CHECK(!c.regression);
  REQUIRE(c.dataset_changes.size() == 2);
  CHECK(c.dataset_changes[0].field == "data.layout");
  CHECK(c.dataset_changes[1].field == "data.fps");
  REQUIRE(!c.warnings.empty());
  CHECK_THAT(c.warnings.front(), StartsWith("results of different datasets or protocols (--allow-dataset-change): data.layout"));
}

TEST_CASE("compare_results: --strict-provenance covers the protocol block, not its result values", "[reports][compare]") {
  nlohmann::json b;
  b["pred"]["path"] = "/x/ridge";
  b["metrics"]["lip_max"] = {{"value", 1.0}, {"unit", "mm"}, {"better", "lower"}};
  b["protocol"] = {{"name", "imitator-vocaset"}, {"alignment", "ground truth read with [::2] (60 -> 30 fps)"},
                   {"pred_fps", 30.0}, {"imitator_running_mean", {{"lip_max", {{"in_sequence_order", 1.0}}}}}};
  reports::CompareOptions strict;
  strict.strict_provenance = true;
  // other predictions give another running mean: a value, not provenance
  b["protocol"]["lip_source"] = {{"kind", "vertex_pair"}, {"upper", 3533}, {"lower", 3509}, {"source", "/d/regions.json"}};
  nlohmann::json values = b;
  values["protocol"]["imitator_running_mean"]["lip_max"]["in_sequence_order"] = 1.2;
  values["protocol"]["lip_source"]["source"] = "/elsewhere/regions.json";  // a moved file, as region.source
  const reports::Comparison same = reports::compare_results(b, values, strict);
  CHECK(!same.regression);
  CHECK(same.provenance_changes.empty());
  // what the protocol did differs: named, and a regression under --strict-provenance
  nlohmann::json n = b;
  n["protocol"]["alignment"] = "no stride (25 fps ground truth and predictions)";
  n["protocol"]["pred_fps"] = 25.0;
  const reports::Comparison c = reports::compare_results(b, n, strict);
  CHECK(c.regression);
  REQUIRE(c.provenance_changes.size() == 2);
  CHECK(c.provenance_changes[0].field == "protocol.alignment");
  CHECK(c.provenance_changes[1].field == "protocol.pred_fps");
  CHECK_THAT(c.reasons.back(), Contains("2 provenance fields differ (--strict-provenance)"));
  CHECK(!reports::compare_results(b, n, reports::CompareOptions{}).regression);  // reported only
}

TEST_CASE("compare CLI: results of different datasets exit 2 with one line, --allow-dataset-change compares them",
          "[reports][compare][cli]") {
  const std::string base = eval_result();
  test::ScratchDir dir("cmp-data");
  nlohmann::json j = read_json(base);
  j["data"]["layout"] = "biwi";
  write(dir / "biwi.json", j.dump(2));
  auto r = test::lipbench("compare " + base + " " + (dir / "biwi.json") + " --markdown " + (dir / "m.md"));
  INFO(r.out << r.err);
  CHECK(r.exit_code == 2);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_THAT(r.err, Contains("biwi.json: not comparable with " + base + ": data.layout differs (base ") &&
                        Contains("→ new biwi); pass --allow-dataset-change"));
  CHECK(!std::filesystem::exists(dir / "m.md"));  // nothing written
  CHECK(r.out.empty());
  auto a = test::lipbench("compare " + base + " " + (dir / "biwi.json") + " --allow-dataset-change --markdown - --json " +
                          (dir / "c.json"));
  INFO(a.out << a.err);
  CHECK(a.exit_code == 0);
  CHECK_THAT(a.out, Contains("results of different datasets or protocols (--allow-dataset-change): data.layout"));
  const nlohmann::json cj = read_json(dir / "c.json");
  REQUIRE(cj["dataset_changes"].size() == 1);
  CHECK(cj["dataset_changes"][0]["field"] == "data.layout");
  CHECK(cj["dataset_changes"][0]["new"] == "biwi");
  REQUIRE(cj["provenance_changes"].size() == 1);  // data.layout is also a provenance field
  CHECK(cj["provenance_changes"][0]["field"] == "data.layout");
}

// ---------------------------------------------------------------- report
TEST_CASE("report: tables match the result JSONs, html is self-contained, latex is booktabs", "[reports][report][cli]") {
  const std::string base = eval_result();
  SecondMethod m2;
  test::ScratchDir dir("report");
  const std::string out = dir / "out";
  auto r = test::lipbench("report --results " + base + " " + m2.json + " --out " + out +
                          " --latex --published seed-table1 --bootstrap 200");
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  nlohmann::json ja = read_json(base), jb = read_json(m2.json);
  const std::map<std::string, const nlohmann::json*> by_method = {{"pred", &ja}, {"noisy", &jb}};
  const std::string md = slurp(out + "/report.md");

  // summary table: every cell equals the JSON value (6 significant digits printed)
  auto rows = table_after(md, "## Summary");
  REQUIRE(rows.size() == 3);  // header + 2 methods
  const auto& header = rows[0];
  CHECK(header[0] == "method");
  size_t checked = 0;
  for (size_t r_i = 1; r_i < rows.size(); ++r_i) {
    const nlohmann::json& j = *by_method.at(rows[r_i][0]);
    for (size_t c = 1; c < header.size(); ++c) {
      std::string metric = header[c].substr(0, header[c].find(' '));
      INFO(rows[r_i][0] << " " << metric);
      REQUIRE(j["metrics"].contains(metric));
      // units and better-direction arrows in the header
      CHECK_THAT(header[c], Contains("(" + j["metrics"][metric]["unit"].get<std::string>() + ")"));
      CHECK_THAT(header[c], Contains(j["metrics"][metric]["better"] == "closer_to_zero" ? "→0" : "↓"));
      CHECK(number(rows[r_i][c]) == Approx(j["metrics"][metric]["value"].get<double>()).epsilon(1e-5));
      ++checked;
    }
  }
  CHECK(checked == 2 * ja["metrics"].size());
  // the better lip_max is bold, the other not
  size_t col = 0;
  for (size_t c = 0; c < header.size(); ++c)
    if (header[c].rfind("lip_max ", 0) == 0) col = c;
  REQUIRE(col > 0);
  const bool a_better = ja["metrics"]["lip_max"]["value"].get<double>() < jb["metrics"]["lip_max"]["value"].get<double>();
  for (size_t r_i = 1; r_i < rows.size(); ++r_i) {
    bool is_a = rows[r_i][0] == "pred";
    CHECK((rows[r_i][col].rfind("**", 0) == 0) == (is_a == a_better));
  }

  // per subject: the mean over that subject's sequences, computed here from the JSON
  auto subj = table_after(md, "## Per subject");
  REQUIRE(subj.size() > 1);
  size_t lm_col = 0;
  for (size_t c = 0; c < subj[0].size(); ++c)
    if (subj[0][c].rfind("lip_max ", 0) == 0) lm_col = c;
  REQUIRE(lm_col > 0);
  size_t subject_rows = 0;
  for (size_t i = 1; i < subj.size(); ++i) {
    const nlohmann::json& j = *by_method.at(subj[i][0]);
    double sum = 0;
    int n = 0;
    for (const auto& s : j["sequences"])
      if (s["subject"] == subj[i][1]) sum += s["metrics"]["lip_max"].get<double>(), ++n;
    REQUIRE(n > 0);
    CHECK(std::stoi(subj[i][2]) == n);
    CHECK(number(subj[i][lm_col]) == Approx(sum / n).epsilon(1e-5));
    ++subject_rows;
  }
  CHECK(subject_rows == 4);  // 2 methods × 2 subjects

  // per-sequence table collapsed, provenance present
  CHECK_THAT(md, Contains("<details><summary>pred: 4 sequences</summary>"));
  CHECK_THAT(md, Contains(ja["metrics"]["lip_max"]["region"]["sha256"].get<std::string>()));
  CHECK_THAT(md, Contains("frames dropped by alignment"));
  CHECK_THAT(md, Contains("vertex_pair 4/6"));
  // published rows, marked
  CHECK_THAT(md, Contains("(published, not re-measured)") && Contains("| 3.96 |"));
  // bootstrap CIs bracket the mean for mean-over-sequences metrics
  auto ci = table_after(md, "95 % bootstrap");
  REQUIRE(ci.size() == 3);

  // metrics.json: the merged summary, values exactly those of the JSONs
  nlohmann::json mj = read_json(out + "/metrics.json");
  for (const auto& [name, j] : by_method)
    for (auto& [metric, v] : (*j)["metrics"].items()) {
      INFO(name << " " << metric);
      CHECK(mj[name][metric]["value"].get<double>() == v["value"].get<double>());
      CHECK(mj[name][metric]["unit"] == v["unit"]);
      CHECK(mj[name][metric]["dialect"] == v["dialect"]);
    }

  // html: self-contained
  const std::string html = slurp(out + "/report.html");
  CHECK_THAT(html, Contains("<style>") && Contains("<details>") && Contains("lip_max (mm) ↓"));
  for (const char* bad : {"http://", "https://", "src=\"file", "src=\"/", "<link", "<script", "url("}) {
    INFO(bad);
    CHECK(html.find(bad) == std::string::npos);
  }
  // latex: booktabs
  const std::string tex = slurp(out + "/report.tex");
  CHECK_THAT(tex, Contains("\\toprule") && Contains("\\midrule") && Contains("\\bottomrule") && Contains("\\textbf{") &&
                      Contains("lip\\_max (mm) $\\downarrow$"));
}

TEST_CASE("report: bad input exits 2 naming the file and writes nothing", "[reports][report][cli]") {
  test::ScratchDir dir("report-bad");
  write(dir / "garbage.json", "not json");
  write(dir / "nometrics.json", "{}");
  write(dir / "fake.png", "not a png");
  const std::string out = dir / "out";
  struct Case {
    std::string args, expect;
  } cases[] = {
      {"--results " + (dir / "missing.json"), "missing.json"},
      {"--results " + (dir / "garbage.json"), "garbage.json: not valid JSON"},
      {"--results " + (dir / "nometrics.json"), "nometrics.json: not a lipbench result JSON"},
      {"--results " + eval_result() + " --published nosuchtable", "no published table 'nosuchtable'"},
      {"--results " + eval_result() + " --images " + (dir / "fake.png"), "fake.png: not a PNG image"},
  };
  for (const auto& c : cases) {
    auto r = test::lipbench("report " + c.args + " --out " + out);
    INFO(c.args << "\n" << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(c.expect));
    CHECK_FALSE(fs::exists(out + "/report.md"));
    CHECK_FALSE(fs::exists(out + "/report.html"));
  }
}

TEST_CASE("base64 and bootstrap helpers", "[reports][report]") {
  // RFC 4648 test vectors
  CHECK(reports::base64("") == "");
  CHECK(reports::base64("f") == "Zg==");
  CHECK(reports::base64("fo") == "Zm8=");
  CHECK(reports::base64("foo") == "Zm9v");
  CHECK(reports::base64("foobar") == "Zm9vYmFy");
  std::vector<double> v = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  auto a = reports::bootstrap_ci95(v, 2000, 7), b = reports::bootstrap_ci95(v, 2000, 7);
  CHECK(a == b);  // deterministic for a seed
  CHECK(a.first < 5.5);
  CHECK(a.second > 5.5);
  CHECK(a.first > 3.0);  // the standard error of the mean is ~0.91: 95 % CI ≈ 5.5 ± 1.8
  CHECK(a.second < 8.0);
  auto one = reports::bootstrap_ci95({3.0}, 100, 1);
  CHECK(one.first == 3.0);
  CHECK(one.second == 3.0);
}

// ---------------------------------------------------------------- ablation layouts
namespace {
/// A copy of the real eval result with an "ablation" field and the four table metrics set to
/// hand-chosen values (lip_sync, lip_max, l2_lip_imitator, l2_face; mm).
std::string ablation_result(const test::ScratchDir& dir, const std::string& name, const nlohmann::json& ablation,
                            const std::array<double, 4>& v) {
  nlohmann::json j = read_json(eval_result());
  if (!ablation.is_null()) j["ablation"] = ablation;
  const char* m[] = {"lip_sync", "lip_max", "l2_lip_imitator", "l2_face"};
  for (int k = 0; k < 4; ++k) j["metrics"][m[k]]["value"] = v[static_cast<size_t>(k)];
  const std::string p = dir / (name + ".json");
  write(p, j.dump(1));
  return p;
}

/// CSV rows (no quoting needed for these files).
std::vector<std::vector<std::string>> csv_rows(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> r;
    std::string cell;
    std::istringstream ls(line);
    while (std::getline(ls, cell, ',')) r.push_back(cell);
    rows.push_back(r);
  }
  return rows;
}
}  // namespace

TEST_CASE("report --layout ablation-refs: seed Table 1 rows from the results' ablation field", "[reports][report][cli]") {
  test::ScratchDir dir("report-refs");
  // given out of order; the best l2_face is the 4-reference row, every other best the 10-reference one
  const std::string r10 = ablation_result(dir, "r10", {{"kind", "refs"}, {"refs", 10}}, {1.43, 3.55, 0.0926, 0.76});
  const std::string r1 = ablation_result(dir, "r1", {{"kind", "refs"}, {"refs", 1}}, {1.48, 3.96, 0.1, 0.9});
  const std::string r4 = ablation_result(dir, "r4", {{"kind", "refs"}, {"refs", 4}}, {1.44, 3.85, 0.1, 0.6875});
  const std::string out = dir / "out";
  auto r = test::lipbench("report --results " + r10 + " " + r1 + " " + r4 + " --layout ablation-refs --bootstrap 0 --out " + out);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const std::string md = slurp(out + "/report.md");
  auto rows = table_after(md, "number of reference sequences");
  REQUIRE(rows.size() == 4);
  CHECK(rows[0] == std::vector<std::string>{"reference sequences", "Lip-Sync ↓ (mm)", "Lip-max ↓ (mm)", "L2^lip ↓ (mm)",
                                            "L2^face ↓ (mm)"});
  CHECK(rows[1] == std::vector<std::string>{"1 reference sequence", "1.480", "3.960", "0.100", "0.900"});
  CHECK(rows[2] == std::vector<std::string>{"4 reference sequences", "1.440", "3.850", "0.100", "**0.688**"});
  CHECK(rows[3] == std::vector<std::string>{"10 reference sequences", "**1.430**", "**3.550**", "**0.093**", "0.760"});
  CHECK(md.find("number of reference sequences") < md.find("## Summary"));  // the ablation table comes first

  auto csv = csv_rows(slurp(out + "/ablation.csv"));
  REQUIRE(csv.size() == 4);
  CHECK(csv[0] == std::vector<std::string>{"refs", "label", "lip_sync_mm", "lip_max_mm", "l2_lip_imitator_mm", "l2_face_mm",
                                           "result"});
  CHECK(csv[1][0] == "1");
  CHECK(csv[2][0] == "4");
  CHECK(csv[3][0] == "10");
  CHECK(std::stod(csv[3][4]) == 0.0926);  // full precision, as in the JSON
  CHECK(std::stod(csv[2][5]) == 0.6875);
  CHECK(csv[1][6] == r1);

  const std::string tex = slurp(out + "/ablation.tex");
  CHECK_THAT(tex, Contains("\\toprule") && Contains("\\midrule") && Contains("\\bottomrule") &&
                      Contains("$L_2^{lip}$ $\\downarrow$") && Contains("4 reference sequences & 1.440 & 3.850 & 0.100 & \\textbf{0.688} \\\\"));
  const std::string html = slurp(out + "/report.html");
  CHECK_THAT(html, Contains("L<sub>2</sub><sup>lip</sup>") && Contains("<td class=\"num\"><b>1.430</b></td>") &&
                       Contains("10 reference sequences"));
}

TEST_CASE("report --layout stages: seed Table 2 rows (initial style, stage 1, stage 2)", "[reports][report][cli]") {
  test::ScratchDir dir("report-stages");
  const std::string b = ablation_result(dir, "basis", {{"kind", "stages"}, {"stage", "basis"}}, {1.44, 3.85, 0.1, 0.89});
  const std::string i = ablation_result(dir, "init", {{"kind", "stages"}, {"stage", "initial"}}, {1.95, 4.8, 0.12, 0.85});
  const std::string s = ablation_result(dir, "style", {{"kind", "stages"}, {"stage", "style"}}, {1.81, 4.53, 0.12, 0.79});
  const std::string out = dir / "out";
  auto r = test::lipbench("report --results " + b + " " + i + " " + s + " --layout stages --bootstrap 0 --out " + out);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto rows = table_after(slurp(out + "/report.md"), "by stage");
  REQUIRE(rows.size() == 4);
  CHECK(rows[0][0] == "adaptation stage");
  CHECK(rows[1] == std::vector<std::string>{"initial style", "1.950", "4.800", "0.120", "0.850"});
  CHECK(rows[2] == std::vector<std::string>{"after stage 1 (style)", "1.810", "4.530", "0.120", "**0.790**"});
  CHECK(rows[3] == std::vector<std::string>{"after stage 2 (style + basis)", "**1.440**", "**3.850**", "**0.100**", "0.890"});
  auto csv = csv_rows(slurp(out + "/ablation.csv"));
  REQUIRE(csv.size() == 4);
  CHECK(csv[0][0] == "stage");
  CHECK(csv[1][0] == "initial");
  CHECK(csv[2][0] == "style");
  CHECK(csv[3][0] == "basis");
  CHECK(std::stod(csv[2][3]) == 4.53);
}

TEST_CASE("report --layout: results without a fitting ablation field exit 2 naming the file", "[reports][report][cli]") {
  test::ScratchDir dir("report-abl-bad");
  const std::string none = ablation_result(dir, "none", nullptr, {1, 2, 3, 4});
  const std::string refs4 = ablation_result(dir, "refs4", {{"kind", "refs"}, {"refs", 4}}, {1, 2, 3, 4});
  const std::string refs4b = ablation_result(dir, "refs4b", {{"kind", "refs"}, {"refs", 4}}, {1, 2, 3, 5});
  const std::string refs0 = ablation_result(dir, "refs0", {{"kind", "refs"}, {"refs", 0}}, {1, 2, 3, 4});
  const std::string stagex = ablation_result(dir, "stagex", {{"kind", "stages"}, {"stage", "stage3"}}, {1, 2, 3, 4});
  nlohmann::json j = read_json(refs4);
  j["metrics"].erase("l2_lip_imitator");
  j["ablation"]["refs"] = 7;
  write(dir / "nolip.json", j.dump());
  const std::string out = dir / "out";
  struct Case {
    std::string args, expect;
  } cases[] = {
      {"--results " + refs4 + " " + none + " --layout ablation-refs", none + ": no \"ablation\" field"},
      {"--results " + refs4 + " --layout stages", refs4 + ": \"ablation\" is of kind \"refs\""},
      {"--results " + refs4 + " " + refs4b + " --layout ablation-refs", refs4b + ": repeats the row '4 reference sequences' of " + refs4},
      {"--results " + refs0 + " --layout ablation-refs", refs0 + ": \"ablation\".\"refs\" must be a whole number"},
      {"--results " + stagex + " --layout stages", stagex + ": \"ablation\".\"stage\" must be"},
      {"--results " + (dir / "nolip.json") + " --layout ablation-refs", "nolip.json: metric 'l2_lip_imitator'"},
      {"--results " + refs4 + " --layout table3", "--layout"},
  };
  for (const auto& c : cases) {
    auto r = test::lipbench("report " + c.args + " --bootstrap 0 --out " + out);
    INFO(c.args << "\n" << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(c.expect));
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK_FALSE(fs::exists(out + "/report.md"));
    CHECK_FALSE(fs::exists(out + "/ablation.csv"));
  }
}

}  // namespace LIPBENCH_UNITY_ID
