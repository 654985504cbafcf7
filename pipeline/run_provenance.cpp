#include "pipeline/run_provenance.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.hpp"
#include "core/sha256.hpp"
#include "core/version.hpp"
#include "io/safetensors.hpp"

namespace lipbench::pipeline {
namespace fs = std::filesystem;

namespace {

/// Whether the model's config (safetensors metadata "config", a JSON object) has a first_token key.
bool config_states_first_token(const std::string& model) {
  const io::SafeTensors st = io::SafeTensors::open(model);
  const auto& meta = st.metadata();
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
  j["model"] = {{"path", r.model},
                {"sha256", sha256_file(r.model)},
                {"first_token", r.first_token},
                // A config without the key loads as "zeros" (runner/config.hpp): say so, since a
                // file exported before the key existed may have been meant for the other version.
                {"first_token_source", config_states_first_token(r.model)
                                           ? "model config"
                                           : "default (the model config has no first_token)"}};
  j["style"] = r.style;
  j["inputs"] = r.inputs;
  return j;
}

std::string run_record_path(const std::string& out, bool folder) {
  if (folder) return (fs::path(out) / "run.json").string();
  return out + ".run.json";
}

std::optional<nlohmann::json> prediction_provenance(const std::string& pred, std::vector<std::string>* notes) {
  std::error_code ec;
  const bool folder = fs::is_directory(pred, ec);
  // A folder path with a trailing '/' names the same folder; a file's sidecar is beside the file.
  const std::string path = run_record_path(pred, folder);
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
  return nlohmann::json{{"first_token", m["first_token"]},
                        {"model_sha256", m["sha256"]},
                        {"model", m["path"]},
                        {"record", path}};
}

}  // namespace lipbench::pipeline
