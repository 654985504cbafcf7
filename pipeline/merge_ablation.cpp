#include "pipeline/merge_ablation.hpp"

#include <cstdio>
#include <map>
#include <set>

#include "core/error.hpp"
#include "pipeline/shard_records.hpp"

namespace lipbench::pipeline {
namespace {

using nlohmann::json;

}  // namespace

std::string ablation_shard_name(const Shard& s) {
  char b[64];
  std::snprintf(b, sizeof b, "ablation.shard-%04d-of-%04d.json", s.index, s.count);
  return b;
}

bool is_ablation_shard(const json& j) {
  return j.is_object() && j.contains("format") && j["format"] == kAblationShardFormat;
}

reports::AblationFiles merge_ablation_files(const std::vector<std::pair<std::string, json>>& inputs,
                                            const std::string& command_line) {
  for (const auto& [file, j] : inputs)
    if (!is_ablation_shard(j))
      throw FormatError(file, std::string("format: not the result of an ablate shard (\"") + kAblationShardFormat + "\")");
  const std::vector<ShardInput> shards = checked_shards(inputs, "ablate", ablation_shard_name);
  require_same_settings(shards, {"/shard", "/results", "/provenance/lipbench/command"});
  const json& first = *shards.front().json;
  for (const char* key : {"kind", "jobs", "provenance"})
    if (!first.contains(key)) throw FormatError(shards.front().file, std::string(key) + ": missing");
  if (!first["kind"].is_string()) throw FormatError(shards.front().file, "kind: not a string");

  // The jobs of the sweep in run order, and each shard's share of their sorted ids.
  std::vector<std::string> ids, rows;
  std::map<std::string, std::vector<std::string>> rows_of;
  for (const json& j : first["jobs"]) {
    if (!j.is_object() || !j.contains("id") || !j["id"].is_string() || !j.contains("rows") || !j["rows"].is_array())
      throw FormatError(shards.front().file, "jobs: an entry without a string id and a list of rows");
    ids.push_back(j["id"].get<std::string>());
    for (const json& r : j["rows"]) {
      if (!r.is_string()) throw FormatError(shards.front().file, "jobs: a row that is not a string");
      rows.push_back(r.get<std::string>());
      rows_of[ids.back()].push_back(rows.back());
    }
  }
  std::map<std::string, std::string> given_by;  // variant key → the shard that gives it
  for (const ShardInput& s : shards) {
    std::set<std::string> want;
    for (size_t i : shard_select(ids, s.shard, s.file + " jobs")) want.insert(ids[i]);
    const json& jobs = (*s.json)["shard"].contains("jobs") ? (*s.json)["shard"]["jobs"] : json();
    std::set<std::string> has;
    if (jobs.is_array())
      for (const json& j : jobs)
        if (j.is_string()) has.insert(j.get<std::string>());
    if (!jobs.is_array() || has != want)
      throw FormatError(s.file, "shard.jobs: not shard " + s.shard.text() + "'s share of the sweep's sorted job ids");
    const json& res = s.json->contains("results") ? (*s.json)["results"] : json();
    if (!res.is_object()) throw FormatError(s.file, "results: missing or not an object");
    std::set<std::string> keys;
    for (const std::string& job : want)
      for (const std::string& k : rows_of[job]) keys.insert(k);
    for (const auto& [k, v] : res.items()) {
      if (auto [it, fresh] = given_by.emplace(k, s.file); !fresh)
        throw FormatError(s.file, "results." + k + ": also in " + it->second + " (the shards overlap)");
      if (!keys.count(k)) throw FormatError(s.file, "results." + k + ": not a row of this shard's jobs");
    }
    for (const std::string& k : keys)
      if (!res.contains(k)) throw FormatError(s.file, "results." + k + ": missing (the shard's job gives this row)");
  }
  // The rows in the order the unsharded sweep runs them, each from the shard that holds it.
  std::vector<json> results;
  std::map<std::string, const json*> by_file;
  for (const ShardInput& s : shards) by_file[s.file] = s.json;
  for (const std::string& k : rows) results.push_back((*by_file.at(given_by.at(k)))["results"][k]);
  json provenance = first["provenance"];
  if (!command_line.empty()) provenance["lipbench"]["command"] = command_line;
  return reports::ablation_table_files(first["kind"].get<std::string>(), results, provenance);
}

json merge_ablation_results(const std::vector<std::pair<std::string, json>>& shards, const std::string& command_line) {
  return json::parse(merge_ablation_files(shards, command_line).json);
}

}  // namespace lipbench::pipeline
