// `lipbench eval`: scores a method's predictions against a dataset's ground truth with every
// metric dialect (docs/METRICS.md) and writes the result JSON / CSV / Markdown. The work is
// pipeline::evaluate_predictions; this file parses flags, prints and writes.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "core/atomic_file.hpp"
#include "metrics/registry.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/printed_scale.hpp"
#include "pipeline/shard.hpp"
#include "reports/tables.hpp"

namespace lipbench::cli {
namespace {

struct EvalArgs {
  pipeline::EvalRequest r;
  std::string json, csv, markdown;
  std::string shard;  ///< --shard K/N | auto (pipeline/shard.hpp)
  bool quiet = false;
  bool as_printed = false;  ///< also show the preset's paper's printed scale (pipeline/printed_scale.hpp)
};

/// "23 sequences" for one prediction per sequence, else e.g. "23 sequences x 10 samples (230
/// predictions)" or "6 sequences x 3 conditions (18 predictions)": what the summary's mean is over.
std::string scored_text(const metrics::EvalOutcome& out) {
  std::map<std::string, std::set<std::string>> conditions;  // id -> conditions
  std::map<std::pair<std::string, std::string>, size_t> samples;  // (id, condition) -> files
  bool sampled = false;
  for (const auto& q : out.sequences) {
    conditions[q.id].insert(q.condition);
    ++samples[{q.id, q.condition}];
    sampled = sampled || q.sample >= 0;
  }
  const size_t n = out.sequences.size();
  if (conditions.size() == n) return std::to_string(n) + " sequences";
  auto range = [](const std::vector<size_t>& counts) {
    const auto [lo, hi] = std::minmax_element(counts.begin(), counts.end());
    return *lo == *hi ? std::to_string(*lo) : std::to_string(*lo) + "-" + std::to_string(*hi);
  };
  std::vector<size_t> per_seq, per_group;
  for (const auto& kv : conditions) per_seq.push_back(kv.second.size());
  for (const auto& kv : samples) per_group.push_back(kv.second);
  std::string per;
  if (*std::max_element(per_seq.begin(), per_seq.end()) > 1) per += " x " + range(per_seq) + " conditions";
  if (sampled) per += " x " + range(per_group) + " samples";
  return std::to_string(conditions.size()) + " sequences" + per + " (" + std::to_string(n) + " predictions)";
}

void run_eval(EvalArgs& a) {
  // Checked before the work: "-" twice is a usage error, and an output on stdout keeps the
  // summary table off it (it would corrupt the JSON/CSV/Markdown a pipe reads there).
  const bool output_on_stdout = check_stdout_outputs({{"--json", a.json}, {"--csv", a.csv}, {"--markdown", a.markdown}});
  if (a.as_printed) pipeline::require_protocol_for_as_printed(a.r.protocol);
  a.r.progress = !a.quiet;
  a.r.command_line = g_command_line;
  if (!a.shard.empty()) a.r.shard = pipeline::parse_shard(a.shard, "shard");
  pipeline::EvalRun run = pipeline::evaluate_predictions(a.r);
  print_messages(run.notes, run.warnings, a.quiet);
  const metrics::EvalOutcome& out = run.outcome;

  // Everything is computed before anything is written; the result files are written to temporary
  // files and renamed together, so a full disk, a read-only folder or a signal while writing
  // leaves every destination as it was (not a new JSON beside an old CSV).
  OutputSet files;
  if (!a.json.empty()) files.add(a.json, run.json.dump(2) + "\n");
  if (!a.csv.empty()) files.add(a.csv, reports::sequences_csv(out));
  if (!a.markdown.empty()) files.add(a.markdown, reports::summary_markdown({{run.method, out.summary}}, out.metrics));
  files.commit();
  if (a.quiet || output_on_stdout) return;
  print_eval_summary(out, run.json);
  // --as-printed: the preset's metrics in its paper's printed scale (JSON metrics.<name>.as_printed)
  if (a.as_printed)
    std::printf("%s", pipeline::as_printed_text(pipeline::as_printed_values(run.json, a.r.pred), a.r.protocol).c_str());
}

}  // namespace

void print_eval_summary(const metrics::EvalOutcome& out, const nlohmann::json& result) {
  if (out.sequences.empty() && result.contains("slcc") && result["slcc"].is_object())  // --metrics slcc alone
    std::printf("%zu predictions, slcc only (no per-sequence metric)\n%s", result["slcc"]["rows"].size(),
                reports::summary_text(out).c_str());
  else
    std::printf("%s, %s\n%s", scored_text(out).c_str(), out.alignment_policy.c_str(), reports::summary_text(out).c_str());
  // --sample-metrics: one more row each, over the groups of several predictions (JSON sample_metrics)
  if (result.contains("sample_metrics"))
    for (const auto& [name, m] : result["sample_metrics"].items()) {
      if (!m.is_object() || !m.contains("value")) continue;
      const std::string value = m["value"].is_number() ? reports::format_value(m["value"].get<double>()) : "–";
      std::printf("%-16s %14s  %-9s %-13s %s\n", name.c_str(), value.c_str(), m.value("unit", "").c_str(),
                  "(samples)", m.value("aggregation", "").c_str());
    }
  // --metrics ...,slcc: the set-level correlation (JSON slcc), overall and per emotion level
  if (result.contains("slcc") && result["slcc"].is_object()) {
    const nlohmann::json& m = result["slcc"];
    auto r_text = [](const nlohmann::json& r) { return r.is_number() ? reports::format_value(r.get<double>()) : std::string("–"); };
    std::printf("%-16s %14s  %-9s %-13s Pearson r of per-identity z-scores over %lld predictions\n", "slcc",
                r_text(m["value"]).c_str(), "r", "(set)", static_cast<long long>(m.value("n", 0)));
    for (const auto& [level, l] : m["levels"].items())
      std::printf("%-16s %14s  %-9s %-13s %lld predictions\n", ("slcc " + level).c_str(), r_text(l["r"]).c_str(), "r",
                  "(set)", static_cast<long long>(l.value("n", 0)));
  }
  // 3D MEAD: the metrics per emotion and per intensity (JSON breakdown)
  if (result.contains("breakdown")) std::printf("\nby emotion and intensity:\n%s", reports::breakdown_text(result["breakdown"], out.metrics).c_str());
}

void add_eval(CLI::App& app) {
  auto a = std::make_shared<EvalArgs>();
  pipeline::EvalRequest& r = a->r;
  auto* c = app.add_subcommand("eval", "Score predictions against ground truth with every metric dialect (METRICS.md)");
  c->add_option("--data", r.data, "Ground truth: raw VOCASET folder, FaceFormer-layout folder, BIWI / Multiface / ScanTalk / 3D MEAD folder, external-sequence folder or lipbench .h5")->required();
  c->add_option("--pred", r.pred, "Predictions: folder of <subject>_<sentence>[_condition_<name>][_sample_<k>].npy, or a .h5 store")->required();
  add_region_options(c, r);
  c->add_option("--region", r.region_files,
                "NAME=FILE: region NAME from FILE (an index file such as lve.txt / fdd.txt); repeatable, or a comma "
                "list lips=lve.txt,upper_face=fdd.txt; replaces or adds to the regions of --regions / the data's own");
  c->add_option("--metrics", r.metrics, "all, or a comma list of: " + metrics::metric_names_text() +
                                          "; also slcc (the set's speech-lip intensity correlation, JSON key slcc)")
      ->capture_default_str();
  c->add_option("--split", r.split,
                "Score only this split's sequences: train|val|test (VOCASET, Multiface, ScanTalk), train|val|test-a|test-b "
                "(BIWI), test-unseen (Multiface), or a split of splits.json");
  add_protocol_option(c, r);
  c->add_option("--sample-metrics", r.sample_metrics,
                "With --condition all or _sample_<k> files: metrics over each sequence's several predictions, a comma list of "
                "diversity_facediffuser, diversity_probtalk3d, mee_probtalk3d, ce_probtalk3d (JSON key sample_metrics)");
  add_prediction_options(c, r);
  c->add_flag("--require-complete", r.require_complete,
              "Exit 2 when a ground-truth sequence of --split has no prediction, or a prediction has no ground truth");
  c->add_option("--upper-face", r.upper_face, "Regions whose union is FDD's upper face")->capture_default_str();
  c->add_option("--lips-region", r.lips_region, "Name of the lip region in the regions file")->capture_default_str();
  c->add_option("--subject", r.subject, "Subject name of an external-sequence folder (default: the folder's name)");
  c->add_option("--threads", r.threads, "Worker threads (default: all cores); results are identical for any count");
  c->add_option("--shard", a->shard,
                "K/N: score only shard K of N of the sorted sequence ids (missing and unmatched ids included), and "
                "add the shard block that `lipbench merge` needs; auto: K and N of this Slurm array task "
                "(SLURM_ARRAY_TASK_ID, _MIN, _COUNT, _STEP; docs/SCALE.md)");
  c->add_option("--json", a->json, "Write the result JSON here ('-' = stdout)");
  c->add_option("--csv", a->csv, "Write one CSV row per sequence plus a summary row here ('-' = stdout)");
  c->add_option("--markdown", a->markdown, "Write the summary table (Markdown) here ('-' = stdout)");
  c->add_flag("--quiet", a->quiet, "No summary on stdout, no progress or notes on stderr (warnings and errors still)");
  c->add_flag("--as-printed", a->as_printed,
              "With --protocol: also show the metrics in the scale the preset's paper prints them, with its label "
              "(docs/METRICS.md \"The paper's printed scale\"; the JSON has them with any --protocol)");
  c->callback([a] { run_eval(*a); });
}

void add_region_options(CLI::App* c, pipeline::EvalRequest& r) {
  c->add_option("--regions", r.regions, "Region file: FLAME_masks.pkl, regions.json or an index file (default: the data's own)");
  c->add_option("--lip-pair", r.lip_pair, "Upper,lower lip vertex for the lip distance (default: regions file's lip_pair, else FLAME 3533,3509)");
  c->add_option("--landmarks", r.landmarks, "FLAME static landmark embedding pickle (lmk_face_idx, lmk_b_coords): lip distance from barycentric landmarks");
  c->add_option("--mesh", r.mesh, "Mesh with the faces the landmark embedding refers to (default: the data's template mesh)");
  c->add_option("--landmark-ids", r.landmark_ids, "Upper,lower landmark indices into the embedding")->capture_default_str();
}

void add_protocol_option(CLI::App* c, pipeline::EvalRequest& r) {
  c->add_option("--protocol", r.protocol,
                "Evaluate as one codebase's script does (metrics, regions, lip source, frame rate; docs/METRICS.md "
                "\"Protocol presets\"): " + pipeline::protocol_names_text() +
                    ". --metrics, --lip-pair, --landmark-ids, --upper-face, --lips-region are refused with it; so is "
                    "data of another layout or ground-truth rate than the preset's (it names the preset that fits)");
  c->add_flag("--protocol-force", r.protocol_force,
              "Use --protocol on data it was not made for (a warning; \"forced\": true in the JSON's protocol block)");
}

void add_prediction_options(CLI::App* c, pipeline::EvalRequest& r) {
  c->add_option("--condition", r.condition,
                "Which _condition_<name> file to use when a sequence has several; 'all' scores every condition "
                "(each sequence-condition pair weighs the same)");
  c->add_option("--sample", r.sample,
                "Which _sample_<k> file to use when a sequence has several (default: every sample is scored, "
                "each weighs the same)")
      ->check(CLI::Validator(
          [](std::string& v) {
            return !v.empty() && v.size() <= 9 && std::all_of(v.begin(), v.end(), [](char ch) { return ch >= '0' && ch <= '9'; })
                       ? std::string()
                       : "'" + v + "' is not a sample number (0, 1, 2, ...)";
          },
          "K"));
  c->add_option("--sample-naming", r.sample_naming,
                "sample: samples are <id>[_condition_<name>]_sample_<k>.npy; facediffuser: also "
                "<id>_condition_<name>_<k>.npy (FaceDiffuser's main.py with --num_samples > 1)")
      ->capture_default_str();
  c->add_option("--flame-model", r.flame_model,
                "FLAME model file (FLAME 2020 generic_model.pkl, FLAME 2023, or a .npz with the same keys): turns a "
                "parameter dataset's ground truth (3D MEAD's param/*.npy) and parameter predictions (--pred-params) "
                "into vertices; required for either; its SHA-256 is recorded");
  c->add_option("--data-fps", r.data_fps, "Ground-truth frame rate (default: the layout's: 60 VOCASET, 25 BIWI, 30 Multiface; required for external sequences)");
  c->add_option_function<double>(
       "--pred-fps", [&r](const double& v) { r.pred_fps = v; r.pred_fps_given = true; },
       "Prediction frame rate (default: 30 on the VOCASET layouts, 25 on BIWI, the data's own rate on Multiface and "
       "ScanTalk; a .h5 prediction store's per-sequence fps is used when it records one)")
      ->default_str("30 (VOCASET), 25 (BIWI)");
  c->add_option("--pred-resample", r.pred_resample,
                "linear: interpolate a prediction to the ground truth's rate when the two are not in an integer ratio "
                "(30 fps on 25 fps BIWI; docs/METRICS.md \"Step 1: frame alignment\"); no paper's script does this");
  c->add_option("--pred-units", r.pred_units, "Unit of the predictions, converted to metres: m, cm or mm")
      ->capture_default_str();
  c->add_flag("--pred-offsets", r.pred_offsets, "Predictions are offsets from the subject's template (the template is added)");
  c->add_option("--pred-params", r.pred_params,
                "The predictions are FLAME parameters, turned into vertices with --flame-model: 3dmead ((1, T, 403) .npy: "
                "shape 300, expression 100, jaw 3), diffposetalk or beat2 (their .npz files), or flame:BLOCKS, the .npy's "
                "columns in order, e.g. flame:shape300,exp100,jaw3 (blocks shapeN expN jaw3 neck3 global3 eyes6 trans3 "
                "skipN; docs/FORMATS.md), or blendshapes:ORDER, (T, C) weights whose columns ORDER names (emotalk, @FILE or "
                "NAME,NAME,...) with --basis");
  c->add_option("--basis", r.pred_basis,
                "Blendshape basis of --pred-params blendshapes:ORDER, any topology: an .npz of meanshape (V, 3) and "
                "blendshape (C, V, 3) (UniTalker's), or a folder of neutral.obj and one <channel>.obj per channel");
  c->add_option("--basis-channels", r.pred_basis_channels,
                "The channel names of an .npz basis's rows, in order: emotalk (default; UniTalker's and EmoTalk's 52 ARKit "
                "names), @FILE or NAME,NAME,...");
  c->add_flag("--no-sanity-checks", r.no_sanity_checks,
              "Score predictions whose scale, offset or frame count does not fit the ground truth (docs/CLI.md)");
}

void print_messages(const std::vector<std::string>& notes, const std::vector<std::string>& warnings, bool quiet) {
  if (!quiet)
    for (const auto& n : notes) std::fprintf(stderr, "%s\n", n.c_str());
  for (const auto& w : warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
}

}  // namespace lipbench::cli
