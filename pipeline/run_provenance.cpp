#include "pipeline/run_provenance.hpp"

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "core/error.hpp"
#include "core/file_hash.hpp"
#include "core/version.hpp"

namespace lipbench::pipeline {
namespace fs = std::filesystem;

namespace {

/// Whether the model's config (safetensors metadata "config", a JSON object) has a first_token key.
bool config_states_first_token(const std::map<std::string, std::string>& meta) {
  auto it = meta.find("config");
  if (it == meta.end()) return false;
  nlohmann::json c = nlohmann::json::parse(it->second, nullptr, /*allow_exceptions=*/false);
  return c.is_object() && c.contains("first_token");
}

}  // namespace

nlohmann::json run_record(const RunRecordRequest& r) {
  nlohmann::json j;
  j["format"] = kRunRecordFormat;
  j["lipbench"] = {{"version", kVersion}, {"command", r.command_line}};
  const std::string sha256 = r.model_sha256.valid() ? r.model_sha256.get() : sha256_file_cached(r.model);
  if (r.arch != "imitator") {  // first_token is a setting of the Imitator code only
    j["model"] = {{"path", r.model}, {"sha256", sha256}, {"first_token", "n/a"},
                  {"first_token_source", "not an Imitator model (" + r.arch + ")"}};
    j["style"] = r.style;
    j["inputs"] = r.inputs;
    return j;
  }
  j["model"] = {{"path", r.model},
                {"sha256", sha256},
                {"first_token", r.first_token},
                // A config without the key loads as "zeros" (runner/config.hpp): say so, since a
                // file exported before the key existed may have been meant for the other version.
                {"first_token_source", !r.first_token_source.empty()        ? r.first_token_source
                                       : config_states_first_token(r.model_metadata) ? "model config"
                                                                            : "default (the model config has no first_token)"}};
  j["style"] = r.style;
  j["inputs"] = r.inputs;
  return j;
}

std::string run_record_path(const std::string& out, bool folder) {
  if (folder) return (fs::path(out) / "run.json").string();
  return out + ".run.json";
}

namespace {

/// The record at `path` (a run.json or a sidecar): the whole JSON when it is a lipbench run record,
/// nullopt when there is no file or it is another tool's (then a note, if `notes`).
std::optional<nlohmann::json> read_run_record(const std::string& path, std::vector<std::string>* notes) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return std::nullopt;
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  nlohmann::json j = nlohmann::json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
  // Another tool's run.json in a prediction folder is none of our business: note it and go on.
  if (!in || !j.is_object() || !j.contains("format") || j["format"] != kRunRecordFormat) {
    if (notes) notes->push_back("note: " + path + " is not a lipbench run record (no \"format\": \"" + kRunRecordFormat +
                                "\"); the predictions' provenance is unknown");
    return std::nullopt;
  }
  const auto& m = j.contains("model") ? j["model"] : nlohmann::json();
  for (const char* key : {"path", "sha256", "first_token"})
    if (!m.is_object() || !m.contains(key) || !m[key].is_string())
      throw FormatError(path, std::string("run record without a string model.") + key);
  return j;
}

/// The model part as result JSONs carry it.
nlohmann::json model_part(const nlohmann::json& rec, const std::string& path) {
  const auto& m = rec["model"];
  return nlohmann::json{{"first_token", m["first_token"]},
                        {"model_sha256", m["sha256"]},
                        {"model", m["path"]},
                        {"record", path}};
}

}  // namespace

std::optional<nlohmann::json> prediction_provenance(const std::string& pred, std::vector<std::string>* notes) {
  std::error_code ec;
  const bool folder = fs::is_directory(pred, ec);
  // A folder path with a trailing '/' names the same folder; a file's sidecar is beside the file.
  const std::string path = run_record_path(pred, folder);
  const std::optional<nlohmann::json> rec = read_run_record(path, notes);
  if (!rec) return std::nullopt;
  return model_part(*rec, path);
}

