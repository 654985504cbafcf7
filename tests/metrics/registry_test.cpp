// The metric registry against docs/METRICS.md: every dialect is documented in the summary table
// with the unit, aggregation and direction the registry gives it, and the table lists nothing else.
#include <catch2/catch.hpp>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "metrics/registry.hpp"
#include "test_files.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench::metrics;

namespace {

using lipbench::test::read_text;
using lipbench::test::table_cells;

/// Rows of the "## Summary table" section: metric name → its cells.
std::map<std::string, std::vector<std::string>> summary_rows(const std::string& md) {
  const auto start = md.find("\n## Summary table");
  REQUIRE(start != std::string::npos);
  const auto end = md.find("\n## ", start + 1);
  std::istringstream in(md.substr(start, end == std::string::npos ? std::string::npos : end - start));
  std::map<std::string, std::vector<std::string>> rows;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("| `", 0) != 0) continue;
    std::vector<std::string> c = table_cells(line);
    REQUIRE(c.size() >= 6);
    std::string name = c[0].substr(1, c[0].size() - 2);  // `name`
    rows[name] = c;
  }
  return rows;
}

std::string spaced(const char* s) {
  std::string o = s;
  for (char& ch : o)
    if (ch == '_') ch = ' ';
  return o;
}

}  // namespace

TEST_CASE("docs/METRICS.md documents every dialect of the registry, and only those", "[metrics][registry]") {
  const std::string md = read_text(std::string(LIPBENCH_SOURCE_DIR) + "/docs/METRICS.md");
  const auto rows = summary_rows(md);
  REQUIRE(rows.size() == metric_table().size());
  for (const MetricDescriptor& m : metric_table()) {
    INFO(m.name);
    auto it = rows.find(m.name);
    REQUIRE(it != rows.end());
    const std::vector<std::string>& c = it->second;
    // | name | dialect (...) | unit | region | aggregation | better |
    CHECK(c[1].rfind(m.dialect, 0) == 0);
    std::string unit = c[2];
    if (unit == "m²") unit = "m^2";
    CHECK(unit == m.unit);
    CHECK(c[4] == spaced(to_string(m.aggregation)));
    CHECK(c[5] == spaced(to_string(m.better)));
    // Each dialect also has its own definition row in a dialect section above the summary.
    CHECK(md.find("| `" + m.name + "` |") < md.find("\n## Summary table"));
  }
}

TEST_CASE("registry: names are unique and parse back, accumulators match the region kind", "[metrics][registry]") {
  std::map<std::string, int> seen;
  for (const MetricDescriptor& m : metric_table()) {
    INFO(m.name);
    CHECK(++seen[m.name] == 1);
    CHECK(&metric_info(m.name) == &m);
    CHECK(metric_reads(m.name, m.region));
    if (m.region == RegionKind::kLipPair) CHECK((m.accumulators & kLipDistance) != 0u);
    if (m.region == RegionKind::kUpperFace) CHECK((m.accumulators & kFdd) != 0u);
    if (m.aggregation == Aggregation::kPooledFrames) {
      // A pooled dialect reports what it pools: value = sum / count on one sequence.
      SequenceTotals t;
      t.frames = 4;
      t.errors.lve_sum_m2 = 2.0;
      const MetricValue v = m.finish(t);
      REQUIRE(v.pooled_count == 4);
      CHECK(v.value == Approx(v.pooled_sum / 4.0));
    }
  }
  CHECK(metric_names_text().find("lip_sync, lip_max, l2_lip") == 0);
}

}  // namespace LIPBENCH_UNITY_ID
