#pragma once
/// \file compare.hpp
/// Regression comparison of two result JSONs (`lipbench eval --json`): per metric (the summary)
/// and per sequence the change, the better direction and a verdict. `lipbench compare` exits 1
/// when `Comparison::regression` is set.
///
///   CompareOptions opt;
///   opt.tolerance = parse_tolerance_spec("lip_max=0.05,lve_codetalker=2%");  // others: 1 %
///   Comparison c = compare_results(base_json, new_json, opt);
///   std::cout << comparison_markdown(c);      // or comparison_json(c).dump(2)
///   return c.regression ? 1 : 0;
///
/// \note Rules (docs/REPORTS.md): a summary metric is "worse" when it moved in the bad direction
///       by more than the tolerance — `lower`: new − base > tol; `closer_to_zero` (FDD):
///       |new| − |base| > tol; a relative tolerance is taken of |base|. Any worse summary metric,
///       a metric of BASE missing from NEW, or a sequence of BASE missing from NEW is a
///       regression. Per-sequence changes are listed, and count as regressions only with
///       `per_sequence`. Metrics or sequences only in NEW are reported, not failed. Provenance
///       (the "lipbench", "data" and "pred" blocks and each compared metric's block) is compared
///       key by key; every differing field is listed by its dotted name, and fails the comparison
///       only with `strict_provenance`. Ignored, because they differ between runs that are
///       equally comparable: lipbench.command, data.path, pred.path, <metric>.region.source (file
///       locations and command lines; the content hashes data.sha256 and region.sha256 are
///       compared), <metric>.value (the number itself) and <metric>.description (help text).
///       The "protocol" block (eval --protocol) is compared too, except its result values
///       (protocol.imitator_running_mean) and protocol.lip_source.source (a file location).
/// \note Results of different datasets or protocols are not compared (InputError, exit 2)
///       unless `allow_dataset_change`: data.layout, data.split, data.fps or protocol.name differ,
///       or data.sha256 differs while both results scored the same sequences (the hash covers the
///       scored sequences, so a sequence missing from NEW stays a regression, not a new dataset).
///       data.path alone is no reason (a copied or moved dataset is the same dataset).
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace lipbench::reports {

struct Tolerance {
  bool relative = true;  ///< true: `value` is a fraction of |base| ("2%" → 0.02)
  double value = 0.01;
};

/// "2%" → relative 0.02; "0.01" or "1e-3" → absolute (in the metric's unit); must be ≥ 0, finite.
/// \throw OptionError("tolerance", ...) for anything else
Tolerance parse_tolerance(const std::string& s);

/// The tolerance of every metric: a default (1 % relative) and per-metric overrides.
struct ToleranceSpec {
  Tolerance fallback;                          ///< metrics not in per_metric
  std::map<std::string, Tolerance> per_metric;  ///< metric name → its own tolerance
  const Tolerance& of(const std::string& metric) const;
};

/// `--tolerance`: comma-separated items, each `METRIC=T` (that metric) or a bare `T` (the
/// default, at most once), where T is what parse_tolerance() reads: "N%" relative, a bare number
/// absolute in the metric's own unit. "2%" → every metric 2 %; "lip_max=0.05,lve_codetalker=2%"
/// → lip_max ±0.05 mm, lve_codetalker 2 %, others 1 %.
/// \throw OptionError("tolerance", ...) for a bad value, an unknown metric name, a metric named
///        twice or two defaults
ToleranceSpec parse_tolerance_spec(const std::string& s);

/// "1%" / "0.05" as the user would write it (messages, JSON).
std::string tolerance_string(const Tolerance& t);

struct CompareOptions {
  ToleranceSpec tolerance;
  std::vector<std::string> metrics;  ///< compare only these (empty = every metric of BASE)
  bool per_sequence = false;         ///< per-sequence "worse" also counts as a regression
  bool strict_provenance = false;    ///< any provenance change counts as a regression
  bool allow_dataset_change = false; ///< compare results of different datasets / protocols (a warning)
};

struct Change {
  std::string metric;
  std::string sequence;        ///< empty for the summary value
  std::optional<double> base;  ///< missing when the metric/sequence is absent in BASE
  std::optional<double> now;   ///< missing when absent in NEW
  std::string better;          ///< "lower" | "closer_to_zero"
  std::string unit;
  Tolerance tolerance;         ///< the one this metric was judged with
  double delta = 0;            ///< now − base
  double relative = 0;         ///< (now − base) / |base| (0 when base = 0)
  std::string verdict;         ///< "better" | "same" | "worse" | "missing" | "new"
};

/// One provenance field that differs, e.g. "lip_max.region.sha256" or "data.split".
struct ProvenanceChange {
  std::string field;           ///< dotted path into the result JSON
  nlohmann::json base, now;    ///< the values (null when absent on that side)
  bool in_base = true, in_new = true;
};

struct Comparison {
  std::string base_name, new_name;  ///< method names (prediction folder names)
  std::string base_path, new_path;  ///< the files (as given to compare_results)
  ToleranceSpec tolerance;
  std::vector<Change> summary;    ///< one per compared metric, in BASE's metric order
  std::vector<Change> sequences;  ///< per (sequence, metric) present in either
  std::vector<std::string> missing_sequences;  ///< in BASE, not in NEW (regression)
  std::vector<std::string> new_sequences;      ///< in NEW, not in BASE (note)
  std::vector<ProvenanceChange> provenance_changes;  ///< in field order: lipbench, data, pred, protocol, metrics
  std::vector<ProvenanceChange> dataset_changes;     ///< the fields that make the results not comparable
  std::vector<std::string> warnings;           ///< provenance mismatches and other notes
  std::vector<std::string> reasons;            ///< why `regression` is set, one line each
  bool regression = false;
  size_t sequences_worse = 0, sequences_better = 0;
};

/// \throw FormatError (with file "BASE"/"NEW" unless the caller re-throws with paths) when a
///        JSON lacks "metrics" or has a metric without a numeric "value"; InputError(new_path,
///        "not comparable with <base>: data.layout differs (base faceformer → new biwi); ...") for
///        results of different datasets or protocols without `allow_dataset_change`
Comparison compare_results(const nlohmann::json& base, const nlohmann::json& now, const CompareOptions& opt,
                           const std::string& base_path = "BASE", const std::string& new_path = "NEW");

/// The Markdown summary for CI logs: verdict line, summary table (metric, unit, better, base, new,
/// change, verdict), mismatches, then the per-sequence regressions (at most `max_rows`).
std::string comparison_markdown(const Comparison& c, size_t max_rows = 50);

/// `lipbench compare --json`: {"base", "new" (paths), "tolerance": {"default", "per_metric"},
/// "metrics": [{"metric", "unit", "better", "base", "new", "delta", "relative", "tolerance",
/// "verdict"}], "provenance_changes": [{"field", "base", "new"}], "dataset_changes" (the same, for
/// the fields --allow-dataset-change let through; empty otherwise), "regression", "reasons",
/// "warnings", "missing_sequences", "new_sequences", "sequences_worse", "sequences_better"}.
/// Missing values are null; tolerances are written as the user writes them ("1%", "0.05").
nlohmann::json comparison_json(const Comparison& c);

/// "provenance differs: lip_max.region.sha256 (base 3f2a1b0c… → new 9c01d2e3…), data.split
/// (base test → new val)"; fields with the same change in several metrics share one parenthesis.
/// Empty when nothing differs.
std::string provenance_text(const Comparison& c);

/// Method name of a result JSON: the prediction path's folder name (as eval names it).
std::string method_name(const nlohmann::json& result);

}  // namespace lipbench::reports
