#pragma once
/// \file ablation_table.hpp
/// The seed's ablation tables, in one place for `lipbench report --layout` and `lipbench ablate`:
/// Table 1 (rows by number of reference sequences) and Table 2 (rows by adaptation stage), from
/// result JSONs that carry
///   "ablation": {"kind": "refs", "refs": N}          (Table 1)
///   "ablation": {"kind": "stages", "stage": S}       (Table 2, S = "initial" | "style" | "basis")
/// as `lipbench ablate` writes them. Columns Lip-Sync, Lip-max, L2^lip (= l2_lip_imitator, as the
/// published tables map it) and L2^face, all mm, lower is better.
///
/// `lipbench ablate`'s four table files, from its in-memory results (in the order it ran them):
///   AblationFiles f = ablation_table_files("stages", results, provenance);   // provenance["subject"]
///   write_file_atomic(dir + "/table2.md", f.markdown);   // also f.csv, f.latex, f.json
/// The report's section and its ablation.csv / ablation.tex (rows sorted, paths as provenance):
///   AblationTable t = build_ablation_table({{"out/refs_4.json", &j4}, ...}, "ablation-refs");
///   std::string md = ablation_markdown(t), csv = ablation_csv(t), tex = ablation_latex(t);
/// Row labels (ablation_label): "1 reference sequence", "4 reference sequences", "initial style",
/// "after stage 1 (style)", "after stage 2 (style + basis)".
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace lipbench::reports {

/// One column: our metric and the Imitator paper's header ("lip_sync", "Lip-Sync"). Unit mm, lower better.
struct AblationColumn {
  std::string metric;
  std::string title;
};
/// The four columns, in the Imitator paper's order: lip_sync, lip_max, l2_lip_imitator, l2_face.
const std::vector<AblationColumn>& ablation_columns();
/// Their metric names, in the same order.
const std::vector<std::string>& ablation_metrics();

struct AblationRow {
  std::string label;   ///< ablation_label(ablation)
  int refs = 0;        ///< kind "refs"
  std::string stage;   ///< kind "stages"
  std::string source;  ///< the result file ("" for in-memory results)
  nlohmann::json ablation;  ///< the result's "ablation" object, as given
  size_t sequences = 0;     ///< entries of the result's "sequences" (0 when it has none)
  std::map<std::string, double> values;  ///< metric → mm (the four columns)
};

struct AblationTable {
  std::string kind;    ///< "refs" | "stages"
  std::string layout;  ///< "ablation-refs" | "stages" (the report's --layout)
  std::vector<AblationRow> rows;
};

/// Title of a row: "4 reference sequences" for {"kind": "refs", "refs": 4}, "after stage 1
/// (style)" for {"kind": "stages", "stage": "style"}. \throw InputError for anything else.
std::string ablation_label(const nlohmann::json& ablation);

/// A result and the file it came from ("" for an in-memory result).
struct AblationSource {
  std::string path;
  const nlohmann::json* result = nullptr;
};
enum class AblationRowOrder {
  sorted,    ///< refs ascending / initial, style, basis (the report: files in any order)
  as_given,  ///< the results' order (ablate: the order it ran the variants in)
};

/// `layout`: "ablation-refs" (also "refs") or "stages" (also "ablation-stages").
/// \throw OptionError("layout", ...) for an unknown layout, OptionError("results") for none;
///        FormatError naming the result file when it has no "ablation" field, the other kind, an
///        unknown stage, a refs count < 1, a row that repeats another's (naming both files), or
///        lacks one of the four metrics
AblationTable build_ablation_table(const std::vector<AblationSource>& results, const std::string& layout,
                                   AblationRowOrder order = AblationRowOrder::sorted);

// ---- the report's renderers (report.md section, report.html section, ablation.csv, ablation.tex).
// The best (lowest) value per column is bold when the table has two rows or more; on a tie the
// first row's.

/// "Style adaptation vs. number of reference sequences (layout of the Imitator paper's Table 1)" / "... by stage ..."
std::string ablation_caption(const AblationTable& t);
std::string ablation_markdown(const AblationTable& t);
std::string ablation_html(const AblationTable& t);
/// refs|stage,label,lip_sync_mm,lip_max_mm,l2_lip_imitator_mm,l2_face_mm,result (full precision)
std::string ablation_csv(const AblationTable& t);
/// booktabs table (needs \usepackage{booktabs})
std::string ablation_latex(const AblationTable& t);

// ---- `lipbench ablate`'s table files

/// table1.* / table2.* of `lipbench ablate`, in its formats: Markdown with a footnote naming the
/// test sequences and the subject, CSV with 6 decimals, a booktabs tabular, and JSON
/// {"kind", "columns": [{"metric", "title", "unit", "better"}], "rows": [{"label", "ablation",
/// "values", "sequences"}], "provenance"} (indent 1, final newline). Every value within 1e-12 of
/// its column's lowest is bold (all of a tie; also in a one-row table).
struct AblationFiles {
  std::string markdown, csv, latex, json;
};
/// `kind`: "refs" | "stages"; `results`: the variants' result JSONs, rows in this order;
/// `provenance`: ablate's provenance object (written into the JSON; needs "subject").
/// \throw as build_ablation_table (a result is named "result <i>" or by its "method"); InputError
///        when `provenance` has no string "subject"
AblationFiles ablation_table_files(const std::string& kind, const std::vector<nlohmann::json>& results,
                                   const nlohmann::json& provenance);

}  // namespace lipbench::reports
