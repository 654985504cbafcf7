// reports/ablation_table.hpp: the ablation tables of `lipbench ablate` and `report --layout`, on
// small hand-made results. Every expected string is written out by hand from the format rules in
// the header (values printed with 3 / 6 decimals, lowest per column bold).
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "reports/ablation_table.hpp"
#include "reports/escape.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using nlohmann::json;

namespace {
/// A result JSON as `lipbench ablate` writes it, reduced to what the tables read.
json result(const json& ablation, const std::string& method, double lip_sync, double lip_max, double l2_lip,
            double l2_face, int sequences) {
  json seqs = json::array();
  for (int i = 0; i < sequences; ++i) seqs.push_back({{"id", "S1_sentence0" + std::to_string(i + 1)}});
  return {{"ablation", ablation},
          {"method", method},
          {"metrics",
           {{"lip_sync", {{"value", lip_sync}}},
            {"lip_max", {{"value", lip_max}}},
            {"l2_lip_imitator", {{"value", l2_lip}}},
            {"l2_face", {{"value", l2_face}}},
            {"l2_lip", {{"value", 99.0}}}}},  // not a column
          {"sequences", seqs}};
}
}  // namespace

TEST_CASE("ablation_table_files: ablate's table1.md/.csv/.tex/.json for two refs rows", "[reports][ablation]") {
  // lip_max ties (both bold); every other column has one lowest value.
  const std::vector<json> results = {
      result({{"kind", "refs"}, {"refs", 4}}, "4 reference sequences", 1.25, 4.0, 0.125, 0.5, 2),
      result({{"kind", "refs"}, {"refs", 1}}, "1 reference sequence", 1.5, 4.0, 0.1, 0.9, 2),
  };
  const json provenance = {{"subject", "S1"}, {"model", "tiny.safetensors"}};
  const reports::AblationFiles f = reports::ablation_table_files("refs", results, provenance);

  // rows in the order given (ablate ran 4 before 1), not sorted
  CHECK(f.markdown ==
        "| Reference sequences | Lip-Sync ↓ (mm) | Lip-max ↓ (mm) | L2^lip ↓ (mm) | L2^face ↓ (mm) |\n"
        "|---|---|---|---|---|\n"
        "| 4 reference sequences | **1.250** | **4.000** | 0.125 | **0.500** |\n"
        "| 1 reference sequence | 1.500 | **4.000** | **0.100** | 0.900 |\n"
        "\n"
        "mm; 2 test sequences of S1; L2^lip is `l2_lip_imitator` (METRICS.md). Best in bold.\n");
  CHECK(f.csv ==
        "refs,lip_sync_mm,lip_max_mm,l2_lip_imitator_mm,l2_face_mm\n"
        "4,1.250000,4.000000,0.125000,0.500000\n"
        "1,1.500000,4.000000,0.100000,0.900000\n");
  CHECK(f.latex ==
        "\\begin{tabular}{lrrrr}\n"
        "\\toprule\n"
        "Reference sequences & Lip-Sync $\\downarrow$ & Lip-max $\\downarrow$ & $L_2^{lip}$ $\\downarrow$ & "
        "$L_2^{face}$ $\\downarrow$ \\\\\n"
        "\\midrule\n"
        "4 reference sequences & \\textbf{1.250} & \\textbf{4.000} & 0.125 & \\textbf{0.500} \\\\\n"
        "1 reference sequence & 1.500 & \\textbf{4.000} & \\textbf{0.100} & 0.900 \\\\\n"
        "\\bottomrule\n"
        "\\end{tabular}\n");

  // JSON: indent 1, final newline, and this content
  REQUIRE(f.json.size() > 4);
  CHECK(f.json.substr(0, 4) == "{\n \"");
  CHECK(f.json.back() == '\n');
  const json expected = {
      {"kind", "refs"},
      {"columns",
       {{{"metric", "lip_sync"}, {"title", "Lip-Sync"}, {"unit", "mm"}, {"better", "lower"}},
        {{"metric", "lip_max"}, {"title", "Lip-max"}, {"unit", "mm"}, {"better", "lower"}},
        {{"metric", "l2_lip_imitator"}, {"title", "L2^lip"}, {"unit", "mm"}, {"better", "lower"}},
        {{"metric", "l2_face"}, {"title", "L2^face"}, {"unit", "mm"}, {"better", "lower"}}}},
      {"rows",
       {{{"label", "4 reference sequences"},
         {"ablation", {{"kind", "refs"}, {"refs", 4}}},
         {"values", {{"lip_sync", 1.25}, {"lip_max", 4.0}, {"l2_lip_imitator", 0.125}, {"l2_face", 0.5}}},
         {"sequences", 2}},
        {{"label", "1 reference sequence"},
         {"ablation", {{"kind", "refs"}, {"refs", 1}}},
         {"values", {{"lip_sync", 1.5}, {"lip_max", 4.0}, {"l2_lip_imitator", 0.1}, {"l2_face", 0.9}}},
         {"sequences", 2}}}},
      {"provenance", provenance}};
  CHECK(json::parse(f.json) == expected);
}

