#include "pipeline/ablate.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/progress.hpp"
#include "core/signals.hpp"
#include "core/strings.hpp"
#include "core/version.hpp"
#include "io/audio.hpp"
#include "io/dataset_loader.hpp"
#include "io/npy.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/merge_ablation.hpp"
#include "pipeline/result_paths.hpp"
#include "pipeline/plot_data.hpp"
#include "preprocess/output_folder.hpp"
#include "preprocess/references.hpp"
#include "reports/ablation_table.hpp"
#include "reports/headless.hpp"
#include "reports/plot.hpp"
#include "runner/adapt.hpp"
#include "runner/imitator.hpp"

namespace lipbench::pipeline {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

/// One row of the table: a motion decoder (style + basis) and what produced it.
struct Variant {
  std::string key;    ///< file stem: refs_4, stage_style
  std::string label;  ///< row label: "4 reference sequences", "after stage 1 (style)"
  json ablation;      ///< {"kind": "refs", "refs": 4} / {"kind": "stages", "stage": "style"}
  runner::MotionDecoder motion;
  std::vector<float> style;
  json log;           ///< adaptation log (stages, losses, references)
};

std::vector<int> parse_counts(const std::string& s, const char* option) {
  std::vector<int> out;
  for (const std::string& t : split_commas(s)) {
    size_t used = 0;
    long v = 0;
    try {
      v = std::stol(t, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != t.size() || v < 1 || v > 100000) throw OptionError(option, "expected comma-separated counts ≥ 1, got '" + s + "'");
    out.push_back(static_cast<int>(v));
  }
  if (out.empty()) throw OptionError(option, "no counts given");
  return out;
}

Variant adapted(const runner::MotionDecoder& start, const runner::AdaptState& r) {
  Variant v;
  v.motion = start;
  v.motion.final_weight = r.final_weight;
  v.motion.final_bias = r.final_bias;
  v.style = r.style;
  return v;
}

/// `ablate --shard` into a folder shared with the other shards: refused when it holds a complete
/// sweep (its tables) or the results of a split into another number of shards, unless --force
/// (which removes the complete sweep's tables and figure: they no longer describe the folder).
void check_shard_folder(const AblateRequest& a, const Shard& shard) {
  std::error_code ec;
  if (!fs::is_directory(a.out, ec)) return;
  std::set<std::string> present;  // sorted: the file named is the same on every file system
  for (fs::directory_iterator it(a.out, ec), end; !ec && it != end; it.increment(ec)) present.insert(it->path().filename().string());
  char suffix[32];
  std::snprintf(suffix, sizeof suffix, "-of-%04d.json", shard.count);
  for (const std::string& f : present) {
    const fs::path p = fs::path(a.out) / f;
    const bool table = f.rfind("table1.", 0) == 0 || f.rfind("table2.", 0) == 0 || f == "figure1.png" || f == "figure2.png";
    if (table && !a.force)
      throw InputError(p.string(), "the output folder holds a complete sweep; a shard adds to a folder of shards (use " +
                                       option_ref("force") + " to remove its tables and add the shard)");
    const bool other_split = f.rfind("ablation.shard-", 0) == 0 && (f.size() < std::strlen(suffix) ||
                                                                    f.compare(f.size() - std::strlen(suffix), std::strlen(suffix), suffix) != 0);
    if (other_split && !a.force)
      throw InputError(p.string(), "is the result of a shard of another split (this one is " + shard.text() +
                                       "): the folder holds another sharded sweep (use " + option_ref("force") +
                                       " to add to it all the same)");
  }
}

/// Moves `from` onto `to` (a file or a folder), replacing what is there: a re-run of a shard
/// replaces its own outputs. A folder is swapped with a rename each way.
void replace_path(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  if (fs::is_directory(to, ec)) {
    const fs::path old = to.string() + ".old-" + std::to_string(getpid());
    fs::rename(to, old, ec);
    if (ec) throw IOError(to.string(), "cannot replace it: " + ec.message());
    fs::rename(from, to, ec);
    if (ec) throw IOError(to.string(), "cannot move it into place: " + ec.message());
    fs::remove_all(old, ec);
    return;
  }
  fs::rename(from, to, ec);
  if (ec) throw IOError(to.string(), "cannot move it into place: " + ec.message());
}

}  // namespace

std::vector<AblationJob> ablation_jobs(const std::string& kind, const std::string& refs_list) {
  std::vector<AblationJob> jobs;
  if (kind == "refs") {
    std::set<int> seen;
    for (int n : parse_counts(refs_list, "refs")) {
      if (!seen.insert(n).second) throw OptionError("refs", "the count " + std::to_string(n) + " is given twice");
      jobs.push_back({"refs_" + std::to_string(n), {"refs_" + std::to_string(n)}});
    }
  } else {
    jobs.push_back({"stage_initial", {"stage_initial"}});
    jobs.push_back({"stages", {"stage_style", "stage_basis"}});
  }
  return jobs;
}

AblateResult run_ablate(const AblateRequest& a) {
  const AdaptRequest aa = with_protocol_defaults(a.adapt);
  runner::AdaptSettings base = settings_from(aa);
  if (aa.data.empty()) throw OptionError("data", "is required");
  if (aa.subject.empty()) throw OptionError("subject", "is required");
  std::vector<int> counts = a.kind == "refs" ? parse_counts(a.refs_list, "refs") : std::vector<int>{a.stage_refs};
  if (a.kind == "stages" && a.stage_refs < 1) throw OptionError("refs", "must be ≥ 1");
  if (a.kind == "stages" && (base.stages.size() != 2 || base.stages[0] != "style" || base.stages[1] != "basis"))
    throw OptionError("stages", "ablate stages runs style then basis; give " + option_ref("epochs") + " for both");
  // The jobs this process runs: all of them, or the shard's share of their sorted ids.
  const std::vector<AblationJob> jobs = a.shard ? ablation_jobs(a.kind, a.refs_list) : std::vector<AblationJob>{};
  std::set<std::string> mine;
  if (a.shard) {
    std::vector<std::string> ids;
    for (const AblationJob& j : jobs) ids.push_back(j.id);
    for (size_t i : shard_select(ids, *a.shard, "ablation jobs")) mine.insert(ids[i]);
    check_shard_folder(a, *a.shard);
  } else if (fs::exists(a.out) && !fs::is_empty(a.out) && !a.force) {
    throw InputError(a.out, "output folder exists and is not empty (use " + option_ref("force") + " to replace it)");
  }
  auto runs = [&](const std::string& job) { return !a.shard || mine.count(job) > 0; };

  runner::set_runner_threads(base.threads);
  runner::ImitatorModel model = runner::ImitatorModel::load(aa.model);
  const runner::MotionDecoder& start = model.motion();
  io::LoadOptions lo;
  lo.load_audio = true;
  lo.load_regions = true;
  Dataset d = io::load_dataset(aa.data, lo);
  const std::vector<int32_t> lip = adaptation_lip_region(aa, d);
  // Test sentences of the subject.
  std::vector<std::string> tests;
  try {
    for (const std::string& id : io::split_ids(d, a.test_split))
      if (d.sequences.at(id).subject == aa.subject) tests.push_back(id);
  } catch (const InputError& e) {
    throw OptionError("test_split", e.what());
  }
  if (tests.empty())
    throw InputError(aa.data, "subject '" + aa.subject + "' has no sequences in split '" + a.test_split + "'");
  const std::string figure_seq = a.sequence.empty() ? tests.front() : a.sequence;
  if (std::find(tests.begin(), tests.end(), figure_seq) == tests.end())
    throw OptionError("sequence", "'" + figure_seq + "' is not one of the subject's test sequences");
  // Validation sequences (held out of the draw), then the reference draw: the largest N; smaller
  // N are its prefixes (preprocess/references.hpp).
  std::string val_source = "none";
  const std::vector<std::string> val_ids = validation_ids(aa, d, &val_source);
  for (const std::string& id : val_ids)
    if (std::find(tests.begin(), tests.end(), id) != tests.end())
      throw OptionError("val_sentences", "validation sequence " + id + " is also a test sequence");
  const int nmax = *std::max_element(counts.begin(), counts.end());
  preprocess::ReferenceSelection sel = preprocess::select_reference_set(d, aa.subject, nmax, aa.seed, "adapt", val_ids);
  for (const std::string& id : sel.ids)
    if (std::find(tests.begin(), tests.end(), id) != tests.end())
      throw InputError(aa.data, "reference " + id + " is also a test sequence");

  const std::vector<float> style0 = start.style_for_condition(aa.condition);
  std::vector<runner::AdaptSequence> all_refs = dataset_references(aa, model, d, sel.ids, nullptr, aa.cache_dropout, 0);
  const std::vector<runner::AdaptSequence> val = dataset_references(aa, model, d, val_ids, nullptr, 0, 0);
  settle_selection(aa, !val.empty(), base);

  std::vector<Variant> vars;
  const bool progress_on = aa.progress && Progress::default_enabled();
  auto progress = [&](const std::string& what) {
    return [what, progress_on, bar = std::shared_ptr<Progress>()](const runner::EpochReport& e) mutable {
      check_interrupted();
      if (e.epoch == 1) bar = std::make_shared<Progress>(what + " " + e.stage, e.epochs, progress_on);
      bar->set_status("loss " + fmt_loss(e.loss) + (std::isnan(e.val_loss) ? "" : ", val " + fmt_loss(e.val_loss)));
      bar->tick();
      if (e.last) bar->done();
    };
  };
  auto log_of = [&](const runner::AdaptResult& r, const std::vector<runner::AdaptSequence>& refs, size_t nstages) {
    runner::AdaptResult part = r;
    part.stages.resize(std::min(nstages, part.stages.size()));
    json l = adaptation_record(part, refs, val_ids);
    l["validation_source"] = val_source;
    l["settings"] = settings_record(aa, base, lip.size());
    return l;
  };
  if (a.kind == "refs") {
    for (int n : counts) {
      if (!runs("refs_" + std::to_string(n))) continue;
      std::vector<runner::AdaptSequence> refs(all_refs.begin(), all_refs.begin() + n);
      runner::AdaptResult r =
          runner::adapt(start, style0, refs, lip, base, progress("refs=" + std::to_string(n)), val, {},
                        first_visit_features(aa, model, d, refs, val, style0));
      Variant v = adapted(start, r.stages.back().state);
      v.key = "refs_" + std::to_string(n);
      v.ablation = {{"kind", "refs"}, {"refs", n}};
      v.label = reports::ablation_label(v.ablation);
      v.log = log_of(r, refs, r.stages.size());
      vars.push_back(std::move(v));
    }
  } else {
    Variant init;
    init.motion = start;
    init.style = style0;
    init.key = "stage_initial";
    init.ablation = {{"kind", "stages"}, {"stage", "initial"}};
    init.label = reports::ablation_label(init.ablation);
    init.log = {{"stages", json::array()}, {"references", json::array()}};
    if (runs("stage_initial")) vars.push_back(init);
  }
  if (a.kind != "refs" && runs("stages")) {
    // One two-stage run (as `lipbench adapt`); the rows are the states its stages end in.
    runner::AdaptResult r = runner::adapt(start, style0, all_refs, lip, base, progress("stages"), val, {},
                                          first_visit_features(aa, model, d, all_refs, val, style0));
    Variant v1 = adapted(start, r.stages[0].state);
    v1.key = "stage_style";
    v1.ablation = {{"kind", "stages"}, {"stage", "style"}};
    v1.label = reports::ablation_label(v1.ablation);
    v1.log = log_of(r, all_refs, 1);
    Variant v2 = adapted(start, r.stages[1].state);
    v2.key = "stage_basis";
    v2.ablation = {{"kind", "stages"}, {"stage", "basis"}};
    v2.label = reports::ablation_label(v2.ablation);
    v2.log = log_of(r, all_refs, 2);
    vars.push_back(std::move(v1));
    vars.push_back(std::move(v2));
  }

  // Predictions of the subject's test sentences for every variant (viseme features computed once
  // when they do not depend on the style).
  preprocess::TempDir tmp{fs::path(a.out + ".tmp-" + std::to_string(getpid()))};
  fs::create_directories(tmp.path / "pred");
  fs::create_directories(tmp.path / "results");
  fs::create_directories(tmp.path / "logs");
  const Template& tmpl = d.templates.at(aa.subject);
  std::map<std::string, std::vector<float>> audio16;
  for (const std::string& id : tests) {
    const Sequence& s = d.sequences.at(id);
    if (s.audio.empty()) throw InputError(s.source, "sequence " + id + " has no audio");
    audio16[id] = io::resample_samples(s.audio, s.sample_rate, 16000);
  }
  std::map<std::string, std::vector<float>> shared_features;
  if (!model.features_depend_on_style())
    for (const std::string& id : tests)
      shared_features[id] = model.viseme_features(audio16[id].data(), audio16[id].size());
  Progress bar("predict", static_cast<int64_t>(vars.size() * tests.size()), a.progress && Progress::default_enabled());
  for (const Variant& v : vars) {
    const fs::path dir = tmp.path / "pred" / v.key;
    fs::create_directories(dir);
    for (const std::string& id : tests) {
      check_interrupted();
      std::vector<float> f = model.features_depend_on_style()
                                 ? model.viseme_features(audio16[id].data(), audio16[id].size(), nullptr, v.style.data())
                                 : shared_features[id];
      const std::vector<float> out = v.motion.vertices(f, v.style.data(), tmpl.positions.data());
      const int64_t T = static_cast<int64_t>(out.size()) / v.motion.vertice_dim;
      io::write_npy((dir / (id + ".npy")).string(), out.data(), {T, v.motion.vertice_dim});
      bar.tick();
    }
  }
  bar.done();

  // Evaluation of each variant, as `lipbench eval --split <test> --subject S` would.
  json provenance = {{"model", aa.model},
                     {"data", aa.data},
                     {"subject", aa.subject},
                     {"condition", aa.condition},
                     {"selection", sel.to_json()},
                     {"test_sequences", tests},
                     {"validation", val_ids},
                     {"settings", settings_record(aa, base, lip.size())},
                     {"lipbench", {{"version", kVersion}, {"command", aa.command_line}}}};
  std::vector<json> results;
  for (const Variant& v : vars) {
    EvalRequest ea;
    ea.data = aa.data;
    ea.pred = (tmp.path / "pred" / v.key).string();
    ea.split = a.test_split;
    ea.subject = aa.subject;
    ea.threads = base.threads;
    ea.progress = false;
    ea.command_line = aa.command_line;
    EvalRun r = evaluate_predictions(ea);
    r.json["ablation"] = v.ablation;
    r.json["method"] = v.label;
    r.json["pred"]["path"] = (fs::path(a.out) / "pred" / v.key).string();
    record_absolute_paths(r.json);  // pred.abs_path too names where they end up
    // The predictions were scored in the temporary folder; name them where they end up.
    const std::string tmp_prefix = tmp.path.string(), final_prefix = fs::path(a.out).string();
    for (auto& q : r.json["sequences"]) {
      const std::string f = q.value("pred_file", "");
      if (f.rfind(tmp_prefix, 0) == 0) q["pred_file"] = final_prefix + f.substr(tmp_prefix.size());
    }
    write_file_atomic((tmp.path / "results" / (v.key + ".json")).string(), r.json.dump(1) + "\n");
    json log = v.log;
    log["ablation"] = v.ablation;
    log["provenance"] = provenance;
    write_file_atomic((tmp.path / "logs" / (v.key + ".log.json")).string(), log.dump(1) + "\n");
    results.push_back(std::move(r.json));
  }
  if (a.shard) {
    // A shard: its variants' outputs join the common folder, each replacing a re-run's, and last
    // the shard's result, which marks it done (pipeline/merge_ablation.hpp).
    json all_jobs = json::array();
    for (const AblationJob& j : jobs) all_jobs.push_back({{"id", j.id}, {"rows", j.rows}});
    json by_key = json::object();
    for (size_t i = 0; i < vars.size(); ++i) by_key[vars[i].key] = results[i];
    const json shard_result = {{"format", kAblationShardFormat},
                               {"kind", a.kind},
                               {"provenance", provenance},
                               {"jobs", all_jobs},
                               {"results", by_key},
                               {"shard", {{"kind", "ablate"},
                                          {"index", a.shard->index},
                                          {"count", a.shard->count},
                                          {"unit", "adaptation job"},
                                          {"jobs", std::vector<std::string>(mine.begin(), mine.end())}}}};
    const std::string name = ablation_shard_name(*a.shard);
    write_file_atomic((tmp.path / name).string(), shard_result.dump(1) + "\n");
    check_interrupted();
    std::error_code ec;
    for (const char* sub : {"pred", "results", "logs"}) {
      fs::create_directories(fs::path(a.out) / sub, ec);
      if (ec) throw IOError((fs::path(a.out) / sub).string(), "cannot create the folder: " + ec.message());
    }
    if (a.force)
      for (const std::string f : {"table1.md", "table1.csv", "table1.tex", "table1.json", "table2.md", "table2.csv",
                                  "table2.tex", "table2.json", "figure1.png", "figure2.png"})
        fs::remove(fs::path(a.out) / f, ec);
    for (const Variant& v : vars) {
      replace_path(tmp.path / "pred" / v.key, fs::path(a.out) / "pred" / v.key);
      replace_path(tmp.path / "results" / (v.key + ".json"), fs::path(a.out) / "results" / (v.key + ".json"));
      replace_path(tmp.path / "logs" / (v.key + ".log.json"), fs::path(a.out) / "logs" / (v.key + ".log.json"));
    }
    replace_path(tmp.path / name, fs::path(a.out) / name);
    AblateResult r;
    r.table_stem = a.kind == "refs" ? "table1" : "table2";
    r.shard_file = (fs::path(a.out) / name).string();
    r.jobs.assign(mine.begin(), mine.end());
    return r;
  }
  // Table 1 / Table 2 in the Imitator paper's layout (reports/ablation_table.hpp owns them).
  const reports::AblationFiles tables = reports::ablation_table_files(a.kind, results, provenance);
  const std::string stem = (tmp.path / (a.kind == "refs" ? "table1" : "table2")).string();
  write_file_atomic(stem + ".md", tables.markdown);
  write_file_atomic(stem + ".csv", tables.csv);
  write_file_atomic(stem + ".tex", tables.latex);
  write_file_atomic(stem + ".json", tables.json);
  const std::string& table = tables.markdown;

  // Fig. 1 / Fig. 2: lip distance over one test sequence for every variant, ground truth in red.
  {
    EvalRequest ea;
    ea.data = aa.data;
    ea.split = a.test_split;
    std::vector<std::string> preds, names;
    for (const Variant& v : vars) {
      preds.push_back((tmp.path / "pred" / v.key).string());
      names.push_back(v.label);
    }
    reports::LipDistanceCurves c = pipeline::lip_distance_curves(ea, d, preds, names, figure_seq, false);
    reports::LineChart chart = reports::lip_distance_chart(c);
    chart.title = (a.kind == "refs" ? "Lip distance vs. number of reference sequences — " : "Lip distance per adaptation stage — ") +
                  figure_seq;
    reports::HeadlessDisplay x;
    reports::render_line_chart(chart, (tmp.path / (a.kind == "refs" ? "figure1.png" : "figure2.png")).string());
  }
  check_interrupted();
  preprocess::move_folder_into_place(tmp, a.out, a.force);
  AblateResult r;
  r.table_markdown = table;
  r.table_stem = a.kind == "refs" ? "table1" : "table2";
  r.figure = a.kind == "refs" ? "figure1.png" : "figure2.png";
  return r;
}

}  // namespace lipbench::pipeline
