// pipeline/printed_scale: the paper's printed scale of every protocol preset against
// docs/METRICS.md ("The paper's printed scale"), and the as_printed numbers of hand-made results
// (value × factor worked out by hand here).
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/printed_scale.hpp"
#include "test_files.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using nlohmann::json;

namespace {

using lipbench::test::read_text;
using lipbench::test::table_cells;

std::string unquote(const std::string& s) {
  return s.size() >= 2 && s.front() == '`' && s.back() == '`' ? s.substr(1, s.size() - 2) : s;
}

/// The rows of the table under "## The paper's printed scale", keyed by (preset, metric).
std::map<std::pair<std::string, std::string>, std::vector<std::string>> doc_rows() {
  const std::string md = read_text(std::string(LIPBENCH_SOURCE_DIR) + "/docs/METRICS.md");
  const auto start = md.find("\n## The paper's printed scale\n");
  REQUIRE(start != std::string::npos);
  const auto end = md.find("\n## ", start + 5);
  std::istringstream in(md.substr(start, end - start));
  std::map<std::pair<std::string, std::string>, std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("| `", 0) != 0) continue;
    const auto c = table_cells(line);
    REQUIRE(c.size() == 8);
    rows[{unquote(c[0]), unquote(c[1])}] = c;
  }
  return rows;
}

bool close(double a, double b) { return std::abs(a - b) <= 1e-12 * std::max(std::abs(a), std::abs(b)); }

/// A result as eval writes it with `protocol`, holding `values` (metric → value).
json result_with(const std::string& protocol, const std::map<std::string, double>& values) {
  json j;
  j["protocol"] = {{"name", protocol}};
  for (const auto& [m, v] : values) j["metrics"][m] = {{"value", v}, {"unit", "m^2"}};
  return j;
}

}  // namespace

TEST_CASE("docs/METRICS.md's printed-scale table agrees with pipeline/printed_scale.cpp", "[pipeline][printed_scale]") {
  const auto rows = doc_rows();
  REQUIRE(rows.size() == pipeline::printed_scales().size());
  for (const pipeline::PrintedScale& s : pipeline::printed_scales()) {
    INFO(s.protocol << " " << s.metric);
    auto it = rows.find({s.protocol, s.metric});
    REQUIRE(it != rows.end());
    const std::vector<std::string>& c = it->second;
    // | preset | metric | lipbench unit | factor | printed label | printed by | label verified | script |
    CHECK(std::stod(c[3]) == s.factor);
    CHECK(unquote(c[4]) == s.label);
    CHECK(c[6].rfind(s.label_verified ? "yes" : "no", 0) == 0);
    // The script named is the row's source (or "as above" for the rows below the first of a preset).
    if (c[7] != "as above") CHECK(c[7].find(s.source.at("commit").get<std::string>()) != std::string::npos);
  }
}

TEST_CASE("every preset's metrics have exactly one printed scale, from one of the preset's scripts", "[pipeline][printed_scale]") {
  for (const pipeline::ProtocolPreset& p : pipeline::protocol_presets()) {
    INFO(p.name);
    const auto rows = pipeline::printed_scales_of(p.name);
    REQUIRE(rows.size() == p.metrics.size());
    std::set<std::string> metrics(p.metrics.begin(), p.metrics.end());
    for (const pipeline::PrintedScale* s : rows) {
      INFO(s->metric);
      CHECK(metrics.erase(s->metric) == 1);
      bool listed = false;
      for (const auto& src : p.sources) listed = listed || src == s->source;
      CHECK(listed);
      CHECK(s->factor > 0);
      CHECK(!s->label.empty());
      CHECK(s->running_mean == p.imitator_running_mean);
    }
  }
  CHECK(pipeline::printed_scales_of("nope").empty());
}