TEST_CASE("ablation_table_files: stages use ablate's labels, and a one-row table is bold", "[reports][ablation]") {
  const std::vector<json> results = {
      result({{"kind", "stages"}, {"stage", "initial"}}, "initial style", 2.0, 5.0, 0.25, 1.0, 3),
      result({{"kind", "stages"}, {"stage", "style"}}, "after stage 1 (style)", 1.75, 4.5, 0.25, 0.75, 3),
      result({{"kind", "stages"}, {"stage", "basis"}}, "after stage 2 (style + basis)", 1.5, 4.75, 0.125, 0.875, 3),
  };
  const reports::AblationFiles f = reports::ablation_table_files("stages", results, {{"subject", "S2"}});
  CHECK(f.markdown ==
        "| Adaptation stage | Lip-Sync ↓ (mm) | Lip-max ↓ (mm) | L2^lip ↓ (mm) | L2^face ↓ (mm) |\n"
        "|---|---|---|---|---|\n"
        "| initial style | 2.000 | 5.000 | 0.250 | 1.000 |\n"
        "| after stage 1 (style) | 1.750 | **4.500** | 0.250 | **0.750** |\n"
        "| after stage 2 (style + basis) | **1.500** | 4.750 | **0.125** | 0.875 |\n"
        "\n"
        "mm; 3 test sequences of S2; L2^lip is `l2_lip_imitator` (METRICS.md). Best in bold.\n");
  CHECK(f.csv ==
        "stage,lip_sync_mm,lip_max_mm,l2_lip_imitator_mm,l2_face_mm\n"
        "initial,2.000000,5.000000,0.250000,1.000000\n"
        "style,1.750000,4.500000,0.250000,0.750000\n"
        "basis,1.500000,4.750000,0.125000,0.875000\n");

  const reports::AblationFiles one = reports::ablation_table_files("stages", {results[1]}, {{"subject", "S2"}});
  CHECK(one.csv == "stage,lip_sync_mm,lip_max_mm,l2_lip_imitator_mm,l2_face_mm\nstyle,1.750000,4.500000,0.250000,0.750000\n");
  CHECK(one.latex.find("after stage 1 (style) & \\textbf{1.750} & \\textbf{4.500} & \\textbf{0.250} & \\textbf{0.750} \\\\\n") !=
        std::string::npos);
}

