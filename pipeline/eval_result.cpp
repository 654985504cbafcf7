#include "pipeline/eval_result.hpp"

#include "io/mead_layout.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "core/error.hpp"
#include "core/sha256.hpp"
#include "metrics/alignment.hpp"
#include "metrics/sequence_scorer.hpp"
#include "pipeline/prediction_checks.hpp"
#include "pipeline/printed_scale.hpp"
#include "pipeline/protocols.hpp"
#include "reports/result_json.hpp"

namespace lipbench::pipeline {
namespace {

nlohmann::json exact_number(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return v;
}

double exact_number_from(const nlohmann::json& j, const std::string& file, const std::string& field) {
  if (j.is_number()) return j.get<double>();
  if (j.is_string()) {
    const std::string s = j.get<std::string>();
    if (s == "nan") return std::numeric_limits<double>::quiet_NaN();
    if (s == "inf") return std::numeric_limits<double>::infinity();
    if (s == "-inf") return -std::numeric_limits<double>::infinity();
  }
  throw FormatError(file, field + " is not a number");
}

/// The `pred` block's fields that the loads decide: the rate used ("per_sequence" when the files
/// had several), the interpolation record, the dtypes, the sample numbers. Notes the interpolation
/// and says it in `out.alignment_policy`.
void add_scored_pred_fields(nlohmann::json& pred, const nlohmann::json& context, const EvalScored& s,
                            metrics::EvalOutcome& out, std::vector<std::string>* notes) {
  std::set<double> rates;
  for (const auto& q : out.sequences) rates.insert(q.pred_fps);
  pred["fps"] = rates.size() == 1 ? nlohmann::json(*rates.begin()) : nlohmann::json("per_sequence");
  ResampleLog log;
  for (double r : s.resampled_from) log.add(r);
  const double gt_fps = context.at("data").at("fps").get<double>();
  if (auto rec = resample_record(log, gt_fps); !rec.is_null()) {
    if (rates.size() == 1) pred["fps"] = rec["from_fps"];  // the files' rate, not the interpolated one
    const std::string how = "pred interpolated linearly from " +
                            (rec["from_fps"].is_number() ? fps_text(rec["from_fps"].get<double>()) : "its rates") + " to " +
                            fps_text(gt_fps) + " fps";
    out.alignment_policy = how + ", " + out.alignment_policy;  // the metrics' "alignment" and the summary say it
    if (notes) notes->push_back("note: " + how + " (--pred-resample linear; recorded as pred.resample)");
    pred["resample"] = std::move(rec);
  }
  // "dtype" (the .npy files' numpy dtype, "mixed" with "dtypes" counting each) and
  // "rounded_to_float32": lipbench scores float32, so a wider dtype was rounded on loading. Both
  // null for stores and mesh folders (their readers convert to float32).
  std::map<std::string, int64_t> counts;
  bool wider = false;
  const bool known = pred.value("kind", "") == "folder";
  if (known)
    for (const auto& [name, w] : s.dtypes) {
      ++counts[name];
      wider = wider || w;
    }
  if (!known || counts.empty()) {
    pred["dtype"] = nullptr;
    pred["rounded_to_float32"] = nullptr;
  } else {
    pred["dtype"] = counts.size() == 1 ? counts.begin()->first : std::string("mixed");
    if (counts.size() > 1) pred["dtypes"] = counts;
    pred["rounded_to_float32"] = wider;
  }
  if (context.value("pred_samples", false)) {
    std::set<int64_t> ks;
    for (const auto& q : out.sequences)
      if (q.sample >= 0) ks.insert(q.sample);
    pred["samples"] = ks;
  }
}

/// The protocol block's fields that come from the scores: the alignment actually done, Imitator's
/// running mean, the per-condition aggregates.
void add_scored_protocol_fields(nlohmann::json& block, const nlohmann::json& context, const metrics::EvalOutcome& out) {
  const ProtocolPreset& p = protocol_preset(block.at("name").get<std::string>());
  const double gt_fps = context.at("data").at("fps").get<double>();
  std::vector<std::pair<double, std::pair<int64_t, int64_t>>> rates_done;
  for (const auto& q : out.sequences) {
    const int64_t pred_stride = q.gt_stride == 1 && q.pred_fps > gt_fps ? metrics::integer_ratio(q.pred_fps / gt_fps) : 1;
    rates_done.push_back({q.pred_fps, {q.gt_stride, std::max<int64_t>(1, pred_stride)}});
  }
  block["alignment"] = protocol_alignment_text(p, gt_fps, rates_done);
  if (p.imitator_running_mean && !out.sequences.empty()) {
    nlohmann::json running = nlohmann::json::object();
    for (const auto& name : out.metrics) {
      std::vector<double> v;
      for (const auto& q : out.sequences) v.push_back(q.score.values.at(name));
      const RunningMeanAggregate mean = imitator_running_mean(v);
      running[name] = {{"in_sequence_order", mean.in_order}, {"min_over_orders", mean.min_over_orders},
                       {"max_over_orders", mean.max_over_orders}};
    }
    block["imitator_running_mean"] = running;
    block["imitator_running_mean_order"] = "in_sequence_order: the order of 'sequences' (sorted ids)";
  }
  if (block.contains("condition_selection")) {
    // Per condition: the metrics aggregated over that condition's files as over all of them.
    std::map<std::string, std::vector<metrics::SequenceScore>> by_condition;
    for (const auto& q : out.sequences) by_condition[q.condition].push_back(q.score);
    nlohmann::json per = nlohmann::json::object();
    for (const auto& [c, scores] : by_condition) {
      nlohmann::json agg = metrics::aggregate(scores, out.metrics);
      agg["files"] = scores.size();
      per[c] = agg;
    }
    nlohmann::json over_all = nlohmann::json::object();
    for (const auto& [name, v] : out.summary) over_all[name] = v;
    block["conditions"] = per;
    block["condition_aggregate"] = over_all;
  }
}

/// 3D MEAD's breakdown: the metrics aggregated over each emotion's and each intensity's
/// sequences as over all of them (the codes from the ids, io/mead_layout.hpp).
nlohmann::json mead_breakdown(const metrics::EvalOutcome& out) {
  std::map<int, std::vector<metrics::SequenceScore>> by_emotion, by_intensity;
  std::map<std::pair<int, int>, std::vector<metrics::SequenceScore>> by_both;
  for (const auto& q : out.sequences) {
    const io::MeadName n = io::parse_mead_name(q.id, q.pred_source);
    by_emotion[n.emotion].push_back(q.score);
    by_intensity[n.intensity].push_back(q.score);
    by_both[{n.emotion, n.intensity}].push_back(q.score);
  }
  auto group = [&](int code, const std::vector<metrics::SequenceScore>& scores) {
    nlohmann::json g = {{"code", code}, {"sequences", scores.size()}};
    g["metrics"] = metrics::aggregate(scores, out.metrics);
    return g;
  };
  nlohmann::json b = {{"emotion", nlohmann::json::object()}, {"intensity", nlohmann::json::object()},
                      {"emotion_intensity", nlohmann::json::object()},
                      {"codes", "ProbTalk3D's: emotion 0 neutral .. 7 contempt, intensity 0 level_1 .. 2 level_3"},
                      {"aggregation", "each group's sequences aggregated as the summary aggregates all of them"}};
  for (const auto& [e, scores] : by_emotion) b["emotion"][io::mead_emotions()[static_cast<size_t>(e)]] = group(e, scores);
  for (const auto& [i, scores] : by_intensity) b["intensity"][io::mead_intensities()[static_cast<size_t>(i)]] = group(i, scores);
  for (const auto& [k, scores] : by_both) {
    nlohmann::json g = group(k.first, scores);
    g.erase("code");
    b["emotion_intensity"][io::mead_emotions()[static_cast<size_t>(k.first)] + "/" +
                           io::mead_intensities()[static_cast<size_t>(k.second)]] = g;
  }
  return b;
}

}  // namespace

std::string shard_ids_sha256(const std::vector<std::string>& sorted_ids) {
  Sha256 h;
  for (const auto& id : sorted_ids) {
    const std::string line = id + "\n";
    h.update(line.data(), line.size());
  }
  return h.hex();
}

nlohmann::json eval_scored_json(const EvalScored& s) {
  nlohmann::json seqs = nlohmann::json::array();
  for (const auto& q : s.sequences) {
    nlohmann::json values = nlohmann::json::object(), pooled = nlohmann::json::object();
    for (const auto& [name, v] : q.score.values) values[name] = exact_number(v);
    for (const auto& [name, sf] : q.score.pooled) pooled[name] = {exact_number(sf.first), sf.second};
    seqs.push_back({{"id", q.id}, {"subject", q.subject}, {"condition", q.condition}, {"sample", q.sample},
                    {"frames", q.frames}, {"frames_dropped", q.frames_dropped}, {"gt_frames", q.gt_frames},
                    {"pred_frames", q.pred_frames}, {"gt_stride", q.gt_stride}, {"pred_fps", exact_number(q.pred_fps)},
                    {"pred_source", q.pred_source}, {"values", values}, {"pooled", pooled}});
  }
  nlohmann::json dtypes = nlohmann::json::array();
  for (const auto& [name, wider] : s.dtypes) dtypes.push_back({name, wider});
  nlohmann::json rates = nlohmann::json::array();
  for (double r : s.resampled_from) rates.push_back(exact_number(r));
  return {{"sequences", seqs}, {"dtypes", dtypes}, {"resampled_from", rates}, {"warnings", s.warnings},
          {"alignment_policy", s.alignment_policy}};
}

EvalScored eval_scored_from_json(const nlohmann::json& j, const std::string& file) {
  EvalScored s;
  const std::string at = "shard.scored";
  try {
    for (const auto& q : j.at("sequences")) {
      metrics::SequenceOutcome o;
      o.id = q.at("id").get<std::string>();
      o.subject = q.at("subject").get<std::string>();
      o.condition = q.at("condition").get<std::string>();
      o.sample = q.at("sample").get<int64_t>();
      o.frames = q.at("frames").get<int64_t>();
      o.frames_dropped = q.at("frames_dropped").get<int64_t>();
      o.gt_frames = q.at("gt_frames").get<int64_t>();
      o.pred_frames = q.at("pred_frames").get<int64_t>();
      o.gt_stride = q.at("gt_stride").get<int64_t>();
      o.pred_fps = exact_number_from(q.at("pred_fps"), file, at + ".sequences.pred_fps");
      o.pred_source = q.at("pred_source").get<std::string>();
      for (const auto& [name, v] : q.at("values").items())
        o.score.values[name] = exact_number_from(v, file, at + ".sequences.values." + name);
      for (const auto& [name, v] : q.at("pooled").items())
        o.score.pooled[name] = {exact_number_from(v.at(0), file, at + ".sequences.pooled." + name), v.at(1).get<int64_t>()};
      s.sequences.push_back(std::move(o));
    }
    for (const auto& d : j.at("dtypes")) s.dtypes.emplace_back(d.at(0).get<std::string>(), d.at(1).get<bool>());
    for (const auto& r : j.at("resampled_from")) s.resampled_from.insert(exact_number_from(r, file, at + ".resampled_from"));
    s.warnings = j.at("warnings").get<std::vector<std::string>>();
    s.alignment_policy = j.at("alignment_policy").get<std::string>();
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(file, at + " is malformed (" + std::string(e.what()) + ")");
  }
  return s;
}

nlohmann::json sample_groups_json(const SampleGroups& g) {
  nlohmann::json sums = nlohmann::json::object();
  for (const auto& [key, v] : g.sums)
    sums[key] = {v.diversity ? exact_number(*v.diversity) : nlohmann::json(nullptr),
                 v.diversity_probtalk3d ? exact_number(*v.diversity_probtalk3d) : nlohmann::json(nullptr),
                 exact_number(v.mee_sum), exact_number(v.ce_sum), v.frames};
  return {{"per", g.per}, {"sums", sums}};
}

SampleGroups sample_groups_from_json(const nlohmann::json& j, const std::string& file) {
  SampleGroups g;
  const std::string at = "shard.sample_groups";
  try {
    g.per = j.at("per");
    for (const auto& [key, v] : j.at("sums").items()) {
      SampleGroupSums& s = g.sums[key];
      if (!v.at(0).is_null()) s.diversity = exact_number_from(v.at(0), file, at + ".sums");
      if (!v.at(1).is_null()) s.diversity_probtalk3d = exact_number_from(v.at(1), file, at + ".sums");
      s.mee_sum = exact_number_from(v.at(2), file, at + ".sums");
      s.ce_sum = exact_number_from(v.at(3), file, at + ".sums");
      s.frames = v.at(4).get<int64_t>();
    }
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(file, at + " is malformed (" + std::string(e.what()) + ")");
  }
  return g;
}

nlohmann::json assemble_eval_result(const nlohmann::json& context, const EvalScored& scored, const std::string& command,
                                    const nlohmann::json& sample_metrics, std::vector<std::string>* notes,
                                    metrics::EvalOutcome* outcome) {
  metrics::EvalOutcome out;
  out.sequences = scored.sequences;
  out.metrics = context.at("metrics").get<std::vector<std::string>>();
  if (!out.sequences.empty()) {
    std::vector<metrics::SequenceScore> scores;
    scores.reserve(out.sequences.size());
    for (const auto& q : out.sequences) scores.push_back(q.score);
    out.summary = metrics::aggregate(scores, out.metrics);  // the engine's aggregation, in file order
  }
  out.alignment_policy = scored.alignment_policy;
  out.warnings = scored.warnings;

  reports::Provenance prov;
  prov.command = command;
  prov.data = context.at("data");
  prov.pred = context.at("pred");
  add_scored_pred_fields(prov.pred, context, scored, out, notes);
  prov.regions = context.at("regions");
  prov.lip_source = context.at("lip_source");
  prov.metric_region = context.at("metric_region").get<std::map<std::string, std::string>>();

  nlohmann::json j = reports::result_json(out, prov);
  j["missing"] = context.at("missing");
  j["unmatched"] = context.at("unmatched");
  nlohmann::json coverage = context.at("coverage");
  coverage["scored"] = out.sequences.size();
  coverage["missing"] = context.at("missing").size();
  coverage["unmatched"] = context.at("unmatched").size();
  j["coverage"] = coverage;
  if (context.at("data").value("layout", std::string()) == "3dmead" && !out.sequences.empty()) j["breakdown"] = mead_breakdown(out);
  if (!context.at("prediction_provenance").is_null()) j["prediction_provenance"] = context.at("prediction_provenance");
  if (!sample_metrics.is_null()) j["sample_metrics"] = sample_metrics;
  if (!context.at("region_files").is_null()) j["region_files"] = context.at("region_files");
  if (!context.at("protocol").is_null()) {
    nlohmann::json block = context.at("protocol");
    add_scored_protocol_fields(block, context, out);
    j["protocol"] = std::move(block);
  }
  std::vector<std::string> warnings = context.at("warnings_before").get<std::vector<std::string>>();
  warnings.insert(warnings.end(), out.warnings.begin(), out.warnings.end());
  for (const auto& w : context.at("warnings_after")) warnings.push_back(w.get<std::string>());
  j["warnings"] = warnings;
  add_as_printed(j);  // metrics.<name>.as_printed with a protocol (pipeline/printed_scale.hpp)
  if (outcome) *outcome = std::move(out);
  return j;
}

}  // namespace lipbench::pipeline
