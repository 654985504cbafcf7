// `--as-printed` of eval, report and leaderboard (docs/METRICS.md, "The paper's printed scale"):
// the printed numbers are the numpy ports' values (tools/fixtures/protocol_fixtures.py, written from
// the peers' scripts) times the factors written out here, with the papers' labels.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using nlohmann::json;
using lipbench::test::ScratchDir;

namespace {

using lipbench::test::close_rel;

const lipbench::test::FixtureDir fixtures("printed", "protocol_fixtures.py");

json expected() { return lipbench::test::read_json(fixtures() / "expected.json"); }

using lipbench::test::read_text;

/// The number printed after `metric` on its line of the "as printed" block of `out`.
double printed_number(const std::string& out, const std::string& metric) {
  const auto block = out.find("as printed (--protocol");
  REQUIRE(block != std::string::npos);
  const auto at = out.find("\n" + metric + " ", block);
  REQUIRE(at != std::string::npos);
  std::istringstream line(out.substr(at + 1, out.find('\n', at + 1) - at - 1));
  std::string name;
  double v = 0;
  line >> name >> v;
  REQUIRE(!line.fail());
  return v;
}

struct Eval {
  json result;
  std::string out;  ///< stdout
};

Eval run_eval(const std::string& args, const std::string& tag) {
  const std::string path = fixtures() / ("printed-" + tag + ".json");
  auto r = lipbench::test::lipbench("eval " + args + " --json " + path);
  INFO("eval " << args << "\n" << r.err);
  REQUIRE(r.exit_code == 0);
  return {lipbench::test::read_json(path), r.out};
}

}  // namespace

TEST_CASE("eval --as-printed shows CodeTalker's BIWI numbers as its table prints them", "[cli][printed_scale]") {
  const ScratchDir& d = fixtures();
  const json want = expected().at("codetalker-biwi").at("aggregate");
  const Eval e = run_eval("--data " + (d / "biwi") + " --data-fps 25 --pred " + (d / "pred25") +
                              " --protocol codetalker-biwi --as-printed",
                          "biwi");
  // CodeTalker's Table 1 prints LVE as a mantissa of 1e-4 and FDD of 1e-5 (the script's raw values).
  const double lve = want.at("lve_codetalker").get<double>() * 1e4;
  const double fdd = want.at("fdd_codetalker").get<double>() * 1e5;
  const json& a = e.result.at("metrics").at("lve_codetalker").at("as_printed");
  CHECK(close_rel(a.at("value").get<double>(), lve));
  CHECK(a.at("factor") == 1e4);
  CHECK(a.at("label") == "LVE x10^-4");
  CHECK(a.at("table") == "Table 1, BIWI-Test-A");
  CHECK(a.at("source").at("repository") == "Doubiiu/CodeTalker");
  CHECK(close_rel(e.result.at("metrics").at("fdd_codetalker").at("as_printed").at("value").get<double>(), fdd));
  // the SI value is kept as it was
  CHECK(close_rel(e.result.at("metrics").at("lve_codetalker").at("value").get<double>(), want.at("lve_codetalker").get<double>()));
  CHECK(e.result.at("metrics").at("lve_codetalker").at("unit") == "m^2");
  // stdout: the summary, then the printed block with its labels (6 significant digits)
  INFO(e.out);
  CHECK(e.out.find("LVE x10^-4 (as printed by CodeTalker, Table 1, BIWI-Test-A; label not verified)") != std::string::npos);
  CHECK(e.out.find("FDD x10^-5 (as printed by CodeTalker, Table 1, BIWI-Test-A; label not verified)") != std::string::npos);
  CHECK(close_rel(printed_number(e.out, "lve_codetalker"), lve, 1e-5));
  CHECK(close_rel(printed_number(e.out, "fdd_codetalker"), fdd, 1e-5));
}

