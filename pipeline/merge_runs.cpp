#include "pipeline/merge_runs.hpp"

#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

#include "core/error.hpp"
#include "pipeline/run_provenance.hpp"
#include "pipeline/shard_records.hpp"

namespace lipbench::pipeline {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::vector<std::string> string_list(const ShardInput& s, const char* key) {
  const json& v = (*s.json)["shard"].contains(key) ? (*s.json)["shard"][key] : json();
  if (!v.is_array()) throw FormatError(s.file, std::string("shard.") + key + ": missing or not a list");
  std::vector<std::string> out;
  for (const json& e : v) {
    if (!e.is_string()) throw FormatError(s.file, std::string("shard.") + key + ": holds a non-string");
    out.push_back(e.get<std::string>());
  }
  return out;
}

size_t count_of(const ShardInput& s, const char* key) {
  const json& v = (*s.json)["shard"].contains(key) ? (*s.json)["shard"][key] : json();
  if (!v.is_number_unsigned()) throw FormatError(s.file, std::string("shard.") + key + ": missing or not a count");
  return v.get<size_t>();
}

}  // namespace

std::string run_shard_record_name(const Shard& s) {
  char b[64];
  std::snprintf(b, sizeof b, "run.shard-%04d-of-%04d.json", s.index, s.count);
  return b;
}

bool is_run_shard_record(const json& j) {
  return j.is_object() && j.contains("format") && j["format"] == kRunRecordFormat && j.contains("shard") &&
         j["shard"].is_object() && j["shard"].contains("kind") && j["shard"]["kind"] == "run";
}

bool is_run_shard_record_name(const std::string& name) {
  int k = 0, n = 0, used = 0;
  return std::sscanf(name.c_str(), "run.shard-%d-of-%d.json%n", &k, &n, &used) == 2 &&
         static_cast<size_t>(used) == name.size();
}

json merge_run_records(const std::vector<std::pair<std::string, json>>& inputs, const std::string& command_line) {
  for (const auto& [file, j] : inputs)
    if (!j.is_object() || !j.contains("format") || j["format"] != kRunRecordFormat)
      throw FormatError(file, std::string("format: not a lipbench run record (\"") + kRunRecordFormat + "\")");
  const std::vector<ShardInput> shards = checked_shards(inputs, "run", run_shard_record_name);
  const bool counts_files = (*shards.front().json).contains(json::json_pointer("/conditions/files"));
  require_same_settings(shards, {"/lipbench/command", "/shard", "/inputs/sequences", "/conditions/files"});
  for (const ShardInput& s : shards)
    if (s.json->contains(json::json_pointer("/conditions/files")) != counts_files)
      throw FormatError(s.file, "conditions.files: present in one shard record and not in another");

  // The sequences: each once, together the whole split, each shard exactly its share of it.
  const size_t total = count_of(shards.front(), "split_sequences");
  const size_t total_files = count_of(shards.front(), "split_files");
  std::map<std::string, std::string> owner;  // sequence id → the record that lists it
  std::map<std::string, std::string> file_owner;
  std::vector<std::vector<std::string>> ids_of;
  size_t files = 0;
  for (const ShardInput& s : shards) {
    if (count_of(s, "split_sequences") != total)
      throw FormatError(s.file, "shard.split_sequences: " + std::to_string(count_of(s, "split_sequences")) + ", but " +
                                    shards.front().file + "'s split has " + std::to_string(total));
    if (count_of(s, "split_files") != total_files)
      throw FormatError(s.file, "shard.split_files: " + std::to_string(count_of(s, "split_files")) + ", but " +
                                    shards.front().file + "'s split has " + std::to_string(total_files));
    std::vector<std::string> ids = string_list(s, "sequences");
    for (const std::string& id : ids)
      if (auto [it, fresh] = owner.emplace(id, s.file); !fresh)
        throw FormatError(s.file, "shard.sequences: " + id + " is also in " + it->second + " (the shards overlap)");
    const json& seqs = (*s.json)["inputs"]["sequences"];
    if (!seqs.is_number_unsigned() || seqs.get<size_t>() != ids.size())
      throw FormatError(s.file, "inputs.sequences: is not the number of shard.sequences (" + std::to_string(ids.size()) + ")");
    const std::vector<std::string> names = string_list(s, "files");
    for (const std::string& f : names)
      if (auto [it, fresh] = file_owner.emplace(f, s.file); !fresh)
        throw FormatError(s.file, "shard.files: " + f + " is also in " + it->second + " (the shards overlap)");
    if (counts_files && (*s.json)["conditions"]["files"] != names.size())
      throw FormatError(s.file, "conditions.files: is not the number of shard.files (" + std::to_string(names.size()) + ")");
    files += names.size();
    ids_of.push_back(std::move(ids));
  }
  if (owner.size() != total)
    throw FormatError(shards.back().file, "shard.split_sequences: the shards hold " + std::to_string(owner.size()) +
                                              " sequences, the split " + std::to_string(total));
  if (files != total_files)
    throw FormatError(shards.back().file, "shard.split_files: the shards hold " + std::to_string(files) +
                                              " files, the split " + std::to_string(total_files));
  std::vector<std::string> all;
  for (const auto& [id, f] : owner) all.push_back(id);  // sorted by bytes, as shard_select sorts
  for (size_t i = 0; i < shards.size(); ++i) {
    const auto [b, e] = shard_range(all.size(), shards[i].shard);
    std::set<std::string> want(all.begin() + static_cast<std::ptrdiff_t>(b), all.begin() + static_cast<std::ptrdiff_t>(e));
    if (std::set<std::string>(ids_of[i].begin(), ids_of[i].end()) != want)
      throw FormatError(shards[i].file, "shard.sequences: not shard " + shards[i].shard.text() +
                                            "'s share of the split's sorted sequence ids");
  }

  // The folders the records are in hold exactly the shards' predictions (no file of another run
  // beside them, none lost), so that an eval of the folder scores what the unsharded run wrote.
  std::map<fs::path, std::vector<const ShardInput*>> folders;
  for (const ShardInput& s : shards) folders[fs::path(s.file).parent_path()].push_back(&s);
  for (const auto& [dir, in] : folders) {
    std::error_code ec;
    const fs::path d = dir.empty() ? fs::path(".") : dir;
    if (!fs::is_directory(d, ec)) continue;
    std::set<std::string> here;
    for (fs::directory_iterator it(d, ec), end; !ec && it != end; it.increment(ec))
      if (it->path().extension() == ".npy") here.insert(it->path().filename().string());
    if (ec) continue;
    for (const ShardInput* s : in)
      for (const std::string& f : string_list(*s, "files"))
        if (!here.count(f))
          throw FormatError(s->file, "shard.files: " + (d / f).string() + " is missing (re-run shard " + s->shard.text() + ")");
    for (const std::string& f : here)
      if (!file_owner.count(f))
        throw FormatError(in.front()->file, "shard.files: " + (d / f).string() + " was written by none of the shards given");
  }

  json out = *shards.front().json;
  out.erase("shard");
  out["inputs"]["sequences"] = total;
  if (counts_files) out["conditions"]["files"] = total_files;
  if (!command_line.empty()) out["lipbench"]["command"] = command_line;
  return out;
}

}  // namespace lipbench::pipeline