std::optional<nlohmann::json> prediction_provenance(const std::string& pred, const std::vector<std::string>& files,
                                                    std::vector<std::string>* notes,
                                                    std::vector<std::string>* warnings,
                                                    const std::set<std::string>* listing) {
  std::error_code ec;
  if (!fs::is_directory(pred, ec)) return prediction_provenance(pred, notes);
  const std::string folder_path = run_record_path(pred, true);
  const std::optional<nlohmann::json> folder_rec = read_run_record(folder_path, notes);
  // Each scored file's own sidecar (`lipbench run --audio ... --out DIR/<id>.npy`), read once.
  const std::set<std::string> unique(files.begin(), files.end());
  std::map<std::string, nlohmann::json> own;
  // The folder is listed once instead of one stat per scored file: a file whose sidecar is not
  // among the folder's names has none (files elsewhere, or a folder that cannot be listed, are
  // looked up one by one).
  std::set<std::string> own_listing;
  bool listed = true;
  if (!listing) {
    for (fs::directory_iterator it(pred, ec), end; !ec && it != end; it.increment(ec))
      own_listing.insert(it->path().filename().string());
    if (ec) listed = false;
  }
  const std::set<std::string>& names = listing ? *listing : own_listing;
  auto dir_of = [](fs::path p) {  // lexically, without a trailing separator
    p = p.lexically_normal();
    return p.has_filename() ? p : p.parent_path();
  };
  const fs::path folder_fs = dir_of(pred);
  for (const std::string& f : unique) {
    const std::string sidecar = run_record_path(f, false);
    const fs::path sp(sidecar);
    if (listed && dir_of(sp.parent_path()) == folder_fs && !names.count(sp.filename().string())) continue;
    if (auto r = read_run_record(sidecar, notes)) own.emplace(f, std::move(*r));
  }
  if (!folder_rec && notes) {
    // The records of `run --shard K/N` and no run.json: the shards have not been merged (yet).
    std::vector<std::string> shard_records;
    for (const std::string& name : names)
      if (name.rfind("run.shard-", 0) == 0 && name.size() > 5 && name.compare(name.size() - 5, 5, ".json") == 0)
        shard_records.push_back(name);
    if (!shard_records.empty())
      notes->push_back("note: " + pred + " holds the records of " + std::to_string(shard_records.size()) +
                       " shards (" + shard_records.front() + (shard_records.size() > 1 ? ", ..." : "") +
                       ") but no run.json: the predictions' provenance is not in the result until the shards are "
                       "merged (lipbench merge " + (fs::path(pred) / "run.shard-*.json").string() + " --json " +
                       folder_path + ", docs/SCALE.md)");
  }
  if (own.empty()) return folder_rec ? std::optional<nlohmann::json>(model_part(*folder_rec, folder_path)) : std::nullopt;

  // Per file: its own record, else the folder's, else none. Files of one model agree on the
  // model's hash and first_token; several models are listed, not refused (Imitator adapts one
  // model per test subject, so a split's predictions legitimately come from several files).
  nlohmann::json per_file = nlohmann::json::array();
  std::set<std::string> shas, tokens, model_paths;
  std::map<std::string, int> token_count;
  int without = 0;
  for (const std::string& f : unique) {
    nlohmann::json e = {{"file", fs::path(f).filename().string()}};
    const nlohmann::json* rec = nullptr;
    std::string rec_path;
    if (auto it = own.find(f); it != own.end()) {
      rec = &it->second;
      rec_path = run_record_path(f, false);
    } else if (folder_rec) {
      rec = &*folder_rec;
      rec_path = folder_path;
    }
    if (!rec) {
      ++without;
      e["record"] = nullptr;
      per_file.push_back(std::move(e));
      continue;
    }
    e.update(model_part(*rec, rec_path));
    if (rec->contains("style")) e["style"] = (*rec)["style"];
    shas.insert(e["model_sha256"].get<std::string>());
    model_paths.insert(e["model"].get<std::string>());
    const std::string tok = e["first_token"].get<std::string>();
    tokens.insert(tok);
    ++token_count[tok];
    per_file.push_back(std::move(e));
  }
  auto common = [](const std::set<std::string>& v) {
    return v.size() == 1 ? nlohmann::json(*v.begin()) : nlohmann::json("several");
  };
  nlohmann::json out = {{"first_token", common(tokens)},
                        {"model_sha256", common(shas)},
                        {"model", common(model_paths)},
                        {"record", "per file (<file>.run.json" + std::string(folder_rec ? ", else run.json)" : ")")},
                        {"models", shas.size()},
                        {"without_record", without},
                        {"per_file", std::move(per_file)}};
  const std::string n = std::to_string(unique.size());
  if (shas.size() > 1 && notes)
    notes->push_back("note: the " + n + " predictions in " + pred + " come from " + std::to_string(shas.size()) +
                     " model files (their run records; prediction_provenance.per_file lists each file's)");
  if (without > 0 && notes)
    notes->push_back("note: " + std::to_string(without) + " of the " + n + " predictions in " + pred +
                     " have no run record (<file>.run.json or run.json)");
  if (tokens.size() > 1 && warnings) {
    std::string counts;
    for (const auto& [tok, k] : token_count) counts += (counts.empty() ? "" : ", ") + std::to_string(k) + " with " + tok;
    warnings->push_back("the predictions in " + pred + " were made with different first_token settings (" + counts +
                        "): two versions of the Imitator code, not one method (docs/MODEL.md \"The official code\")");
  }
  return out;
}

}  // namespace lipbench::pipeline
