#include "pipeline/leaderboard.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "baselines/baselines.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/version.hpp"
#include "io/dataset_loader.hpp"
#include "io/npy.hpp"
#include "metrics/registry.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/merge_leaderboard.hpp"
#include "pipeline/printed_scale.hpp"
#include "pipeline/run.hpp"
#include "pipeline/shard.hpp"
#include "reports/tables.hpp"

namespace lipbench::pipeline {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string format_seconds(const std::string& prefix, std::chrono::steady_clock::duration d) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f s", std::chrono::duration<double>(d).count());
  return prefix + buf;
}



/// Fits (unless a model fitted on the same data is cached) and predicts (unless every id of the
/// split has a cached prediction) one baseline; returns its prediction folder.
std::string ensure_baseline(const std::string& name, const LeaderboardRequest& a, const std::string& work, Dataset*& data,
                            Dataset& storage) {
  const std::string model_path = (fs::path(work) / (name + ".safetensors")).string();
  const fs::path pred_dir = fs::path(work) / (name + "_" + a.split);
  auto load = [&]() -> Dataset& {
    if (!data) {
      io::LoadOptions lo;
      lo.load_audio = true;
      storage = io::load_dataset(a.data, lo);
      data = &storage;
    }
    return *data;
  };
  bool have_model = false;
  if (fs::exists(model_path)) {
    try {
      baselines::Model m = baselines::load_model(model_path);
      have_model = m.name == name && m.metadata.count("data") && m.metadata.at("data") == a.data &&
                   m.metadata.count("split") && m.metadata.at("split") == "train";
    } catch (const Error&) {
      have_model = false;  // a broken cache entry is refitted
    }
  }
  if (!have_model) {
    const auto t0 = std::chrono::steady_clock::now();
    baselines::FitOptions fo;
    fo.name = name;
    fo.progress = a.progress;
    fo.data_path = a.data;
    baselines::Model m = baselines::fit(load(), fo);
    baselines::save_model(model_path, m);
    fs::remove_all(pred_dir);  // predictions of an older model are stale
    if (a.on_note)
      a.on_note(format_seconds("fitted " + name + " in ", std::chrono::steady_clock::now() - t0));
  }
  Dataset& d = load();
  std::vector<std::string> ids = io::split_ids(d, a.split);
  bool complete = fs::is_directory(pred_dir);
  for (const auto& id : ids)
    if (complete && !fs::exists(pred_dir / (id + ".npy"))) complete = false;
  if (!complete) {
    const auto t0 = std::chrono::steady_clock::now();
    baselines::Model m = baselines::load_model(model_path);
    fs::create_directories(pred_dir);
    baselines::PredictOptions po;
    po.progress = a.progress;
    const int64_t V = m.vertices;
    baselines::predict(m, d, ids, po, [&](const std::string& id, const std::vector<float>& v, int64_t T) {
      io::write_npy((pred_dir / (id + ".npy")).string(), v.data(), {T, V * 3});
    });
    if (a.on_note)
      a.on_note(format_seconds("predicted " + name + " (" + std::to_string(ids.size()) + " sequences) in ",
                               std::chrono::steady_clock::now() - t0));
  }
  return pred_dir.string();
}

std::string csv_escape(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) o += c == '"' ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

}  // namespace

