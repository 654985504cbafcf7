#include "pipeline/merge_leaderboard.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include "core/error.hpp"
#include "core/version.hpp"
#include "pipeline/shard_records.hpp"

namespace lipbench::pipeline {
namespace {

using nlohmann::json;

/// A summary value that survives JSON: a finite number as itself, else "nan", "inf", "-inf".
json exact(double v) {
  if (std::isfinite(v)) return v;
  return std::isnan(v) ? "nan" : v > 0 ? "inf" : "-inf";
}

double from_exact(const json& v, const std::string& file, const std::string& field) {
  if (v.is_number()) return v.get<double>();
  if (v == "nan") return std::nan("");
  if (v == "inf") return HUGE_VAL;
  if (v == "-inf") return -HUGE_VAL;
  throw FormatError(file, field + ": not a number");
}

}  // namespace

std::string leaderboard_shard_name(const Shard& s) {
  char b[64];
  std::snprintf(b, sizeof b, "leaderboard.shard-%04d-of-%04d.json", s.index, s.count);
  return b;
}

bool is_leaderboard_shard(const json& j) {
  return j.is_object() && j.contains("format") && j["format"] == kLeaderboardShardFormat;
}

json leaderboard_shard_json(const LeaderboardRequest& r, const std::vector<std::string>& ids,
                            const std::vector<std::string>& names, const std::vector<LeaderboardRow>& rows) {
  const EvalRequest& p = r.predictions;
  json models = json::array();
  for (const auto& [name, path] : r.models) models.push_back({name, path});
  const json settings = {{"data", r.data}, {"split", r.split}, {"metrics", r.metrics}, {"work", r.work},
                         {"methods", ids}, {"names", names}, {"models", models}, {"as_printed", r.as_printed},
                         {"protocol", p.protocol}, {"protocol_force", p.protocol_force}, {"condition", p.condition},
                         {"data_fps", p.data_fps}, {"pred_fps", p.pred_fps}, {"pred_fps_given", p.pred_fps_given},
                         {"pred_units", p.pred_units}, {"pred_offsets", p.pred_offsets},
                         {"no_sanity_checks", p.no_sanity_checks}, {"require_complete", p.require_complete}};
  json by_id = json::object();
  std::vector<std::string> mine;
  for (const LeaderboardRow& row : rows) {
    size_t i = 0;
    while (i < names.size() && names[i] != row.name) ++i;
    json summary = json::object();
    for (const auto& [m, v] : row.summary) summary[m] = exact(v);
    by_id[ids.at(i)] = {{"name", row.name}, {"summary", summary}, {"sequences", row.sequences}, {"metrics", row.metrics},
                        {"method", row.method}, {"result", row.result}};
    mine.push_back(ids.at(i));
  }
  std::sort(mine.begin(), mine.end());
  return {{"format", kLeaderboardShardFormat},
          {"lipbench", {{"version", kVersion}, {"command", r.command_line}}},
          {"settings", settings},
          {"rows", by_id},
          {"shard", {{"kind", "leaderboard"}, {"index", r.shard ? r.shard->index : 1}, {"count", r.shard ? r.shard->count : 1},
                     {"unit", "method"}, {"methods", mine}}}};
}

LeaderboardFiles merge_leaderboard_files(const std::vector<std::pair<std::string, json>>& inputs, const std::string& command_line) {
  for (const auto& [file, j] : inputs)
    if (!is_leaderboard_shard(j))
      throw FormatError(file, std::string("format: not the result of a leaderboard shard (\"") + kLeaderboardShardFormat + "\")");
  const std::vector<ShardInput> shards = checked_shards(inputs, "leaderboard", leaderboard_shard_name);
  require_same_settings(shards, {"/shard", "/rows", "/lipbench/command"});
  const json& first = *shards.front().json;
  const json& settings = first.contains("settings") ? first["settings"] : json();
  if (!settings.is_object() || !settings.contains("methods") || !settings["methods"].is_array())
    throw FormatError(shards.front().file, "settings.methods: missing or not a list");
  std::vector<std::string> ids;
  for (const json& m : settings["methods"]) {
    if (!m.is_string()) throw FormatError(shards.front().file, "settings.methods: holds a non-string");
    ids.push_back(m.get<std::string>());
  }
  std::map<std::string, std::pair<const json*, std::string>> row_of;  // id → (row, file)
  for (const ShardInput& s : shards) {
    std::set<std::string> want;
    for (size_t i : shard_select(ids, s.shard, s.file + " methods")) want.insert(ids[i]);
    const json& has_j = (*s.json)["shard"].contains("methods") ? (*s.json)["shard"]["methods"] : json();
    std::set<std::string> has;
    if (has_j.is_array())
      for (const json& m : has_j)
        if (m.is_string()) has.insert(m.get<std::string>());
    if (!has_j.is_array() || has != want)
      throw FormatError(s.file, "shard.methods: not shard " + s.shard.text() + "'s share of the sorted method ids");
    if (!s.json->contains("rows") || !(*s.json)["rows"].is_object()) throw FormatError(s.file, "rows: missing or not an object");
    const json& rows = (*s.json)["rows"];  // the shard's own (the rows are kept by address)
    for (const auto& [id, row] : rows.items()) {
      if (auto it = row_of.find(id); it != row_of.end())
        throw FormatError(s.file, "rows." + id + ": also in " + it->second.second + " (the shards overlap)");
      if (!want.count(id)) throw FormatError(s.file, "rows." + id + ": not one of this shard's methods");
      row_of.emplace(id, std::make_pair(&row, s.file));
    }
    for (const std::string& id : want)
      if (!rows.contains(id)) throw FormatError(s.file, "rows." + id + ": missing (the shard's method)");
  }
  std::vector<LeaderboardRow> rows;
  for (const std::string& id : ids) {
    const auto& [row, file] = row_of.at(id);
    const std::string field = "rows." + id;
    for (const char* key : {"name", "summary", "sequences", "metrics", "method", "result"})
      if (!row->contains(key)) throw FormatError(file, field + "." + key + ": missing");
    LeaderboardRow r;
    r.name = (*row)["name"].get<std::string>();
    for (const auto& [m, v] : (*row)["summary"].items()) r.summary[m] = from_exact(v, file, field + ".summary." + m);
    r.sequences = (*row)["sequences"].get<std::set<std::string>>();
    r.metrics = (*row)["metrics"].get<std::vector<std::string>>();
    r.method = (*row)["method"];
    r.result = (*row)["result"];
    rows.push_back(std::move(r));
  }
  return leaderboard_files(rows, settings.value("data", ""), settings.value("split", ""),
                           command_line.empty() ? first["lipbench"].value("command", "") : command_line,
                           settings.value("as_printed", false));
}

json merge_leaderboards(const std::vector<std::pair<std::string, json>>& shards, const std::string& command_line) {
  return json::parse(merge_leaderboard_files(shards, command_line).json);
}

}  // namespace lipbench::pipeline
