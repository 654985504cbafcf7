#pragma once
/// \file tables.hpp
/// Result tables: Markdown (units and better-direction arrows in the header), CSV (one row per
/// sequence plus a summary row) and a plain-text table for the terminal.
///
///   std::string md = summary_markdown({{"ridge", out.summary}}, out.metrics);
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "metrics/scoring_engine.hpp"

namespace lipbench::reports {

using MethodSummary = std::pair<std::string, std::map<std::string, double>>;  ///< method → metric → value

/// "lip_max (mm) ↓" — the column header of a metric.
std::string metric_header(const std::string& metric);
/// Formats a value with 6 significant digits (fixed for mm-range values, scientific for tiny m²).
std::string format_value(double v);

/// Markdown table, methods as rows, metrics as columns; with several methods the best value per
/// column is bold.
std::string summary_markdown(const std::vector<MethodSummary>& methods, const std::vector<std::string>& metrics);
/// Methods scored on a different set of sequences than the method with the most sequences: their
/// means do not rank against the others' (leaderboard, report).
struct SequenceSetMarks {
  std::vector<bool> different;  ///< per method: its set differs from the largest one (shown with " †")
  std::string note;             ///< "† scored on a different set of sequences than …" ("" when all agree)
};
/// @param names  method names; @param sets  the sequence ids each method was scored on
SequenceSetMarks sequence_set_marks(const std::vector<std::string>& names, const std::vector<std::set<std::string>>& sets);

/// Plain text for the terminal: one metric per line with value, unit, dialect, aggregation.
std::string summary_text(const metrics::EvalOutcome& out);
/// A result's "breakdown" (3D MEAD: per emotion and per intensity, pipeline/eval_result.cpp) as
/// rows of (kind, group, sequences, metric → value), emotions first, in code order.
struct BreakdownRow {
  std::string kind, group;  ///< "emotion" / "intensity", "happy" / "level_2"
  int64_t sequences = 0;
  std::map<std::string, double> values;
};
std::vector<BreakdownRow> breakdown_rows(const nlohmann::json& breakdown);
/// Plain text: one row per group, one column per metric of `metrics` that some group has.
std::string breakdown_text(const nlohmann::json& breakdown, const std::vector<std::string>& metrics);
/// CSV: header id,subject,frames,frames_dropped,<metric>...; one row per sequence; last row "summary".
std::string sequences_csv(const metrics::EvalOutcome& out);

}  // namespace lipbench::reports
