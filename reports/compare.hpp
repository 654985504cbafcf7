#pragma once
/// \file compare.hpp
/// Regression comparison of two result JSONs (`lipbench eval --json`): per metric (the summary)
/// and per sequence the change, the better direction and a verdict. `lipbench compare` exits 1
/// when `Comparison::regression` is set.
///
///   Tolerance tol = parse_tolerance("2%");                // or "0.01" (absolute, metric units)
///   Comparison c = compare_results(base_json, new_json, {.tolerance = tol});
///   std::cout << comparison_markdown(c);
///   return c.regression ? 1 : 0;
///
/// \note Rules (docs/REPORTS.md): a summary metric is "worse" when it moved in the bad direction
///       by more than the tolerance — `lower`: new − base > tol; `closer_to_zero` (FDD):
///       |new| − |base| > tol; a relative tolerance is taken of |base|. Any worse summary metric,
///       a metric of BASE missing from NEW, or a sequence of BASE missing from NEW is a
///       regression. Per-sequence changes are listed, and count as regressions only with
///       `per_sequence`. Metrics or sequences only in NEW are reported, not failed. Provenance
///       differences that make numbers incomparable (unit, dialect, region hash, lip source,
///       alignment, data hash) are listed as warnings.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace lipbench::reports {

struct Tolerance {
  bool relative = true;  ///< true: `value` is a fraction of |base| ("2%" → 0.02)
  double value = 0.02;
};

/// "2%" → relative 0.02; "0.01" or "1e-3" → absolute (in the metric's unit); must be ≥ 0, finite.
/// \throw InputError("--tolerance", ...) for anything else
Tolerance parse_tolerance(const std::string& s);

struct CompareOptions {
  Tolerance tolerance;
  std::vector<std::string> metrics;  ///< compare only these (empty = every metric of BASE)
  bool per_sequence = false;         ///< per-sequence "worse" also counts as a regression
};

struct Change {
  std::string metric;
  std::string sequence;        ///< empty for the summary value
  std::optional<double> base;  ///< missing when the metric/sequence is absent in BASE
  std::optional<double> now;   ///< missing when absent in NEW
  std::string better;          ///< "lower" | "closer_to_zero"
  std::string unit;
  double delta = 0;            ///< now − base
  double relative = 0;         ///< (now − base) / |base| (0 when base = 0)
  std::string verdict;         ///< "better" | "same" | "worse" | "missing" | "new"
};

struct Comparison {
  std::string base_name, new_name;  ///< method names (prediction folder names)
  Tolerance tolerance;
  std::vector<Change> summary;    ///< one per compared metric, in BASE's metric order
  std::vector<Change> sequences;  ///< per (sequence, metric) present in either
  std::vector<std::string> missing_sequences;  ///< in BASE, not in NEW (regression)
  std::vector<std::string> new_sequences;      ///< in NEW, not in BASE (note)
  std::vector<std::string> warnings;           ///< provenance mismatches
  std::vector<std::string> reasons;            ///< why `regression` is set, one line each
  bool regression = false;
  size_t sequences_worse = 0, sequences_better = 0;
};

/// \throw FormatError (with file "BASE"/"NEW" unless the caller re-throws with paths) when a
///        JSON lacks "metrics" or has a metric without a numeric "value"
Comparison compare_results(const nlohmann::json& base, const nlohmann::json& now, const CompareOptions& opt,
                           const std::string& base_path = "BASE", const std::string& new_path = "NEW");

/// The Markdown summary for CI logs: verdict line, summary table (metric, unit, better, base, new,
/// change, verdict), mismatches, then the per-sequence regressions (at most `max_rows`).
std::string comparison_markdown(const Comparison& c, size_t max_rows = 50);

/// Method name of a result JSON: the prediction path's folder name (as eval names it).
std::string method_name(const nlohmann::json& result);

}  // namespace lipbench::reports
