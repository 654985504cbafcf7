// The job of `lipbench run` over any model family (pipeline/run.hpp).
#include "pipeline/run.hpp"

#include <unistd.h>

#include <algorithm>
#include <functional>
#include <map>
#include <set>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/progress.hpp"
#include "core/file_hash.hpp"
#include "core/strings.hpp"
#include "io/audio.hpp"
#include "io/dataset_loader.hpp"
#include "io/npy.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/merge_runs.hpp"
#include "pipeline/run_inputs.hpp"
#include "pipeline/run_provenance.hpp"
#include "preprocess/output_folder.hpp"
#include "runner/families.hpp"
#include "runner/imitator.hpp"

namespace lipbench::pipeline {
namespace {

namespace fs = std::filesystem;

/// How each prediction is conditioned.
struct Conditioning {
  std::string rule;                  ///< kRuleFixed or kRuleSeenSelf
  std::vector<float> weights;        ///< fixed, --subject-onehot: the style weights (Imitator)
  int index = -1;                    ///< fixed: the one-hot index
  std::string label;                 ///< the record's "style"
  nlohmann::json condition;          ///< {"name", "index", "source"} for a condition given by name
  std::vector<std::string> subjects;  ///< seen-self-unseen-all: the training subjects in one-hot order
  std::string subjects_source;
};

std::vector<float> parse_onehot(const std::string& text, int classes) {
  std::vector<std::string> parts = split_commas(text);
  if (static_cast<int>(parts.size()) != classes)
    throw OptionError("subject_onehot", "expected " + std::to_string(classes) + " comma-separated weights (the model has " +
                                             std::to_string(classes) + " identity classes), got " +
                                             std::to_string(parts.size()));
  std::vector<float> w(static_cast<size_t>(classes), 0.0f);
  for (size_t i = 0; i < parts.size(); ++i) {
    size_t used = 0;
    double v = 0;
    try {
      v = std::stod(parts[i], &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != parts[i].size() || !std::isfinite(v)) throw OptionError("subject_onehot", "'" + parts[i] + "' is not a number");
    w[i] = static_cast<float>(v);
  }
  return w;
}

Conditioning choose_conditions(const RunRequest& r, const runner::Model& m) {
  Conditioning c;
  const bool dataset_mode = !r.data.empty();
  if (!r.condition_rule.empty() && r.condition_rule != kRuleFixed && r.condition_rule != kRuleSeenSelf)
    throw OptionError("condition_rule", "'" + r.condition_rule + "' is not a rule (" + kRuleFixed + ", " + kRuleSeenSelf + ")");
  if (!r.condition_rule.empty() && !dataset_mode)
    throw OptionError("condition_rule", "chooses the conditions of a dataset's sequences; give " + option_ref("data") + " D (with " + option_ref("audio") + ", " +
                                         option_ref("condition") + " picks the one condition)");
  const std::string official = official_condition_rule(m.arch()).first;
  if (!r.onehot.empty()) {
    if (!runner::as_imitator(m))
      throw OptionError("subject_onehot", "style weights are an Imitator option; " + r.model + " is a " + m.arch() +
                                               " model (give " + option_ref("condition") + ")");
    if (r.condition_rule == kRuleSeenSelf)
      throw OptionError("subject_onehot", "gives one style for every sequence; it cannot be combined with " + option_ref("condition_rule") + " " +
                                               std::string(kRuleSeenSelf));
    c.rule = kRuleFixed;
    c.weights = parse_onehot(r.onehot, m.num_conditions());
    c.label = "onehot:" + r.onehot;
    return c;
  }
  if (!r.condition.empty() && r.condition_rule == kRuleSeenSelf)
    throw OptionError("condition", "picks one condition for every sequence; drop it for " + option_ref("condition_rule") + " " +
                                        std::string(kRuleSeenSelf));
  c.rule = !r.condition.empty() || !dataset_mode ? kRuleFixed : r.condition_rule.empty() ? official : r.condition_rule;
  if (c.rule == kRuleSeenSelf) {
    c.label = std::string("rule:") + kRuleSeenSelf;
    return c;  // the subjects are resolved against the dataset (run_dataset)
  }
  // One condition: --condition, else index 2 (Imitator's test_model_voca.py condition_id and demo
  // default; FaceTalk_170725_00137_TA, also CodeTalker's VOCASET demo condition).
  const std::string given = r.condition.empty() ? "2" : r.condition;
  const StyleCondition s = resolve_condition(given, m.num_conditions(), m.train_subjects());
  c.index = s.index;
  c.weights.assign(static_cast<size_t>(m.num_conditions()), 0.0f);
  c.weights[static_cast<size_t>(s.index)] = 1.0f;
  c.label = std::to_string(s.index);
  if (!s.name.empty()) c.condition = {{"name", s.name}, {"index", s.index}, {"source", s.source}};
  return c;
}

std::vector<float> audio_16k(const std::vector<float>& samples, int rate, const std::string& source) {
  try {
    return io::resample_samples(samples, rate, 16000);
  } catch (const InputError& e) {
    throw InputError(source, e.what());
  }
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// One prediction: an Imitator model with style weights (bit-identical to `run` before the
/// families), else Model::predict for the one-hot index.
std::vector<float> predict(const runner::Model& m, const std::vector<float>& audio, const float* templ, int index,
                           const std::vector<float>* weights) {
  if (const runner::ImitatorModel* im = runner::as_imitator(m); im && weights) {
    const runner::MotionDecoder& md = im->motion();
    std::vector<float> style = md.style_for_weights(*weights);
    return md.vertices(im->viseme_features(audio.data(), audio.size(), nullptr, style.data()), style.data(), templ);
  }
  return m.predict(audio.data(), audio.size(), templ, index);
}

std::string fps_text(double fps) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", fps);
  return b;
}

using RecordFn = std::function<nlohmann::json()>;

RunSummary run_single(const RunRequest& a, const runner::Model& m, const Conditioning& c, const RecordFn& record) {
  if (a.audio.empty() || a.templ.empty())
    throw InputError("lipbench run", "give " + option_ref("audio") + " A.wav and " + option_ref("template") + " T.npy (or " + option_ref("data") + " D for a whole split)");
  const int vd = m.vertice_dim();
  std::vector<float> templ = read_run_template(a.templ, a.subject, vd);
  io::Audio au = io::read_audio(a.audio);
  std::vector<float> x = audio_16k(au.samples, au.sample_rate, a.audio);
  if (m.output_frames(x.size()) < 1)
    throw InputError(a.audio, "audio of " + std::to_string(au.duration()) + " s is too short for one output frame");
  std::vector<float> out = predict(m, x, templ.data(), c.index, &c.weights);
  const int64_t T = static_cast<int64_t>(out.size()) / vd;
  // The prediction and its sidecar P.npy.run.json are committed as a set: an interrupted or failed
  // run leaves neither, and a prediction is never left beside the record of an earlier run. An
  // output that is a stream ("-", a pipe, /dev/stdout) has no place for a sidecar: none is written.
  AtomicFile npy(a.out);
  io::write_npy(npy.temp_path(), out.data(), {T, vd});
  if (npy.streams()) {
    npy.commit();
  }
  nlohmann::json rec = record();  // joins the model hash, computed while the model ran
  if (!npy.streams()) {
    AtomicFile side(run_record_path(a.out, false));
    side.write(rec.dump(2) + "\n");
    commit_together({&npy, &side});
  }
  RunSummary s;
  s.frames = T;
  s.files = {a.out};
  s.record = std::move(rec);
  char line[512];
  std::snprintf(line, sizeof line, "predicted %lld frames (%s fps) from %.2f s of audio → %s", static_cast<long long>(T),
                fps_text(m.fps()).c_str(), au.duration(), a.out.c_str());
  s.message = line;
  return s;
}

using Plan = std::map<std::string, std::vector<std::pair<std::string, int>>>;

/// `run --data D --shard K/N`: the shard's share of the sequence ids `ids`, each prediction
/// committed on its own into the output folder (which holds the other shards' files), then the
/// shard's record run.shard-KKKK-of-NNNN.json (pipeline/merge_runs.hpp).
/// Predicts the files `plan` gives each of `ids`, in order (a sequence's audio resampled once),
/// hands each to `write(name, data, frames)`, and counts its frames and name into `sum`.
template <typename Write>
void predict_files(const runner::Model& m, const Conditioning& c, const Dataset& d, const std::vector<std::string>& ids,
                   const Plan& plan, RunSummary& sum, Progress& bar, const Write& write) {
  const int vd = m.vertice_dim();
  for (const std::string& id : ids) {
    check_interrupted();
    const Sequence& s = d.sequences.at(id);
    std::vector<float> x = audio_16k(s.audio, s.sample_rate, s.source);
    if (m.output_frames(x.size()) < 1) throw InputError(s.source, "audio of sequence " + id + " is too short");
    for (const auto& [name, k] : plan.at(id)) {
      std::vector<float> out = predict(m, x, d.templates.at(s.subject).positions.data(), k,
                                       c.rule == kRuleFixed ? &c.weights : nullptr);
      const int64_t T = static_cast<int64_t>(out.size()) / vd;
      sum.frames += T;
      write(name, out, T);
      sum.files.push_back(name);
      bar.tick();
    }
  }
  bar.done();
}

/// The record's inputs and conditions of `sequences` sequences in `files` files.
void record_counts(nlohmann::json& rec, const Conditioning& c, size_t sequences, size_t files) {
  rec["inputs"]["sequences"] = sequences;
  if (c.rule == kRuleSeenSelf) {
    rec["conditions"]["train_subjects"] = c.subjects;
    rec["conditions"]["train_subjects_source"] = c.subjects_source;
    rec["conditions"]["files"] = files;
  }
}

RunSummary run_dataset_shard(const RunRequest& a, const runner::Model& m, const Conditioning& c, const RecordFn& record,
                             const Dataset& d, const std::vector<std::string>& ids, const Plan& plan, size_t split_files,
                             std::chrono::steady_clock::time_point t0) {
  const Shard& shard = *a.shard;
  std::vector<std::string> mine;
  for (size_t i : shard_select(ids, shard, "split " + a.split)) mine.push_back(ids[i]);
  std::vector<std::string> names;
  for (const std::string& id : mine)
    for (const auto& [name, k] : plan.at(id)) names.push_back(name);
  const std::string record_name = run_shard_record_name(shard);
  // The folder is shared with the other shards: a complete run's record (run.json) or the records
  // of a split into another number of shards mean it holds another run.
  std::error_code ec;
  const std::string merged = run_record_path(a.out, true);
  if (fs::exists(merged, ec) && !a.force)
    throw InputError(merged, "the output folder holds a complete run (run.json); a shard adds to a folder of shards (use " +
                                 option_ref("force") + " to remove run.json and add the shard)");
  std::set<std::string> present;  // sorted, so that the record named is the same on every file system
  if (!a.force && fs::is_directory(a.out, ec))
    for (fs::directory_iterator it(a.out, ec), end; !ec && it != end; it.increment(ec))
      present.insert(it->path().filename().string());
  char suffix[32];
  std::snprintf(suffix, sizeof suffix, "-of-%04d.json", shard.count);
  const std::string want = suffix;
  for (const std::string& f : present)
    if (is_run_shard_record_name(f) && (f.size() < want.size() || f.compare(f.size() - want.size(), want.size(), want) != 0))
      throw InputError((fs::path(a.out) / f).string(), "is the record of a shard of another split (this one is " + shard.text() +
                                                           "): the folder holds another sharded run (use " +
                                                           option_ref("force") + " to add to it all the same)");
  if (!fs::create_directories(a.out, ec) && ec) throw IOError(a.out, "cannot create the output folder: " + ec.message());
  Progress bar("run " + shard.text(), static_cast<int64_t>(names.size()), a.progress && Progress::default_enabled());
  RunSummary sum;
  const int64_t vd = m.vertice_dim();
  predict_files(m, c, d, mine, plan, sum, bar, [&](const std::string& name, const std::vector<float>& out, int64_t T) {
    // Each file on its own: a re-run of an interrupted shard replaces what it had written.
    AtomicFile f((fs::path(a.out) / name).string());
    try {
      io::write_npy(f.temp_path(), out.data(), {T, vd});
    } catch (const IOError& e) {
      throw IOError(f.final_path(), e.reason());  // the file as the user looks for it
    }
    f.commit();
  });
  nlohmann::json rec = record();
  record_counts(rec, c, mine.size(), names.size());
  rec["shard"] = {{"kind", "run"},
                  {"index", shard.index},
                  {"count", shard.count},
                  {"unit", "sequence"},
                  {"split_sequences", ids.size()},
                  {"split_files", split_files},
                  {"sequences", mine},
                  {"files", names}};
  check_interrupted();
  if (a.force) fs::remove(merged, ec);
  write_file_atomic((fs::path(a.out) / record_name).string(), rec.dump(2) + "\n");
  sum.record = std::move(rec);
  char line[512];
  std::snprintf(line, sizeof line, "predicted %zu of the %zu sequences of split '%s' (shard %s) in %zu file%s (%lld frames) in %.2f s → %s/%s",
                mine.size(), ids.size(), a.split.c_str(), shard.text().c_str(), names.size(), names.size() == 1 ? "" : "s",
                static_cast<long long>(sum.frames), seconds_since(t0), a.out.c_str(), record_name.c_str());
  sum.message = line;
  return sum;
}

RunSummary run_dataset(const RunRequest& a, const runner::Model& m, Conditioning c, const RecordFn& record) {
  const auto t0 = std::chrono::steady_clock::now();
  io::LoadOptions lo;
  lo.load_audio = true;
  lo.load_regions = false;
  Dataset d = io::load_dataset(a.data, lo);
  const std::vector<std::string> ids = split_sequence_ids(d, a.split, a.data);
  const int vd = m.vertice_dim();
  for (const std::string& id : ids) {
    const Sequence& s = d.sequences.at(id);
    if (s.audio.empty()) throw InputError(a.data, "sequence " + id + " has no audio");
    auto t = d.templates.find(s.subject);
    if (t == d.templates.end()) throw InputError(a.data, "no template for subject " + s.subject);
    if (static_cast<int64_t>(t->second.positions.size()) != vd)
      throw InputError(a.data, "subject " + s.subject + " has " + std::to_string(t->second.vertices) +
                                   " vertices but the model predicts " + std::to_string(vd / 3));
  }
  // The (file name, one-hot index) of each sequence's predictions.
  Plan plan;
  size_t files = 0;
  if (c.rule == kRuleSeenSelf) {
    std::vector<std::string> data_subjects;
    for (const auto& [name, tmpl] : d.templates) data_subjects.push_back(name);
    c.subjects = condition_subjects(m.num_conditions(), m.train_subjects(), data_subjects, c.subjects_source);
    for (const std::string& id : ids)
      for (int k : seen_self_unseen_all(d.sequences.at(id).subject, c.subjects))
        plan[id].emplace_back(id + "_condition_" + c.subjects[static_cast<size_t>(k)] + ".npy", k);
  } else {
    for (const std::string& id : ids) plan[id].emplace_back(id + ".npy", c.index);
  }
  for (const auto& [id, v] : plan) files += v.size();
  if (a.shard) return run_dataset_shard(a, m, c, record, d, ids, plan, files, t0);
  std::error_code ec;
  if (fs::exists(a.out, ec) && !fs::is_empty(a.out, ec) && !a.force)
    throw InputError(a.out, "output folder exists and is not empty (use " + option_ref("force") + " to replace it)");
  preprocess::TempDir tmp{fs::path(a.out + ".tmp-" + std::to_string(getpid()))};
  // std::filesystem throws its own exception type; a read-only or missing parent folder is an
  // IOError naming the output like every other write failure (exit 2, not an internal error).
  if (!fs::create_directories(tmp.path, ec) && ec) throw IOError(a.out, "cannot create the output folder: " + ec.message());
  Progress bar("run", static_cast<int64_t>(files), a.progress && Progress::default_enabled());
  RunSummary sum;
  predict_files(m, c, d, ids, plan, sum, bar, [&](const std::string& name, const std::vector<float>& out, int64_t T) {
    try {
      io::write_npy((tmp.path / name).string(), out.data(), {T, vd});
    } catch (const IOError& e) {
      // Name the file as the user will look for it, not inside the temporary folder.
      throw IOError((fs::path(a.out) / name).string(), e.reason());
    }
  });
  // DIR/run.json: inside the folder, so that it moves (and is replaced) with the predictions it
  // describes; every reader of prediction folders takes only .npy files and mesh sub-folders.
  nlohmann::json rec = record();  // joins the model hash, computed while the model ran
  record_counts(rec, c, ids.size(), files);
  try {
    write_file_atomic(run_record_path(tmp.path.string(), true), rec.dump(2) + "\n");
  } catch (const IOError& e) {
    throw IOError(run_record_path(a.out, true), e.reason());
  }
  check_interrupted();
  preprocess::move_folder_into_place(tmp, a.out, a.force);
  sum.record = std::move(rec);
  char line[512];
  if (c.rule == kRuleSeenSelf)
    std::snprintf(line, sizeof line, "predicted %zu sequences of split '%s' in %zu files (%lld frames, conditions: %s) in %.2f s → %s",
                  ids.size(), a.split.c_str(), files, static_cast<long long>(sum.frames), kRuleSeenSelf, seconds_since(t0),
                  a.out.c_str());
  else
    std::snprintf(line, sizeof line, "predicted %zu sequences (%lld frames) of split '%s' in %.2f s → %s", ids.size(),
                  static_cast<long long>(sum.frames), a.split.c_str(), seconds_since(t0), a.out.c_str());
  sum.message = line;
  return sum;
}

}  // namespace

std::pair<std::string, std::string> official_condition_rule(const std::string& arch) {
  if (arch == "imitator")
    return {kRuleFixed, "bala1144/Imitator imitator/test/test_model_voca.py @ f7bfa82 (run_loop_with_condition_test: "
                        "condition_id 2 for every sequence)"};
  if (arch == "codetalker")
    return {kRuleSeenSelf, "Doubiiu/CodeTalker main/test_pred.py @ 1b7cb95 (test(): a subject in train_subjects on "
                           "itself, any other on every training subject)"};
  return {kRuleSeenSelf, "EvelynFan/FaceFormer main.py @ dfaea81 (test(): a subject in train_subjects on itself, any "
                         "other on every training subject)"};
}

std::vector<int> seen_self_unseen_all(const std::string& subject, const std::vector<std::string>& train_subjects) {
  auto it = std::find(train_subjects.begin(), train_subjects.end(), subject);
  if (it != train_subjects.end()) return {static_cast<int>(it - train_subjects.begin())};
  std::vector<int> all(train_subjects.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  return all;
}

RunRecordRequest model_record_request(const runner::Model& m) {
  const runner::LoadInfo& info = m.loaded();
  if (info.files.empty())
    throw std::logic_error("model_record_request: the model was not loaded by runner::load_model");
  const runner::LoadedFile& file = info.files.front();
  RunRecordRequest q;
  q.model = file.path;
  q.arch = m.arch();
  const runner::ImitatorModel* im = runner::as_imitator(m);
  q.first_token = im ? im->config().first_token : "";
  if (im && runner::imitator_config_inferred(m))
    q.first_token_source = "inferred: a checkpoint without a lipbench config runs the released loop, as "
                           "tools/export_imitator.py writes it (docs/RUNNER.md \"A released checkpoint, directly\")";
  q.model_metadata = file.metadata;
  q.model_sha256 = file.sha256;
  return q;
}

nlohmann::json weights_record(const runner::Model& m) {
  nlohmann::json weights = nlohmann::json::array();
  for (const runner::LoadedFile& f : m.loaded().files) {
    if (!f.sha256.valid())
      throw std::logic_error("weights_record: " + f.path + " was loaded without LoadOptions::hash");
    weights.push_back({{"path", f.path}, {"sha256", f.sha256.get()}});
  }
  return weights;
}

RunSummary run(const RunRequest& a) {
  const int threads = a.threads > 0 ? a.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  runner::set_runner_threads(threads);
  runner::LoadOptions lo;
  lo.arch = a.arch;
  lo.dataset = a.dataset;
  lo.vqvae = a.vqvae;
  lo.config = a.config;
  // Every weights file is hashed for run.json (or found in the hash cache) while the model runs,
  // from the file the loader mapped: the record reads no file again (runner::LoadInfo).
  lo.hash = default_hash_cache();
  std::unique_ptr<runner::Model> m = runner::load_model(a.model, lo);
  Conditioning c = choose_conditions(a, *m);
  if (a.shard && a.data.empty())
    throw OptionError("shard", "splits the sequences of a dataset split; give " + option_ref("data") + " D (one " +
                                   option_ref("audio") + " file is not split)");
  if (!a.data.empty() && (!a.audio.empty() || !a.templ.empty() || !a.subject.empty()))
    throw InputError("lipbench run", option_ref("data") + " runs a whole split; do not combine it with " + option_ref("audio") + "/" + option_ref("template") + "/" + option_ref("subject"));
  // The provenance record (pipeline/run_provenance.hpp), built when it is written.
  RunRecordRequest q = model_record_request(*m);
  q.command_line = a.command_line;
  q.style = c.label;
  q.inputs = a.data.empty() ? nlohmann::json{{"audio", a.audio}, {"template", a.templ}}
                            : nlohmann::json{{"data", a.data}, {"split", a.split}};
  if (!a.subject.empty()) q.inputs["subject"] = a.subject;
  auto record = [&]() {
  nlohmann::json rec = run_record(q);
  if (!c.condition.is_null()) rec["condition"] = c.condition;
  rec["arch"] = m->arch();
  rec["dataset"] = m->dataset();
  rec["fps"] = m->fps();
  rec["weights"] = weights_record(*m);
  const auto [official, official_source] = official_condition_rule(m->arch());
  nlohmann::json cond = {{"rule", c.rule}};
  if (!a.onehot.empty())
    cond["chosen_by"] = "--subject-onehot";
  else if (!a.condition.empty())
    cond["chosen_by"] = "--condition";
  else if (!a.condition_rule.empty())
    cond["chosen_by"] = "--condition-rule";
  else if (a.data.empty())
    cond["chosen_by"] = "default (audio mode: condition 2)";
  else
    cond["chosen_by"] = "the family's official test script: " + official_source;
  rec["conditions"] = std::move(cond);
  return rec;
  };
  return a.data.empty() ? run_single(a, *m, c, record) : run_dataset(a, *m, c, record);
}

}  // namespace lipbench::pipeline
