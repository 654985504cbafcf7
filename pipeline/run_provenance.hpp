#pragma once
/// \file run_provenance.hpp
/// The provenance of a prediction made by `lipbench run` (docs/CLI.md "`lipbench run`"): which
/// model file (path and SHA-256) and which decoder token 0 (`first_token`: the two code versions of
/// the official Imitator give different predictions from one checkpoint, docs/MODEL.md "The
/// official code"). `run` writes the record as `DIR/run.json` for a prediction folder and as the
/// sidecar `P.npy.run.json` for a single file; `eval` copies its model part into the result JSON
/// ("prediction_provenance"), and `report` shows it per method.
///
///   pipeline::RunRecordRequest q;
///   q.model = "m.safetensors";  q.first_token = model.config().first_token;  q.command_line = "lipbench run ...";
///   q.style = "2";  q.inputs = {{"data", "/data/vocaset"}, {"split", "test"}};
///   q.model_sha256 = hash_task.result();   // optional: a FileHashTask started at load
///   write_file_atomic(pipeline::run_record_path("out/pred", true), pipeline::run_record(q).dump(2) + "\n");
///   ...
///   std::vector<std::string> notes;
///   if (auto p = pipeline::prediction_provenance("out/pred", &notes)) result["prediction_provenance"] = *p;
#include <future>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace lipbench::pipeline {

/// The value of run.json's "format" key; a run.json without it is not lipbench's and is ignored.
inline constexpr const char* kRunRecordFormat = "lipbench-run-v1";

struct RunRecordRequest {
  std::string model;         ///< the model file as given to --model
  std::string first_token;   ///< the loaded model's config value ("style" or "zeros")
  /// Where first_token came from, when not from a lipbench model file ("" = from model_metadata).
  std::string first_token_source;
  /// The loaded model file's safetensors metadata (runner::LoadedFile::metadata): first_token_source
  /// is "model config" when its "config" names first_token. The model file is not read again.
  std::map<std::string, std::string> model_metadata;
  std::string arch = "imitator";  ///< the model family; first_token is Imitator's (others record "n/a")
  std::string command_line;  ///< the whole `lipbench run ...` command
  std::string style;         ///< the style weights used: a class index or "onehot:w0,w1,..."
  nlohmann::json inputs;     ///< what was predicted: {"audio", "template"} or {"data", "split", "sequences"}
  /// The model's SHA-256 when it is already being computed (core/file_hash.hpp FileHashTask,
  /// started when the model is opened, so that the hash overlaps loading and prediction); when
  /// not valid(), run_record hashes the file itself (through the hash cache).
  std::shared_future<std::string> model_sha256;
};

/// The record: {"format", "lipbench": {"version", "command"}, "model": {"path", "sha256",
/// "first_token", "first_token_source"}, "style", "inputs"}. Waits for model_sha256, or (without
/// one: a caller that loaded nothing) hashes the whole model file;
/// first_token_source says whether the model's config (model_metadata) states first_token or the
/// loader's default ("zeros", runner/config.hpp) applied.
/// \throw InputError naming the model when it cannot be read
nlohmann::json run_record(const RunRecordRequest& r);

/// Where the record of an output lives: `<out>/run.json` for a folder (`folder` true), else the
/// sidecar `<out>.run.json`.
std::string run_record_path(const std::string& out, bool folder);

/// The model part of the record of a prediction folder (`<pred>/run.json`) or file (`<pred>.run.json`),
/// as result JSONs carry it: {"first_token", "model_sha256", "model", "record"} (record: the run.json
/// read). nullopt when there is none, or when the file there is not a lipbench record (then a note
/// saying so is appended to `notes`, if given).
/// \throw FormatError naming the run.json when it says it is a lipbench record but lacks a field
std::optional<nlohmann::json> prediction_provenance(const std::string& pred, std::vector<std::string>* notes = nullptr);

/// The provenance of the scored files `files` (their paths) of `pred`. For a folder whose scored
/// files have their own records (`<file>.run.json`, what `run --audio ... --out DIR/<id>.npy`
/// writes): each file's record, else the folder's run.json, is listed in "per_file" ({"file",
/// "record", "first_token", "model_sha256", "model", "style"}, "record" null for a file with
/// none); the top-level "first_token", "model_sha256" and "model" are the files' common value or
/// "several", "models" counts the distinct model hashes and "without_record" the files with no
/// record. Several models are a note, several first_token values a warning (appended to `notes`,
/// `warnings`). Without any per-file record, or for a store or single file: as above, unchanged.
/// `listing`, when given, is the folder's entries (file names) as the caller listed them
/// (io::PredictionSet::names): the folder is then not listed again.
/// \throw FormatError naming the record that says it is a lipbench record but lacks a field
std::optional<nlohmann::json> prediction_provenance(const std::string& pred, const std::vector<std::string>& files,
                                                    std::vector<std::string>* notes,
                                                    std::vector<std::string>* warnings,
                                                    const std::set<std::string>* listing = nullptr);

}  // namespace lipbench::pipeline