TEST_CASE("ablation tables: the report sorts its rows and bolds the first lowest of two or more", "[reports][ablation]") {
  const json basis = result({{"kind", "stages"}, {"stage", "basis"}}, "x", 1.5, 4.0, 0.125, 0.5, 1);
  const json initial = result({{"kind", "stages"}, {"stage", "initial"}}, "y", 2.0, 4.0, 0.25, 1.0, 1);
  const reports::AblationTable t = reports::build_ablation_table({{"b.json", &basis}, {"i.json", &initial}}, "ablation-stages");
  REQUIRE(t.rows.size() == 2);
  CHECK(t.kind == "stages");
  CHECK(t.layout == "stages");
  CHECK(t.rows[0].label == "initial style");
  CHECK(t.rows[1].label == "after stage 2 (style + basis)");
  CHECK(t.rows[1].source == "b.json");
  CHECK(t.rows[1].sequences == 1);
  // lip_max ties: only the first row's is bold in the report
  CHECK(reports::ablation_markdown(t).find("| initial style | 2.000 | **4.000** | 0.250 | 1.000 |\n") != std::string::npos);
  CHECK(reports::ablation_markdown(t).find("| after stage 2 (style + basis) | **1.500** | 4.000 | **0.125** | **0.500** |\n") !=
        std::string::npos);
  CHECK(reports::ablation_csv(t) ==
        "stage,label,lip_sync_mm,lip_max_mm,l2_lip_imitator_mm,l2_face_mm,result\n"
        "initial,initial style,2,4,0.25,1,i.json\n"
        "basis,after stage 2 (style + basis),1.5,4,0.125,0.5,b.json\n");

  const reports::AblationTable given =
      reports::build_ablation_table({{"b.json", &basis}, {"i.json", &initial}}, "stages", reports::AblationRowOrder::as_given);
  CHECK(given.rows[0].stage == "basis");
  CHECK(given.rows[1].stage == "initial");
}

TEST_CASE("ablation_label and the builder's errors", "[reports][ablation]") {
  CHECK(reports::ablation_label({{"kind", "refs"}, {"refs", 1}}) == "1 reference sequence");
  CHECK(reports::ablation_label({{"kind", "refs"}, {"refs", 20}}) == "20 reference sequences");
  CHECK(reports::ablation_label({{"kind", "stages"}, {"stage", "initial"}}) == "initial style");
  CHECK(reports::ablation_label({{"kind", "stages"}, {"stage", "style"}}) == "after stage 1 (style)");
  CHECK(reports::ablation_label({{"kind", "stages"}, {"stage", "basis"}}) == "after stage 2 (style + basis)");
  CHECK_THROWS_AS(reports::ablation_label({{"kind", "stages"}, {"stage", "stage3"}}), InputError);
  CHECK_THROWS_AS(reports::ablation_label({{"kind", "refs"}, {"refs", 0}}), InputError);

  const json refs4 = result({{"kind", "refs"}, {"refs", 4}}, "4 reference sequences", 1, 2, 3, 4, 1);
  // ablate's results have no path: the error names the variant
  CHECK_THROWS_WITH(reports::ablation_table_files("refs", {refs4, refs4}, {{"subject", "S"}}),
                    Catch::Contains("4 reference sequences: repeats the row '4 reference sequences'"));
  CHECK_THROWS_WITH(reports::ablation_table_files("stages", {refs4}, {{"subject", "S"}}),
                    Catch::Contains("\"ablation\" is of kind \"refs\""));
  CHECK_THROWS_AS(reports::ablation_table_files("refs", {refs4}, json::object()), InputError);
  CHECK_THROWS_AS(reports::ablation_table_files("table3", {refs4}, {{"subject", "S"}}), InputError);
  json no_lip = refs4;
  no_lip["metrics"].erase("l2_face");
  CHECK_THROWS_AS(reports::build_ablation_table({{"r.json", &no_lip}}, "ablation-refs"), FormatError);
}

TEST_CASE("escape helpers of the report's markups and CSV files", "[reports][escape]") {
  CHECK(reports::csv_field("plain") == "plain");
  CHECK(reports::csv_field("a,b") == "\"a,b\"");
  CHECK(reports::csv_field("say \"hi\"") == "\"say \"\"hi\"\"\"");
  CHECK(reports::csv_field("two\nlines") == "\"two\nlines\"");
  CHECK(reports::md_escape("a|b") == "a\\|b");
  CHECK(reports::html_escape("<a href=\"x\">&</a>") == "&lt;a href=&quot;x&quot;&gt;&amp;&lt;/a&gt;");
  CHECK(reports::tex_escape("l2_lip 5% #1 $x$ ^{}~\\") == "l2\\_lip 5\\% \\#1 \\$x\\$ \\^{}\\{\\}\\~{}\\textbackslash{}");
}

}  // namespace LIPBENCH_UNITY_ID
