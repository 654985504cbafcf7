#pragma once
/// \file printed_scale.hpp
/// The scale a paper prints a protocol preset's numbers in (docs/METRICS.md, "The paper's printed
/// scale"): for each preset of protocol_presets() and each of its metrics, the factor from
/// lipbench's value to the printed number and the printed label, with the paper, table and script
/// they come from. This table is the one place the facts live: `eval --as-printed`, `report
/// --as-printed`, `leaderboard --as-printed` and the result JSON's metrics.<name>.as_printed read
/// it, and tests/pipeline/printed_scale_test.cpp checks docs/METRICS.md against it.
///
///   nlohmann::json j = ...;                    // an eval result with a "protocol" block
///   add_as_printed(j);                         // metrics.<name>.as_printed = {"value", "factor", ...}
///   for (const auto& v : as_printed_values(j, "r.json")) std::printf("%s\n", printed_label(*v.scale).c_str());
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace lipbench::pipeline {

/// One metric of one preset as a paper (or the codebase's script) prints it.
struct PrintedScale {
  std::string protocol;      ///< preset name (protocol_presets())
  std::string metric;        ///< lipbench metric name (metrics/registry.cpp)
  double factor = 1;         ///< printed number = lipbench's value × factor
  std::string label;         ///< the printed label, e.g. "LVE x10^-4"
  std::string printed_by;    ///< who prints it: "CodeTalker", "FaceDiffuser's compute_objective_metrics.py"
  std::string paper;         ///< the paper, or "" (torchmetrics has none)
  std::string table;         ///< the table of the paper, or what prints the number
  bool label_verified = false;  ///< the label was read in a readable copy of the paper or script
  std::string label_note;    ///< what was read where, or why the label is not verified
  nlohmann::json source;     ///< {"repository", "path", "commit"}: the script whose unit gives the factor
  /// The printed figure is Imitator's mean of running means (protocol.imitator_running_mean), not
  /// the metric's "value".
  bool running_mean = false;
};

/// Every row, in preset order (protocol_presets()) and each preset's metric order.
const std::vector<PrintedScale>& printed_scales();

/// The rows of one preset (empty for an unknown name).
std::vector<const PrintedScale*> printed_scales_of(const std::string& protocol);

/// "LVE x10^-4 (as printed by CodeTalker, Table 1, BIWI-Test-A)", with "; label not verified"
/// when label_verified is false.
std::string printed_label(const PrintedScale& s);

/// The option `as_printed` needs a preset: the printed scale is one paper's.
/// \throw OptionError(option, "needs protocol NAME ...") when `protocol` is empty
void require_protocol_for_as_printed(const std::string& protocol, const std::string& option = "as_printed");

/// One printed number of a result.
struct PrintedValue {
  const PrintedScale* scale = nullptr;
  std::optional<double> value;           ///< lipbench's figure × factor; empty when the metric has no value
  std::optional<double> min_over_orders; ///< running_mean rows: the range the script can print, × factor
  std::optional<double> max_over_orders;
};

/// The printed numbers of an eval result JSON, computed from its metrics' values (and
/// protocol.imitator_running_mean) and the result's protocol.name: results written before the
/// as_printed keys existed give the same numbers. Metrics the result does not hold are left out.
/// \throw InputError(source, ...) when the result has no protocol block, or its protocol has no
///        printed scale
std::vector<PrintedValue> as_printed_values(const nlohmann::json& result, const std::string& source);

/// Adds metrics.<name>.as_printed = {"value", "factor", "label", "printed_by", "paper", "table",
/// "label_verified", "label_note", "source", "of"} (running-mean rows also "min_over_orders",
/// "max_over_orders") to an eval result with a protocol; a result without one (or with a preset
/// that has no rows here) is left untouched (byte-identical JSON).
void add_as_printed(nlohmann::json& result);

/// Terminal lines: a heading naming the preset, then one line per metric: name, printed number,
/// printed_label().
std::string as_printed_text(const std::vector<PrintedValue>& values, const std::string& protocol);

/// A Markdown section "## As printed" with one row per method and metric: method, metric, printed
/// number, label, paper and table (report.md, leaderboard_as_printed.md).
std::string as_printed_markdown(const std::vector<std::pair<std::string, std::vector<PrintedValue>>>& methods);
/// The same table as an HTML section (report.html).
std::string as_printed_html(const std::vector<std::pair<std::string, std::vector<PrintedValue>>>& methods);

}  // namespace lipbench::pipeline
