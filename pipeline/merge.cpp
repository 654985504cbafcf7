#include "pipeline/merge.hpp"

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>

#include "core/error.hpp"
#include "core/version.hpp"
#include "io/json_file.hpp"
#include "pipeline/eval_result.hpp"
#include "pipeline/merge_runs.hpp"
#include "pipeline/protocols.hpp"
#include "pipeline/sample_metrics.hpp"
#include "pipeline/shard.hpp"

namespace lipbench::pipeline {
namespace {

bool is_eval_shard(const nlohmann::json& j) {
  return j.is_object() && j.contains("shard") && j["shard"].is_object() && j["shard"].value("format", "") == kEvalShardFormat;
}

/// The shard records of `run --shard` (pipeline/merge_runs.hpp) into the unsharded run.json, which
/// `merge --json` writes as run writes it (dump(2) + "\n").
MergeOutcome merge_run_shards(const std::vector<MergeInput>& inputs, const std::string& command) {
  std::vector<std::pair<std::string, nlohmann::json>> shards;
  for (const auto& in : inputs) shards.emplace_back(in.file, in.json);
  MergeOutcome m;
  m.json = merge_run_records(shards, command);
  return m;
}

/// One kind of result `merge` knows: how to recognise one, and how to merge several.
struct MergeKind {
  const char* name;
  bool (*recognises)(const nlohmann::json&);
  MergeOutcome (*merge)(const std::vector<MergeInput>&, const std::string& command);
};

/// The kinds of result `lipbench merge` combines, tried in this order on the first input; every
/// other input must be of the same kind (else exit 2 naming the file). A new kind is one entry:
/// - its recognizer, `bool is_x(const nlohmann::json&)`: a look at the JSON's own format key
///   (never at the file name), true only for that kind's shard results;
/// - its merge, `MergeOutcome merge_x(const std::vector<MergeInput>&, const std::string& command)`,
///   in a file of its own, declared in merge.hpp: it checks the shards (InputError(file,
///   "field: ...") for each refusal) and returns the merged JSON in MergeOutcome::json, which
///   `lipbench merge --json` and `lipbench.merge` write; `eval` and `method` stay empty for kinds
///   without eval tables. E.g. {"run record", is_run_record, merge_run_records},
///   {"ablation result", is_ablation_result, merge_ablation_results},
///   {"leaderboard", is_leaderboard, merge_leaderboards}.
const MergeKind kMergeKinds[] = {
    {"eval shard", is_eval_shard, merge_eval_shards},
    {"run record", is_run_shard_record, merge_run_shards},
};

std::string kinds_text() {
  std::string s;
  for (const auto& k : kMergeKinds) s += (s.empty() ? "" : ", ") + std::string(k.name) + "s";
  return s;
}

/// The first place where `a` and `b` differ, as a dotted path under `prefix` ("pred.units"), or
/// "" when they are equal.
std::string first_difference(const nlohmann::json& a, const nlohmann::json& b, const std::string& prefix) {
  if (a == b) return "";
  if (a.is_object() && b.is_object()) {
    std::set<std::string> keys;
    for (const auto& [k, v] : a.items()) keys.insert(k);
    for (const auto& [k, v] : b.items()) keys.insert(k);
    for (const auto& k : keys) {
      if (!a.contains(k) || !b.contains(k)) return prefix + "." + k;
      const std::string d = first_difference(a[k], b[k], prefix + "." + k);
      if (!d.empty()) return d;
    }
  }
  return prefix;
}

std::string short_text(const nlohmann::json& j) {
  std::string s = j.is_string() ? j.get<std::string>() : j.dump();
  if (s.size() > 80) s = s.substr(0, 77) + "...";
  return s;
}

const nlohmann::json& member(const MergeInput& in, const nlohmann::json& j, const std::string& key, const std::string& field) {
  if (!j.is_object() || !j.contains(key)) throw FormatError(in.file, field + ": missing (not a shard result of this lipbench)");
  return j[key];
}

/// A block of the context without the absolute paths, which depend on the folder a shard ran in.
nlohmann::json without_abs_path(nlohmann::json j) {
  if (j.is_object()) j.erase("abs_path");
  return j;
}

}  // namespace

std::vector<MergeInput> read_merge_inputs(const std::vector<std::string>& files) {
  std::vector<MergeInput> in;
  for (const auto& f : files) in.push_back({f, io::read_json_file(f)});
  return in;
}

MergeOutcome merge_results(const std::vector<MergeInput>& inputs, const std::string& command) {
  if (inputs.empty()) throw InputError(InputName("merge inputs"), "no result to merge");
  for (const auto& kind : kMergeKinds) {
    if (!kind.recognises(inputs.front().json)) continue;
    for (const auto& in : inputs)
      if (!kind.recognises(in.json))
        throw InputError(in.file, "shard: not an " + std::string(kind.name) + " result like " + inputs.front().file +
                                      " (merge takes results of one kind)");
    MergeOutcome m = kind.merge(inputs, command);
    m.kind = kind.name;
    return m;
  }
  const MergeInput& in = inputs.front();
  const std::string why = in.json.is_object() && in.json.contains("shard")
                              ? "shard: a shard block of a kind this lipbench does not merge (format " +
                                    short_text(in.json["shard"].is_object() ? in.json["shard"].value("format", nlohmann::json("?"))
                                                                            : in.json["shard"]) + ")"
                              : "shard: missing: not a shard result (merge takes " + kinds_text() +
                                    ", e.g. the JSONs of eval with " + option_ref("shard") + " K/N)";
  throw InputError(in.file, why);
}

MergeOutcome merge_eval_shards(const std::vector<MergeInput>& inputs, const std::string& command) {
  struct Part {
    const MergeInput* in;
    const nlohmann::json* shard;
    const nlohmann::json* context;
    int index = 0;
  };
  std::vector<Part> parts;
  for (const auto& in : inputs) {
    if (!is_eval_shard(in.json)) throw InputError(in.file, "shard: missing: not the result of an eval with " + option_ref("shard") + " K/N");
    const nlohmann::json& s = in.json["shard"];
    for (const char* key : {"index", "count", "ids", "ids_sha256", "shard_ids", "files", "first_file", "context", "scored"})
      member(in, s, key, std::string("shard.") + key);
    if (!s["index"].is_number_integer() || !s["count"].is_number_integer() || !s["context"].is_object() ||
        !s["shard_ids"].is_array())
      throw FormatError(in.file, "shard: malformed (index, count, context or shard_ids of the wrong type)");
    parts.push_back({&in, &s, &s["context"], s["index"].get<int>()});
  }
  // Every shard against the first given: the same lipbench, job, settings and inputs.
  const Part& ref = parts.front();
  const std::string ref_version = short_text(member(*ref.in, ref.in->json, "lipbench", "lipbench").value("version", nlohmann::json("?")));
  for (const Part& p : parts) {
    const MergeInput& in = *p.in;
    const std::string version = short_text(member(in, in.json, "lipbench", "lipbench").value("version", nlohmann::json("?")));
    if (version != kVersion)
      throw InputError(in.file, "lipbench.version: " + version + ", but this lipbench is " + kVersion +
                                    " (merge shards with the lipbench that made them)");
    if (version != ref_version)
      throw InputError(in.file, "lipbench.version: " + version + ", but " + ref.in->file + " has " + ref_version);
    const auto same = [&](const nlohmann::json& a, const nlohmann::json& b, const std::string& field, const std::string& what) {
      const std::string d = first_difference(a, b, field);
      if (!d.empty())
        throw InputError(in.file, d + ": not as in " + ref.in->file + " (" + what + "); the shards of one job must agree");
    };
    if ((*p.shard)["count"] != (*ref.shard)["count"])
      throw InputError(in.file, "shard.count: " + short_text((*p.shard)["count"]) + " shards, but " + ref.in->file + " is of " +
                                    short_text((*ref.shard)["count"]));
    const nlohmann::json& c = *p.context;
    const nlohmann::json& rc = *ref.context;
    same(without_abs_path(member(in, c, "data", "data")), without_abs_path(member(*ref.in, rc, "data", "data")), "data",
         "the data (path, layout, rate or manifest hash of the whole job)");
    for (const char* key : {"protocol", "metrics", "regions", "metric_region", "lip_source", "region_files"})
      same(member(in, c, key, std::string("shard.context.") + key), member(*ref.in, rc, key, key), key, key);
    same(without_abs_path(member(in, c, "pred", "pred")), without_abs_path(rc.at("pred")), "pred", "the prediction settings");
    const nlohmann::json& record = member(in, c, "prediction_provenance", "prediction_provenance");
    const nlohmann::json& ref_record = rc.at("prediction_provenance");
    const nlohmann::json model = record.is_object() ? record.value("model_sha256", nlohmann::json(nullptr)) : nlohmann::json(nullptr);
    const nlohmann::json ref_model = ref_record.is_object() ? ref_record.value("model_sha256", nlohmann::json(nullptr)) : nlohmann::json(nullptr);
    if (model != ref_model)
      throw InputError(in.file, "prediction_provenance.model_sha256: " + short_text(model) + ", but " + ref.in->file + " has " +
                                    short_text(ref_model) + " (predictions of another model)");
    same(record, ref_record, "prediction_provenance", "the model record");
    nlohmann::json rest = c, ref_rest = rc;
    for (const char* key : {"data", "pred"}) {
      rest[key] = without_abs_path(rest[key]);
      ref_rest[key] = without_abs_path(ref_rest[key]);
    }
    same(rest, ref_rest, "shard.context", "the job's context");
    same((*p.shard)["ids"], (*ref.shard)["ids"], "shard.ids", "the number of the job's sequence ids");
    same((*p.shard)["ids_sha256"], (*ref.shard)["ids_sha256"], "shard.ids_sha256", "the hash of the job's sequence ids");
    same((*p.shard)["files"], (*ref.shard)["files"], "shard.files", "the number of the job's prediction files");
  }
  // Each shard once, all of them.
  const int count = (*ref.shard)["count"].get<int>();
  std::map<int, const Part*> by_index;
  for (const Part& p : parts) {
    if (p.index < 1 || p.index > count)
      throw FormatError(p.in->file, "shard.index: " + std::to_string(p.index) + " is outside 1.." + std::to_string(count));
    auto [it, fresh] = by_index.emplace(p.index, &p);
    if (!fresh)
      throw InputError(p.in->file, "shard.index: shard " + std::to_string(p.index) + "/" + std::to_string(count) +
                                       " is also " + it->second->in->file + " (the shards overlap)");
  }
  for (int k = 1; k <= count; ++k)
    if (!by_index.count(k)) {
      std::string given;
      for (const auto& [i, p] : by_index) given += (given.empty() ? "" : ", ") + std::to_string(i);
      throw InputError(ref.in->file, "shard.index: shard " + std::to_string(k) + "/" + std::to_string(count) +
                                         " is missing (given: " + given + "); merge needs all " + std::to_string(count));
    }
  // Every id of the job in exactly one shard, and each shard's files where the job has them.
  std::map<std::string, const Part*> owner;
  EvalScored merged;
  SampleGroups groups;  // the sample metrics' groups, when the job has them
  size_t next_file = 0;
  for (const auto& [k, p] : by_index) {
    const MergeInput& in = *p->in;
    for (const auto& id_json : (*p->shard)["shard_ids"]) {
      const std::string id = id_json.get<std::string>();
      auto [it, fresh] = owner.emplace(id, p);
      if (!fresh)
        throw InputError(in.file, "shard.shard_ids: sequence '" + id + "' is also in " + it->second->in->file +
                                      " (the shards overlap)");
    }
    EvalScored s = eval_scored_from_json((*p->shard)["scored"], in.file);
    if (!s.sequences.empty()) {
      const nlohmann::json& first = (*p->shard)["first_file"];
      if (!first.is_number_unsigned() || first.get<size_t>() != next_file)
        throw InputError(in.file, "shard.first_file: " + short_text(first) + ", expected " + std::to_string(next_file) +
                                      " after the shards before it (a sequence is missing or overlaps)");
      if (merged.alignment_policy.empty()) merged.alignment_policy = s.alignment_policy;
    }
    next_file += s.sequences.size();
    for (auto& q : s.sequences) {
      if (!owner.count(q.id) || owner[q.id] != p)
        throw InputError(in.file, "shard.scored: sequence '" + q.id + "' is not in its shard_ids");
      merged.sequences.push_back(std::move(q));
    }
    merged.dtypes.insert(merged.dtypes.end(), s.dtypes.begin(), s.dtypes.end());
    merged.resampled_from.insert(s.resampled_from.begin(), s.resampled_from.end());
    merged.warnings.insert(merged.warnings.end(), s.warnings.begin(), s.warnings.end());
    if (!ref.context->at("sample_metrics").is_null()) {
      SampleGroups g = sample_groups_from_json(member(in, *p->shard, "sample_groups", "shard.sample_groups"), in.file);
      for (auto& [key, v] : g.sums) {
        if (groups.sums.count(key))
          throw InputError(in.file, "shard.sample_groups: group '" + key + "' is also in another shard (the shards overlap)");
        groups.sums[key] = v;
      }
      for (auto& [key, v] : g.per.items()) groups.per[key] = v;
    }
  }
  std::vector<std::string> ids;
  for (const auto& [id, p] : owner) ids.push_back(id);  // sorted (std::map)
  if (ids.size() != (*ref.shard)["ids"].get<size_t>() || shard_ids_sha256(ids) != (*ref.shard)["ids_sha256"].get<std::string>())
    throw InputError(ref.in->file, "shard.shard_ids: the shards hold " + std::to_string(ids.size()) + " sequence ids, not the job's " +
                                       short_text((*ref.shard)["ids"]) + " (a sequence is missing)");
  if (next_file != (*ref.shard)["files"].get<size_t>())
    throw InputError(ref.in->file, "shard.files: the shards hold " + std::to_string(next_file) + " scored files, not the job's " +
                                       short_text((*ref.shard)["files"]) + " (a sequence is missing)");

  MergeOutcome m;
  metrics::EvalOutcome out;
  try {
    nlohmann::json sample_json;
    if (const nlohmann::json& sm = ref.context->at("sample_metrics"); !sm.is_null()) {
      const nlohmann::json& protocol = ref.context->at("protocol");
      sample_json = sample_metrics_block(sm.at("names").get<std::vector<std::string>>(), groups, sm.at("by_sample").get<bool>(),
                                         sm.at("region"),
                                         protocol.is_null() ? nullptr : &protocol_preset(protocol.at("name").get<std::string>()));
    }
    m.json = assemble_eval_result(*ref.context, merged, command, sample_json, &m.notes, &out);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(ref.in->file, "shard.context: malformed (" + std::string(e.what()) + ")");
  }
  m.warnings = m.json["warnings"].get<std::vector<std::string>>();
  const std::string pred = ref.context->at("pred").value("path", "");
  m.method = std::filesystem::path(pred).filename().string();
  if (m.method.empty()) m.method = std::filesystem::path(pred).parent_path().filename().string();
  m.notes.push_back("merged " + std::to_string(count) + " eval shards: " + std::to_string(out.sequences.size()) + " scored files of " +
                    std::to_string(ids.size()) + " sequence ids");
  m.eval = std::move(out);
  return m;
}

}  // namespace lipbench::pipeline