TEST_CASE("eval --as-printed under imitator-vocaset prints the script's mean of running means", "[cli][printed_scale]") {
  const ScratchDir& d = fixtures();
  const json want = expected().at("imitator-vocaset");
  const Eval e = run_eval("--data " + (d / "voca") + " --pred " + (d / "pred30") + " --protocol imitator-vocaset --as-printed",
                          "imitator");
  REQUIRE(want.at("imitator_running_mean").size() == 3);
  for (const auto& [name, w] : want.at("imitator_running_mean").items()) {
    INFO(name);
    const json& a = e.result.at("metrics").at(name).at("as_printed");
    // Imitator's values are in mm, as lipbench's: factor 1 on the script's aggregate
    CHECK(close_rel(a.at("value").get<double>(), w.at("in_sequence_order").get<double>()));
    CHECK(close_rel(a.at("min_over_orders").get<double>(), w.at("min_over_orders").get<double>()));
    CHECK(close_rel(a.at("max_over_orders").get<double>(), w.at("max_over_orders").get<double>()));
    CHECK(a.at("factor") == 1.0);
    CHECK(close_rel(printed_number(e.out, name), w.at("in_sequence_order").get<double>(), 1e-5));
    // ... which is not the plain mean of "value"
    CHECK(!close_rel(a.at("value").get<double>(), want.at("aggregate").at(name).get<double>(), 1e-6));
  }
  CHECK(e.result.at("metrics").at("lip_max").at("as_printed").at("label") == "Lip-max (mm)");
  CHECK(e.out.find("Lip-max (mm) (as printed by Imitator") != std::string::npos);
  CHECK(e.out.find("over sequence orders") != std::string::npos);
}

TEST_CASE("eval with a protocol writes as_printed with or without the flag, without one none", "[cli][printed_scale]") {
  const ScratchDir& d = fixtures();
  const std::string voca = "--data " + (d / "voca") + " --pred " + (d / "pred30");
  const json want = expected().at("codetalker-vocaset").at("aggregate");
  json with = run_eval(voca + " --protocol codetalker-vocaset --as-printed", "with").result;
  json without = run_eval(voca + " --protocol codetalker-vocaset", "without").result;
  CHECK(close_rel(without.at("metrics").at("lve_codetalker").at("as_printed").at("value").get<double>(),
              want.at("lve_codetalker").get<double>() * 1e5));
  CHECK(close_rel(without.at("metrics").at("fdd_codetalker").at("as_printed").at("value").get<double>(),
              want.at("fdd_codetalker").get<double>() * 1e7));
  with["lipbench"].erase("command");
  without["lipbench"].erase("command");
  CHECK(with == without);  // the flag changes what is shown, not the JSON
  const Eval plain = run_eval(voca, "plain");
  CHECK(plain.result.dump().find("as_printed") == std::string::npos);
  CHECK(plain.out.find("as printed") == std::string::npos);
}

TEST_CASE("eval and leaderboard refuse --as-printed without a protocol, with a hint", "[cli][printed_scale]") {
  const ScratchDir& d = fixtures();
  auto r = lipbench::test::lipbench("eval --data " + (d / "voca") + " --pred " + (d / "pred30") + " --as-printed");
  INFO(r.err);
  CHECK(r.exit_code == 2);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK(r.err.find("--as-printed") != std::string::npos);
  CHECK(r.err.find("--protocol") != std::string::npos);
  CHECK(r.out.empty());
  auto lb = lipbench::test::lipbench("leaderboard --data " + (d / "voca") + " --methods " + (d / "pred30") + " --out " +
                                     (d / "lb-noproto") + " --as-printed --quiet");
  INFO(lb.err);
  CHECK(lb.exit_code == 2);
  CHECK(lb.err.find("--as-printed") != std::string::npos);
  CHECK(!std::filesystem::exists(d / "lb-noproto"));  // refused before any work
}