LeaderboardResult run_leaderboard(const LeaderboardRequest& a) {
  std::vector<std::string> methods = a.methods;
  if (methods.empty() && a.models.empty()) throw OptionError("methods", "no methods given (" + option_ref("methods") + " or " + option_ref("models") + ")");
  std::set<std::string> model_names;
  for (const auto& [name, path] : a.models) {
    if (name.empty() || name.find_first_of("/\\") != std::string::npos || name == "." || name == "..")
      throw OptionError("models", "'" + name + "=" + path + "': give each model as NAME=FILE (NAME a plain name)");
    if (baselines::is_baseline_name(name)) throw OptionError("models", "'" + name + "' is the name of a baseline; choose another");
    if (!model_names.insert(name).second) throw OptionError("models", "'" + name + "' is given twice");
    if (!fs::exists(path)) throw NotFoundError(path, "no such file (" + option_ref("models") + " " + name + "=" + path + ")");
  }
  if (a.as_printed) require_protocol_for_as_printed(a.predictions.protocol);
  // Classify every entry before doing any work: a baseline name or an existing prediction folder/store.
  for (const auto& m : methods)
    if (!baselines::is_baseline_name(m) && !fs::exists(m))
      throw InputError(m, "neither a baseline (static, mean, ridge, retrieval) nor an existing prediction folder");
  // The methods in table order: the entries given, then the models. Their names are fixed below,
  // over all of them, so that a method has the same name whichever shard scores it.
  const std::vector<std::string> ids = leaderboard_method_ids(a);
  std::set<std::string> mine;
  if (a.shard)
    for (size_t i : shard_select(ids, *a.shard, "leaderboard methods")) mine.insert(ids[i]);
  auto scores = [&](size_t i) { return !a.shard || mine.count(ids[i]) > 0; };

  const std::string work = a.work.empty() ? (fs::path(a.out) / "work").string() : a.work;
  std::error_code ec;
  fs::create_directories(work, ec);
  if (ec) throw IOError(work, "cannot create the work folder: " + ec.message());
  fs::create_directories(a.out, ec);
  if (ec) throw IOError(a.out, "cannot create the output folder: " + ec.message());
  {
    // The split must exist before anything is fitted.
    io::LoadOptions lo;
    Dataset probe = io::load_dataset(a.data, lo);
    try {
      if (io::split_ids(probe, a.split).empty()) throw OptionError("split", "split '" + a.split + "' has no sequences");
    } catch (const InputError& e) {
      throw OptionError("split", e.located_reason());
    }
  }

  // Each model's predictions of the split (pipeline::run), then scored like a prediction folder.
  std::map<std::string, std::string> model_of;  // prediction folder -> model file
  for (size_t k = 0; k < a.models.size(); ++k) {
    const auto& [name, path] = a.models[k];
    RunRequest q;
    q.model = path;
    q.data = a.data;
    q.split = a.split;
    q.out = (fs::path(work) / "models" / name).string();
    q.force = true;
    q.threads = a.threads;
    q.progress = a.progress;
    q.command_line = a.command_line;
    model_of[q.out] = path;
    methods.push_back(q.out);
    if (!scores(methods.size() - 1)) continue;  // another shard's
    const auto t0 = std::chrono::steady_clock::now();
    const RunSummary s = run(q);
    if (a.on_note) {
      char took[32];
      std::snprintf(took, sizeof took, "%.2f", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      a.on_note("ran " + name + " (" + path + ") in " + took + " s: " + s.message);
    }
  }
  std::vector<std::string> names;
  {
    std::set<std::string> used_names;
    for (const auto& m : methods) {
      const bool base = baselines::is_baseline_name(m);
      // eval's method name of a prediction folder or store (EvalRun::method): its file name.
      std::string own = fs::path(m).filename().string();
      if (own.empty()) own = fs::path(m).parent_path().filename().string();
      std::string name = base ? m : own;
      if (name.empty()) name = "method";
      for (int k = 2; used_names.count(name); ++k) name = (base ? m : own) + "_" + std::to_string(k);
      used_names.insert(name);
      names.push_back(name);
    }
  }

  Dataset storage;
  Dataset* data = nullptr;
  std::vector<LeaderboardRow> rows;
  LeaderboardResult out;
  for (size_t i = 0; i < methods.size(); ++i) {
    if (!scores(i)) continue;
    const std::string& m = methods[i];
    const bool base = baselines::is_baseline_name(m);
    const std::string pred = base ? ensure_baseline(m, a, work, data, storage) : m;
    const auto model = model_of.find(m);
    EvalRequest ea;
    if (!base && model == model_of.end()) ea = a.predictions;  // the user's conventions for the user's predictions
    // A model's own predictions are lipbench's (metres, its frame rate, the layout's default);
    // an unseen subject's several conditions are each one item unless a condition was chosen.
    if (model != model_of.end()) ea.condition = a.predictions.condition.empty() ? "all" : a.predictions.condition;
    ea.data_fps = a.predictions.data_fps;
    ea.require_complete = a.predictions.require_complete;
    ea.protocol = a.predictions.protocol;
    ea.protocol_force = a.predictions.protocol_force;
    ea.data = a.data;
    ea.pred = pred;
    ea.split = a.split;
    ea.metrics = a.metrics;
    ea.threads = a.threads;
    ea.progress = false;
    ea.command_line = a.command_line;
    EvalRun run = evaluate_predictions(ea);
    LeaderboardRow row;
    for (const auto& q : run.outcome.sequences) row.sequences.insert(q.id);
    row.name = names[i];
    row.metrics = run.outcome.metrics;
    row.summary = run.outcome.summary;
    for (const auto& w : run.warnings) out.warnings.push_back(row.name + ": " + w);
    row.method = {{"name", row.name}, {"kind", base ? "baseline" : model != model_of.end() ? "model" : "predictions"},
                  {"pred", pred}, {"result", row.name + ".json"}, {"sequences", run.outcome.sequences.size()},
                  {"missing", run.missing.size()}, {"summary", run.outcome.summary}};
    if (model != model_of.end()) row.method["model"] = model->second;
    row.result = std::move(run.json);
    rows.push_back(std::move(row));
  }
  if (a.shard) {
    // A shard: its methods' results, then its share of the table (pipeline/merge_leaderboard.hpp).
    const std::string file = (fs::path(a.out) / leaderboard_shard_name(*a.shard)).string();
    for (const LeaderboardRow& r : rows)
      write_file_atomic((fs::path(a.out) / (r.name + ".json")).string(), r.result.dump(2) + "\n");
    write_file_atomic(file, leaderboard_shard_json(a, ids, names, rows).dump(1) + "\n");
    out.shard_file = file;
    out.shard_methods.assign(mine.begin(), mine.end());
    return out;
  }
  const LeaderboardFiles files = leaderboard_files(rows, a.data, a.split, a.command_line, a.as_printed);
  out.as_printed_markdown = files.as_printed_markdown;
  // Everything is computed; now write, each file atomically.
  for (const LeaderboardRow& r : rows) write_file_atomic((fs::path(a.out) / (r.name + ".json")).string(), r.result.dump(2) + "\n");
  write_file_atomic((fs::path(a.out) / "leaderboard.md").string(), files.markdown);
  write_file_atomic((fs::path(a.out) / "leaderboard.csv").string(), files.csv);
  write_file_atomic((fs::path(a.out) / "leaderboard.json").string(), files.json);
  if (a.as_printed) write_file_atomic((fs::path(a.out) / "leaderboard_as_printed.md").string(), out.as_printed_markdown);
  out.markdown = files.markdown;
  return out;
}

std::vector<std::string> leaderboard_method_ids(const LeaderboardRequest& r) {
  std::vector<std::string> ids = r.methods;
  for (const auto& [name, path] : r.models) ids.push_back("model:" + name);
  return ids;
}

LeaderboardFiles leaderboard_files(const std::vector<LeaderboardRow>& rows_in, const std::string& data_path,
                                   const std::string& split, const std::string& command_line, bool as_printed) {
  std::vector<reports::MethodSummary> rows;
  std::vector<std::string> metric_names;
  json methods_json = json::array();
  std::vector<std::set<std::string>> sets;  // scored sequence ids per method
  for (const LeaderboardRow& r : rows_in) {
    if (metric_names.empty()) metric_names = r.metrics;
    rows.emplace_back(r.name, r.summary);
    methods_json.push_back(r.method);
    sets.push_back(r.sequences);
  }
  // Methods scored on a different set of sequences than the largest one are marked (†).
  std::vector<std::string> names;
  for (const auto& r : rows) names.push_back(r.first);
  const reports::SequenceSetMarks marks = reports::sequence_set_marks(names, sets);
  std::vector<reports::MethodSummary> shown = rows;
  for (size_t i = 0; i < sets.size(); ++i) {
    methods_json[i]["same_sequences"] = !marks.different[i];
    if (marks.different[i]) shown[i].first += " †";
  }
  const std::string footnote = marks.note.empty() ? "" : "\n" + marks.note + "\n";
  // Best per metric, by the metric's own direction.
  json best = json::object();
  for (const auto& metric : metric_names) {
    const auto& info = metrics::metric_info(metric);
    double bv = 0;
    std::string bn;
    for (const auto& [name, summary] : rows) {
      auto it = summary.find(metric);
      if (it == summary.end()) continue;
      const double v = info.better == metrics::Better::kCloserToZero ? std::abs(it->second) : it->second;
      if (bn.empty() || v < bv) {
        bv = v;
        bn = name;
      }
    }
    if (!bn.empty()) best[metric] = bn;
  }
  LeaderboardFiles f;
  f.markdown = reports::summary_markdown(shown, metric_names) + footnote;
  std::string csv = "method";
  for (const auto& metric : metric_names) csv += "," + csv_escape(reports::metric_header(metric));
  csv += ",sequences\n";
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto& [name, summary] = rows[i];
    csv += csv_escape(name);
    for (const auto& metric : metric_names) {
      auto it = summary.find(metric);
      csv += ",";
      if (it != summary.end()) csv += reports::format_value(it->second);
    }
    csv += "," + std::to_string(sets[i].size()) + "\n";
  }
  f.csv = std::move(csv);
  json units = json::object();
  for (const auto& metric : metric_names) units[metric] = metrics::metric_info(metric).unit;
  json lb = {{"lipbench", {{"version", kVersion}, {"command", command_line}}},
             {"data", data_path},
             {"split", split},
             {"metrics", metric_names},
             {"units", units},
             {"methods", methods_json},
             {"best", best}};
  f.json = lb.dump(2) + "\n";
  if (as_printed) {
    std::vector<std::pair<std::string, std::vector<PrintedValue>>> printed;
    for (const LeaderboardRow& r : rows_in) printed.emplace_back(r.name, as_printed_values(r.result, r.name));
    f.as_printed_markdown = as_printed_markdown(printed);
  }
  return f;
}

}  // namespace lipbench::pipeline