TEST_CASE("as_printed: the value times the paper's factor, with its label", "[pipeline][printed_scale]") {
  SECTION("codetalker-biwi: LVE x10^-4, FDD x10^-5") {
    json j = result_with("codetalker-biwi", {{"lve_codetalker", 4.7914e-4}, {"fdd_codetalker", -4.117e-5}});
    pipeline::add_as_printed(j);
    const json& lve = j.at("metrics").at("lve_codetalker").at("as_printed");
    CHECK(close(lve.at("value").get<double>(), 4.7914));  // 4.7914e-4 × 1e4
    CHECK(lve.at("factor") == 1e4);
    CHECK(lve.at("label") == "LVE x10^-4");
    CHECK(lve.at("paper") == "CodeTalker (Xing et al., CVPR 2023)");
    CHECK(lve.at("table") == "Table 1, BIWI-Test-A");
    CHECK(lve.at("label_verified") == false);
    CHECK(lve.at("source").at("path") == "main/cal_metric.py");
    CHECK(lve.at("of") == "metrics.lve_codetalker.value");
    CHECK(close(j.at("metrics").at("fdd_codetalker").at("as_printed").at("value").get<double>(), -4.117));  // × 1e5
    // lipbench's own keys are unchanged
    CHECK(j.at("metrics").at("lve_codetalker").at("value") == 4.7914e-4);
    CHECK(j.at("metrics").at("lve_codetalker").at("unit") == "m^2");
    const auto v = pipeline::as_printed_values(j, "r.json");
    REQUIRE(v.size() == 2);
    CHECK(pipeline::printed_label(*v[0].scale) == "LVE x10^-4 (as printed by CodeTalker, Table 1, BIWI-Test-A; label not verified)");
    const std::string text = pipeline::as_printed_text(v, "codetalker-biwi");
    CHECK(text.find("lve_codetalker") != std::string::npos);
    CHECK(text.find("4.7914 ") != std::string::npos);
    CHECK(text.find("-4.117 ") != std::string::npos);
  }
  SECTION("codetalker-vocaset: LVE x10^-5, FDD x10^-7") {
    json j = result_with("codetalker-vocaset", {{"lve_codetalker", 3.9445e-5}, {"fdd_codetalker", 2.5e-7}});
    pipeline::add_as_printed(j);
    CHECK(close(j["metrics"]["lve_codetalker"]["as_printed"]["value"].get<double>(), 3.9445));
    CHECK(close(j["metrics"]["fdd_codetalker"]["as_printed"]["value"].get<double>(), 2.5));
    CHECK(j["metrics"]["fdd_codetalker"]["as_printed"]["label"] == "FDD x10^-7");
  }
  SECTION("imitator-vocaset: the script's mean of running means, in mm") {
    // per-sequence lip_max 1, 2, 3 mm: running means 1, 1.5, 2, their mean 1.5; the range over
    // orders: ascending (1,2,3) -> 1.5, descending (3,2,1) -> (3 + 2.5 + 2) / 3 = 2.5
    json j = result_with("imitator-vocaset", {{"lip_max", 2.0}});
    j["protocol"]["imitator_running_mean"]["lip_max"] = {
        {"in_sequence_order", 1.5}, {"min_over_orders", 1.5}, {"max_over_orders", 2.5}};
    pipeline::add_as_printed(j);
    const json& a = j.at("metrics").at("lip_max").at("as_printed");
    CHECK(a.at("value") == 1.5);
    CHECK(a.at("factor") == 1.0);
    CHECK(a.at("min_over_orders") == 1.5);
    CHECK(a.at("max_over_orders") == 2.5);
    CHECK(a.at("label") == "Lip-max (mm)");
    CHECK(a.at("label_verified") == true);
    CHECK(a.at("of") == "protocol.imitator_running_mean.lip_max.in_sequence_order");
    CHECK(j.at("metrics").at("lip_max").at("value") == 2.0);
    // the running-mean weights of imitator_running_mean give the same 1.5 for the same values
    CHECK(close(pipeline::imitator_running_mean({1, 2, 3}).in_order, 1.5));
  }
  SECTION("a metric without a value prints none") {
    json j = result_with("torchmetrics", {});
    j["metrics"]["lve_codetalker"] = {{"value", nullptr}};
    pipeline::add_as_printed(j);
    CHECK(j["metrics"]["lve_codetalker"]["as_printed"]["value"].is_null());
    CHECK(j["metrics"]["lve_codetalker"]["as_printed"]["paper"].is_null());
  }
}

TEST_CASE("as_printed: nothing without a protocol, and --as-printed needs one", "[pipeline][printed_scale]") {
  json j;
  j["metrics"]["lve_codetalker"] = {{"value", 1e-5}};
  const std::string before = j.dump(2);
  pipeline::add_as_printed(j);
  CHECK(j.dump(2) == before);
  json unknown = j;
  unknown["protocol"] = {{"name", "not-a-preset"}};
  const std::string unknown_before = unknown.dump(2);
  pipeline::add_as_printed(unknown);  // eval never fails for want of a printed scale
  CHECK(unknown.dump(2) == unknown_before);
  CHECK_THROWS_AS(pipeline::as_printed_values(unknown, "u.json"), InputError);
  CHECK_THROWS_AS(pipeline::as_printed_values(j, "old.json"), InputError);
  try {
    pipeline::as_printed_values(j, "old.json");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).find("old.json") != std::string::npos);
    CHECK(std::string(e.what()).find("evaluate with protocol NAME") != std::string::npos);
  }
  CHECK_NOTHROW(pipeline::require_protocol_for_as_printed("codetalker-biwi"));
  try {
    pipeline::require_protocol_for_as_printed("");
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK_THAT(std::string(e.what()), Catch::StartsWith("as_printed: needs protocol NAME"));
    CHECK(std::string(e.what()).find("codetalker-biwi") != std::string::npos);  // the hint names the presets
  }
}

}  // namespace LIPBENCH_UNITY_ID