TEST_CASE("report --as-printed adds the printed table, a result without a protocol is refused", "[cli][printed_scale]") {
  const ScratchDir& d = fixtures();
  const json want = expected().at("codetalker-vocaset").at("aggregate");
  run_eval("--data " + (d / "voca") + " --pred " + (d / "pred30") + " --protocol codetalker-vocaset --quiet", "report");
  const std::string result = d / "printed-report.json";
  const std::string out = d / "report-printed";
  auto r = lipbench::test::lipbench("report --results " + result + " --out " + out + " --bootstrap 0 --as-printed");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const std::string md = read_text(out + "/report.md");
  REQUIRE(md.find("## As printed") != std::string::npos);
  // | method | metric | as printed | label | paper, table |
  const auto row = md.find("| pred30 | lve_codetalker | ");
  REQUIRE(row != std::string::npos);
  std::istringstream cell(md.substr(row + std::string("| pred30 | lve_codetalker | ").size()));
  double v = 0;
  cell >> v;
  CHECK(close_rel(v, want.at("lve_codetalker").get<double>() * 1e5, 1e-5));
  CHECK(md.find("LVE x10^-5 (as printed by CodeTalker, Table 1, VOCA-Test; label not verified)") != std::string::npos);
  CHECK(md.find("| pred30 | fdd_codetalker | ") != std::string::npos);
  const std::string html = read_text(out + "/report.html");
  CHECK(html.find("<h2>As printed</h2>") != std::string::npos);
  CHECK(html.find("LVE x10^-5") < html.find("</body>"));
  CHECK(r.out.find("## As printed") != std::string::npos);
  // without the flag: no section
  auto plain = lipbench::test::lipbench("report --results " + result + " --out " + (d / "report-plain") + " --bootstrap 0 --quiet");
  REQUIRE(plain.exit_code == 0);
  CHECK(read_text(d / "report-plain/report.md").find("As printed") == std::string::npos);
  // a result without a protocol block
  run_eval("--data " + (d / "voca") + " --pred " + (d / "pred30") + " --quiet", "noproto");
  const std::string noproto = d / "printed-noproto.json";
  auto bad = lipbench::test::lipbench("report --results " + noproto + " --out " + (d / "report-bad") + " --as-printed");
  INFO(bad.err);
  CHECK(bad.exit_code == 2);
  CHECK(std::count(bad.err.begin(), bad.err.end(), '\n') == 1);
  CHECK(bad.err.find(noproto) != std::string::npos);
  CHECK(bad.err.find("protocol") != std::string::npos);
}

TEST_CASE("leaderboard --as-printed writes and prints the printed table", "[cli][printed_scale]") {
  const ScratchDir& d = fixtures();
  const std::string out = d / "lb-printed";
  auto r = lipbench::test::lipbench("leaderboard --data " + (d / "voca") + " --methods " + (d / "pred30") + " --out " + out +
                                    " --protocol codetalker-vocaset --as-printed");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const std::string md = read_text(out + "/leaderboard_as_printed.md");
  CHECK(r.out.find(md) != std::string::npos);
  // the leaderboard's pred30.json has the split's lve_codetalker; its printed number is × 1e5
  const json res = lipbench::test::read_json(out + "/pred30.json");
  const double si = res.at("metrics").at("lve_codetalker").at("value").get<double>();
  const auto row = md.find("| pred30 | lve_codetalker | ");
  REQUIRE(row != std::string::npos);
  std::istringstream cell(md.substr(row + std::string("| pred30 | lve_codetalker | ").size()));
  double v = 0;
  cell >> v;
  CHECK(close_rel(v, si * 1e5, 1e-5));
  CHECK(md.find("LVE x10^-5 (as printed by CodeTalker") != std::string::npos);
  CHECK(close_rel(res.at("metrics").at("lve_codetalker").at("as_printed").at("value").get<double>(), si * 1e5));
  // the leaderboard itself is unchanged by the flag
  CHECK(read_text(out + "/leaderboard.md").find("As printed") == std::string::npos);
}

TEST_CASE("compare does not count as_printed as provenance", "[cli][printed_scale]") {
  const ScratchDir& d = fixtures();
  const Eval e = run_eval("--data " + (d / "voca") + " --pred " + (d / "pred30") + " --protocol codetalker-vocaset --quiet",
                          "compare");
  // A result of the same run written before as_printed existed: the same but for the new keys.
  json old = e.result;
  for (auto& [name, m] : old.at("metrics").items()) {
    REQUIRE(m.contains("as_printed"));
    m.erase("as_printed");
  }
  const std::string base = d / "printed-compare-old.json";
  std::ofstream(base) << old.dump(2) << "\n";
  auto r = lipbench::test::lipbench("compare " + base + " " + (d / "printed-compare.json") + " --strict-provenance");
  INFO(r.out << r.err);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("as_printed") == std::string::npos);
  CHECK(r.err.find("as_printed") == std::string::npos);
}

}  // namespace LIPBENCH_UNITY_ID
