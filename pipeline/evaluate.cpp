#include "pipeline/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <thread>

#include "core/error.hpp"
#include "core/sha256.hpp"
#include "core/strings.hpp"
#include "core/file_hash.hpp"
#include "io/dataset_loader.hpp"
#include "io/flame_model.hpp"
#include "io/mead_layout.hpp"
#include "io/npy.hpp"
#include "io/predictions.hpp"
#include "io/regions.hpp"
#include "metrics/sequence_scorer.hpp"
#include "metrics/alignment.hpp"
#include "metrics/lip_distance.hpp"
#include "metrics/slcc.hpp"
#include "pipeline/eval_result.hpp"
#include "pipeline/prediction_checks.hpp"
#include "pipeline/printed_scale.hpp"
#include "pipeline/result_paths.hpp"
#include "pipeline/run_provenance.hpp"
#include "pipeline/sample_metrics.hpp"
#include "pipeline/slcc_eval.hpp"
#include "pipeline/shard.hpp"
#include "preprocess/mead_layout.hpp"

namespace lipbench::pipeline {
namespace {

/// A short manifest hash of the ground truth: the files that were read, with sizes (hashing the
/// GB-sized vertex data would dominate eval's run time). Documented in docs/CLI.md.
std::string data_manifest_sha256(const Dataset& d, const std::vector<std::string>& ids) {
  namespace fs = std::filesystem;
  std::set<std::string> files;
  for (const auto& id : ids) files.insert(d.sequences.at(id).source);
  if (!d.regions_source.empty()) files.insert(d.regions_source);
  Sha256 h;
  for (const auto& f : files) {
    std::error_code ec;
    auto size = fs::file_size(f, ec);
    std::string line = fs::path(f).filename().string() + " " + std::to_string(ec ? 0 : size) + "\n";
    h.update(line.data(), line.size());
  }
  for (const auto& id : ids) {
    std::string line = id + " " + std::to_string(d.sequences.at(id).vertices.frames) + "\n";
    h.update(line.data(), line.size());
  }
  return h.hex();
}

}  // namespace

void apply_layout_defaults(EvalRequest& r, const Dataset& d) {
  const io::LayoutDefaults layout = io::layout_defaults(d);
  if (layout.pred_fps > 0 && !r.pred_fps_given) r.pred_fps = layout.pred_fps;
  if (!layout.upper_face.empty() && r.upper_face == EvalRequest{}.upper_face) r.upper_face = layout.upper_face;
}

namespace {

/// Per scored file of a folder, its numpy dtype name and whether it is wider than float32 (the
/// `pred` block's "dtype" and "rounded_to_float32", pipeline/eval_result.cpp); empty for stores
/// and mesh folders (their readers convert to float32).
std::vector<std::pair<std::string, bool>> scored_dtypes(const io::PredictionSet& ps, const std::vector<io::PredictionFile>& files,
                                                        const std::vector<io::DType>& loaded) {
  std::vector<std::pair<std::string, bool>> out;
  if (ps.kind != "folder") return out;
  for (size_t i = 0; i < files.size(); ++i) {
    // The dtype the scorer's load read (no second open); a file it did not load is read again.
    const io::DType t = i < loaded.size() && loaded[i].kind != 0 ? loaded[i] : io::read_npy_header(files[i].path).dtype;
    out.emplace_back(io::dtype_name(t), t.itemsize > 4 || (t.kind != 'f' && t.itemsize >= 4));
  }
  return out;
}

/// The predictions of one evaluation, as the scoring engine asks for them (metrics::PredictionSource):
/// scored file i loaded, converted and sanity-checked (pipeline/prediction_checks.hpp). A
/// memory-mapped file is not scanned at load: the engine copies its frames out and checks them
/// (metrics/scoring_engine.cpp). What the loads find (the rates --pred-resample interpolated
/// from, each file's dtype) is kept for the provenance.
class CheckedPredictions final : public metrics::PredictionSource {
 public:
  CheckedPredictions(const io::PredictionSet& set, const std::vector<io::PredictionFile>& files, const Dataset& data,
                     const PredictionConventions& conventions, int64_t vertices)
      : set_(set), files_(files), data_(data), conventions_(conventions), vertices_(vertices),
        dtypes_(files.size(), io::DType{'|', 0, 0}) {
    if (conventions_.params) {  // the scoring order: parameter files' identities computed a few at a time
      std::vector<std::string> paths;
      for (const auto& f : files_) paths.push_back(f.path);
      conventions_.params->plan(paths);
    }
  }

  /// Keep each prediction as the engine scored it (the sample metrics read them again).
  void keep_scored() { kept_.resize(files_.size()); }
  /// Compute SLCC's lip intensity of each prediction as loaded (pipeline/slcc_eval.hpp).
  void keep_lip_intensity() { lip_.assign(files_.size(), std::nan("")); }

  metrics::LoadedPrediction load(size_t i) override {
    const io::PredictionFile& f = files_[i];
    const Sequence& s = data_.sequences.at(f.id);
    auto t = data_.templates.find(s.subject);
    const Template* tmpl = t != data_.templates.end() ? &t->second : nullptr;
    CheckedPrediction p = load_checked_prediction(set_, f, s, data_.fps, tmpl, conventions_, vertices_, /*scan_finite=*/false);
    if (p.resampled_from > 0) resampled_.add(p.resampled_from);
    dtypes_[i] = p.dtype;  // one slot per file: the engine's threads never share one
    return metrics::LoadedPrediction{std::move(p.vertices), p.fps};
  }

  void scored(size_t i, const metrics::LoadedPrediction& prediction, const metrics::AlignedPair& aligned) override {
    if (!kept_.empty()) kept_[i] = ScoredPrediction{prediction.vertices, aligned};  // one slot per file
    if (!lip_.empty()) lip_[i] = metrics::slcc_lip_intensity(prediction.vertices, metrics::slcc_mouth_map());
  }
  /// SLCC without any engine metric: loads every file and takes its lip intensity.
  void lip_intensity_without_scoring() {
    for (size_t i = 0; i < files_.size(); ++i)
      lip_[i] = metrics::slcc_lip_intensity(load(i).vertices, metrics::slcc_mouth_map());
  }
  /// After keep_lip_intensity() and the scoring: file i's lip intensity.
  const std::vector<double>& lip_intensity() const noexcept { return lip_; }

  /// The rates --pred-resample interpolated from (pred.resample).
  const ResampleLog& resampled() const noexcept { return resampled_; }
  /// Each file's dtype as its load read it with the header (pred.dtype); kind 0: not loaded.
  const std::vector<io::DType>& dtypes() const noexcept { return dtypes_; }
  /// After keep_scored() and the scoring: file i as the engine loaded and aligned it.
  const std::vector<ScoredPrediction>& kept() const noexcept { return kept_; }

 private:
  const io::PredictionSet& set_;
  const std::vector<io::PredictionFile>& files_;
  const Dataset& data_;
  const PredictionConventions conventions_;
  const int64_t vertices_;
  ResampleLog resampled_;
  std::vector<io::DType> dtypes_;
  std::vector<ScoredPrediction> kept_;
  std::vector<double> lip_;
};

/// Some sequence of `ps` has files of more than one condition.
bool several_conditions(const io::PredictionSet& ps) {
  return std::any_of(ps.by_id.begin(), ps.by_id.end(), [](const auto& kv) {
    return std::any_of(kv.second.begin(), kv.second.end(),
                       [&](const io::PredictionFile& f) { return f.condition != kv.second.front().condition; });
  });
}

/// What the regions stage found: the regions the metrics read and where they came from.
struct EvalRegions {
  io::RegionSet set;                                              ///< the regions file's, plus --region files
  std::vector<std::pair<std::string, std::string>> named_files;   ///< --region NAME=FILE, as given
  std::optional<Region> lips, upper;                              ///< what the lip and upper-face metrics read
};

/// Some metric of `names` reads a region of kind `kind`.
bool needs_region(const std::vector<std::string>& names, metrics::RegionKind kind) {
  return std::any_of(names.begin(), names.end(), [&](const std::string& n) { return metrics::metric_info(n).region == kind; });
}

/// `names` without the metrics that read regions of kind `kind`.
void drop_metrics_of(std::vector<std::string>& names, metrics::RegionKind kind) {
  names.erase(std::remove_if(names.begin(), names.end(),
                             [&](const std::string& n) { return metrics::metric_info(n).region == kind; }),
              names.end());
}

/// Stage 1, regions: the regions file (--regions, else the data's own) with the --region files,
/// the lip and upper-face regions the metrics `names` read. With --metrics all, FDD is dropped
/// from `names` (a warning) when the data has no upper-face regions. Records them in `prov`.
EvalRegions select_regions(const EvalRequest& req, const Dataset& d, const ProtocolPreset* protocol, int64_t vertices,
                           std::vector<std::string>& names, reports::Provenance& prov, std::vector<std::string>& warnings) {
  const bool all_metrics = req.metrics == "all";
  EvalRegions r;
  r.named_files = io::parse_region_files(req.region_files);
  if (!req.regions.empty()) {
    r.set = io::read_regions(req.regions, vertices);
  } else if (!d.regions.empty()) {
    r.set.regions = d.regions;
    r.set.lip_pair = d.lip_pair;
    r.set.source = d.regions_source;
    io::check_regions(r.set, vertices);
  } else if (r.named_files.empty() &&
             (needs_region(names, metrics::RegionKind::kLips) || needs_region(names, metrics::RegionKind::kUpperFace))) {
    throw InputError(req.data, "no regions file found beside the data (regions.json, masks.pkl); pass " + option_ref("regions") + " "
                             "FLAME_masks.pkl|regions.json|index file, or " + option_ref("region") + " NAME=FILE");
  }
  io::add_region_files(r.set, r.named_files, vertices);
  // A preset names its regions; a folder that names them otherwise gets them with --region.
  auto check_named = [&](const std::vector<std::string>& parts) {
    for (const auto& n : parts)
      if (protocol && !r.set.regions.count(n)) {
        std::string has;
        for (const auto& [k, region] : r.set.regions) has += (has.empty() ? "" : ", ") + k;
        throw InputError(r.set.source, "no region '" + n + "' (has: " + has + "), which protocol " + protocol->name +
                                        " reads; pass " + option_ref("region") + " " + n + "=FILE (an index file such as lve.txt / fdd.txt)");
      }
  };
  if (needs_region(names, metrics::RegionKind::kLips)) {
    check_named({req.lips_region});
    r.lips = r.set.at(req.lips_region);
    prov.regions["lips"] = reports::region_json(*r.lips);
  }
  if (needs_region(names, metrics::RegionKind::kUpperFace)) {
    std::vector<std::string> parts = split_commas(req.upper_face);
    const bool have = std::all_of(parts.begin(), parts.end(), [&](const std::string& p) { return r.set.regions.count(p) > 0; });
    if (have) {
      r.upper = io::region_union(r.set, parts);
      prov.regions["upper_face"] = reports::region_json(*r.upper);
    } else if (all_metrics) {
      warnings.push_back("no upper-face regions '" + req.upper_face + "' in " + r.set.source +
                         "; FDD metrics skipped (use --upper-face)");
      drop_metrics_of(names, metrics::RegionKind::kUpperFace);
    } else {
      check_named(parts);
      r.upper = io::region_union(r.set, parts);  // throws naming the missing region
    }
  }
  for (const auto& n : names) {
    const metrics::RegionKind kind = metrics::metric_info(n).region;
    if (kind == metrics::RegionKind::kLips || kind == metrics::RegionKind::kUpperFace) prov.metric_region[n] = metrics::to_string(kind);
  }
  return r;
}

/// Stage 1b, the lip distance's source (pipeline/lip_source.hpp) and the scorer's settings over
/// `regions` (which must outlive them). With --metrics all, lip_sync is dropped from `names` (a
/// warning) on a mesh with no known lip pair.
metrics::ScoreSettings score_settings(const EvalRequest& req, const Dataset& d, const EvalRegions& regions, int64_t vertices,
                                      std::vector<std::string>& names, reports::Provenance& prov,
                                      std::vector<std::string>& warnings) {
  metrics::ScoreSettings settings;
  settings.metrics = names;
  if (regions.lips) settings.lips = &regions.lips->indices;
  if (regions.upper) settings.upper_face = &regions.upper->indices;
  if (needs_region(names, metrics::RegionKind::kLipPair) && req.metrics == "all" && io::layout_defaults(d).lip_pair_optional &&
      req.lip_pair.empty() && req.landmarks.empty() && !regions.set.lip_pair) {
    warnings.push_back("no lip pair is known for the " + d.layout + " mesh (V = " + std::to_string(vertices) +
                       "); lip_sync skipped (pass --lip-pair U,L or --landmarks)");
    drop_metrics_of(names, metrics::RegionKind::kLipPair);
    settings.metrics = names;
  }
  if (needs_region(names, metrics::RegionKind::kLipPair)) {
    LipSource lip_source = resolve_lip_source(req, d, regions.set.lip_pair, regions.set.source, vertices);
    settings.lip_pair = lip_source.pair;
    settings.lip_landmarks = lip_source.landmarks;
    prov.lip_source = std::move(lip_source.provenance);
  }
  return settings;
}

/// What the match stage found: the prediction files to score and how they were chosen.
struct MatchedPredictions {
  io::PredictionSet set;                     ///< the folder or store, listed once
  std::vector<io::PredictionFile> scored;    ///< the files scored, each with ground truth (and in --split)
  std::set<std::string> conditions;          ///< with --condition all: every condition scored
  std::set<std::string> split_ids;           ///< with --split: the split's sequences
  bool all_conditions = false;               ///< --condition all (or a preset that scores every condition)
  bool one_sample = false;                   ///< --sample K
  bool by_sample = false;                    ///< several _sample_<k> files per sequence, all scored
  std::string protocol_conditions;           ///< how the preset chose the conditions (protocol block), or ""
  nlohmann::json coverage_reference;         ///< without --split: what the predictions cover (coverage block)
};

/// Without --split: the sequences `scored` should cover (the smallest split holding every scored
/// sequence, else every sequence of the data): the coverage block, and a warning for those without
/// a prediction.
nlohmann::json coverage_without_split(const EvalRequest& req, const Dataset& d, const std::vector<io::PredictionFile>& scored,
                                      std::vector<std::string>& warnings) {
  std::set<std::string> have;
  for (const auto& f : scored) have.insert(f.id);
  std::string ref_name;
  std::vector<std::string> ref;
  for (const auto& [name, members] : d.splits) {
    std::vector<std::string> ids = io::split_ids(d, name);
    if (ids.empty() || (!ref_name.empty() && ids.size() >= ref.size())) continue;
    const std::set<std::string> in(ids.begin(), ids.end());
    if (std::all_of(have.begin(), have.end(), [&](const std::string& id) { return in.count(id) > 0; })) {
      ref_name = name;
      ref = std::move(ids);
    }
  }
  if (ref_name.empty())
    for (const auto& [id, seq] : d.sequences) ref.push_back(id);
  std::vector<std::string> uncovered;
  for (const auto& id : ref)
    if (!have.count(id)) uncovered.push_back(id);
  const std::string of = ref_name.empty() ? "of " + req.data + " (no --split given, and they lie in no single split)"
                                          : "of split '" + ref_name + "' of " + req.data + " (no --split given)";
  if (!uncovered.empty()) {
    std::string list;
    for (size_t i = 0; i < uncovered.size() && i < 10; ++i) list += (i ? ", " : "") + uncovered[i];
    if (uncovered.size() > 10) list += ", ... (" + std::to_string(uncovered.size() - 10) + " more)";
    warnings.push_back("predictions cover " + std::to_string(ref.size() - uncovered.size()) + " of the " +
                       std::to_string(ref.size()) + " sequences " + of + ": " + std::to_string(uncovered.size()) +
                       " without a prediction: " + list + "; pass --split " + (ref_name.empty() ? "NAME" : ref_name) +
                       " to score a split and list what it misses");
  }
  return {{"reference", ref_name.empty() ? "all sequences" : "split '" + ref_name + "'"},
          {"reference_split", ref_name.empty() ? nlohmann::json(nullptr) : nlohmann::json(ref_name)},
          {"reference_sequences", ref.size()},
          {"covered", ref.size() - uncovered.size()},
          {"uncovered", uncovered}};
}

/// Stage 2, match: lists the predictions once, picks the condition and sample files, keeps those
/// with ground truth in --split; fills run.missing, run.unmatched and their notes and warnings.
/// A preset that scores every condition sets req.condition to "all".
MatchedPredictions match_predictions(EvalRequest& req, const Dataset& d, const ProtocolPreset* protocol, EvalRun& run) {
  MatchedPredictions m;
  m.set = io::scan_predictions(req.pred, scan_options(req));
  // A preset whose script scores every condition (CodeTalker's test-B output: <id>_condition_<train
  // subject> for each training subject) takes several conditions without --condition as "all".
  if (protocol && protocol->every_condition && req.condition.empty() && several_conditions(m.set)) {
    req.condition = "all";
    m.protocol_conditions = "every condition of each sequence scored (no --condition given), each (sequence, condition) "
                            "file one item: LVE pooled over the frames of all files, FDD the mean over them";
    run.notes.push_back("note: protocol " + protocol->name + ": the predictions have several conditions per sequence; "
                        "every condition is scored (--condition NAME scores one)");
  }
  m.all_conditions = req.condition == "all";
  if (req.sample < -1) throw OptionError("sample", "must be a sample number (0, 1, 2, ...), not " + std::to_string(req.sample));
  m.one_sample = req.sample >= 0;
  std::vector<io::PredictionFile> chosen;
  if (m.all_conditions) {
    for (const auto& [id, files] : m.set.by_id)
      for (const auto& f : files) {
        chosen.push_back(f);
        m.conditions.insert(f.condition);
      }
  } else {
    chosen = io::select_condition(m.set, req.condition);
  }
  if (m.one_sample) chosen = io::select_sample(m.set, chosen, req.sample);
  if (!req.split.empty())
    for (const auto& id : io::split_ids(d, req.split)) m.split_ids.insert(id);
  int outside_split = 0;
  std::set<std::string> unmatched;
  for (const auto& f : chosen) {
    if (!d.sequences.count(f.id)) {
      unmatched.insert(f.id);
      continue;
    }
    if (!req.split.empty() && !m.split_ids.count(f.id)) {
      ++outside_split;
      continue;
    }
    m.scored.push_back(f);
  }
  run.unmatched.assign(unmatched.begin(), unmatched.end());
  if (m.scored.empty()) {
    if (!run.unmatched.empty() && outside_split == 0)
      throw InputError(req.pred, "none of its " + std::to_string(run.unmatched.size()) + " predictions has ground truth in " +
                                   req.data + " (e.g. '" + run.unmatched.front() + "')");
    throw InputError(req.pred, req.split.empty() ? "no predictions to score"
                                             : "no prediction belongs to split '" + req.split + "'");
  }
  if (outside_split > 0)
    run.notes.push_back("note: " + std::to_string(outside_split) + " predictions outside split '" + req.split + "' ignored");
  // _sample_<k> files among the scored: every sample is scored (each weighs the same) unless
  // --sample picked one; sample metrics read the samples of each (sequence, condition).
  m.by_sample = !m.one_sample && std::any_of(m.scored.begin(), m.scored.end(), [](const io::PredictionFile& f) {
    return f.sample >= 0;
  });
  if (m.by_sample) {
    std::set<std::string> seqs;
    for (const auto& f : m.scored) seqs.insert(f.id);
    run.notes.push_back("note: " + std::to_string(m.scored.size()) + " predictions (_sample_<k> files) of " +
                        std::to_string(seqs.size()) + " sequences scored, each weighs the same (--sample K scores one)");
  }
  if (!run.unmatched.empty())
    run.warnings.push_back(std::to_string(run.unmatched.size()) + " predictions have no ground truth in " + req.data +
                           " and were not scored: " + join_comma(run.unmatched));
  if (!req.split.empty()) {
    std::set<std::string> have;
    for (const auto& f : m.scored) have.insert(f.id);
    for (const auto& id : m.split_ids)
      if (!have.count(id)) run.missing.push_back(id);
    if (!run.missing.empty()) {
      run.warnings.push_back(std::to_string(run.missing.size()) + " ground-truth sequences of split '" + req.split +
                             "' have no prediction: " + join_comma(run.missing));
    }
  }
  if (req.split.empty()) m.coverage_reference = coverage_without_split(req, d, m.scored, run.warnings);
  if (req.require_complete) {
    if (req.split.empty())
      throw OptionError("require_complete", "needs " + option_ref("split") + " (the sequences that must all have a prediction)");
    if (!run.missing.empty())
      throw OptionError("require_complete", std::to_string(run.missing.size()) + " ground-truth sequences of split '" +
                                                 req.split + "' have no prediction in " + req.pred + ": " +
                                                 join_comma(run.missing));
    if (!run.unmatched.empty())
      throw OptionError("require_complete", std::to_string(run.unmatched.size()) + " predictions in " + req.pred +
                                                 " have no ground truth: " + join_comma(run.unmatched));
  }
  return m;
}

/// How 3D MEAD's ground-truth parameters become vertices: as pre_process/param_to_vert.py does
/// (every shape and expression coefficient), or, under --protocol probtalk3d, as ProbTalk3D's
/// evaluation.py does (lines 174, 192-194: zero shape, the first 50 expression coefficients).
preprocess::MeadConversion mead_conversion(const EvalRequest& req) {
  return req.protocol == "probtalk3d" ? preprocess::MeadConversion{0, 50} : preprocess::MeadConversion{};
}

/// The scoring engine's items of `scored`: ground truth, template and sources per file.
std::vector<metrics::EvalItem> eval_items(const EvalRequest& req, const Dataset& d, const MatchedPredictions& matched,
                                          const std::vector<io::PredictionFile>& files, bool fdd_needs_template,
                                          const io::FlameModel* flame) {
  std::vector<metrics::EvalItem> items;
  for (const auto& f : files) {
    const Sequence& s = d.sequences.at(f.id);
    metrics::EvalItem item;
    item.id = f.id;
    item.subject = s.subject;
    if (matched.all_conditions) item.condition = f.condition;
    item.sample = f.sample;
    item.gt = s.vertices;
    item.gt_source = s.source;
    if (d.layout == "3dmead" && flame != nullptr)  // FLAME parameters: vertices per sequence, on the scoring thread
      item.load_gt = [flame, file = s.source, conv = mead_conversion(req)] { return preprocess::mead_vertices(*flame, file, conv); };
    item.pred_source = f.path;
    auto t = d.templates.find(s.subject);
    const Template* tmpl = t != d.templates.end() ? &t->second : nullptr;
    item.template_positions = tmpl && !tmpl->positions_f64.empty() ? tmpl->positions_f64.data() : nullptr;
    if (fdd_needs_template && item.template_positions == nullptr)
      throw InputError(req.data, "FDD needs the template of subject '" + s.subject + "' (templates.pkl / template mesh)");
    items.push_back(std::move(item));
  }
  return items;
}

/// The --sample-metrics names, checked against the match before any scoring work; `lips` gets the
/// lip region when a ProbTalk3D metric reads it.
std::vector<std::string> checked_sample_metrics(const EvalRequest& req, const EvalRegions& regions,
                                                const MatchedPredictions& matched, std::optional<Region>& lips) {
  std::vector<std::string> names = split_commas(req.sample_metrics);
  for (const auto& n : names) {
    if (n != "diversity_facediffuser" && n != "diversity_probtalk3d" && n != "mee_probtalk3d" && n != "ce_probtalk3d")
      throw OptionError("sample_metrics", "unknown sample metric '" + n +
                                               "' (valid: diversity_facediffuser, diversity_probtalk3d, mee_probtalk3d, "
                                               "ce_probtalk3d)");
    if (matched.one_sample)
      throw OptionError("sample_metrics", "reads every sample of a sequence; it cannot be combined with " + option_ref("sample"));
    if (!matched.all_conditions && !matched.by_sample)
      throw OptionError("sample_metrics", "needs " + option_ref("condition") + " all, or _sample_<k> files (the several predictions of "
                                           "each sequence)");
    if ((n == "mee_probtalk3d" || n == "ce_probtalk3d") && !lips) lips = regions.set.at(req.lips_region);
    if (n == "diversity_probtalk3d") check_probtalk3d_groups(matched.scored, matched.by_sample);
  }
  return names;
}

/// The `pred` block of the result as far as the loads do not decide it: path, condition, kind,
/// conventions, conditions and how samples are counted (the rate, the resampling, the dtypes and
/// the sample numbers: pipeline/eval_result.cpp).
nlohmann::json pred_context(const EvalRequest& req, const MatchedPredictions& matched, const PredictionConventions& conventions) {
  nlohmann::json pred = {{"path", req.pred},
                         {"condition", req.condition.empty() ? nlohmann::json(nullptr) : nlohmann::json(req.condition)},
                         {"kind", matched.set.kind},
                         {"units", conventions.units},
                         {"offsets", conventions.offsets},
                         {"sanity_checks", conventions.checks}};
  if (conventions.params) pred["params"] = conventions.params->record();
  if (matched.all_conditions) {
    pred["conditions"] = matched.conditions;
    pred["condition_aggregation"] = "each (sequence, condition) pair is one item of the mean";
  }
  if (matched.one_sample) pred["sample"] = req.sample;
  else if (matched.by_sample) pred["sample_aggregation"] = "each (sequence, condition, sample) is one item of the mean";
  return pred;
}

/// The result's "protocol" block as far as the scores do not decide it: the preset, the regions it
/// reads against the codebase's own (a warning in `warnings` when they differ), the rates asked
/// for (the alignment done, Imitator's running mean and the per-condition aggregates:
/// pipeline/eval_result.cpp).
nlohmann::json protocol_context(const ProtocolPreset& p, const EvalRequest& req, const Dataset& d, const EvalRegions& regions,
                                const reports::Provenance& prov, const MatchedPredictions& matched,
                                std::vector<std::string>& warnings) {
  nlohmann::json region_blocks = nlohmann::json::object();
  auto region_block = [&](const char* role, const std::optional<Region>& r, const std::string& region_names) {
    if (!r) return;
    nlohmann::json known = nlohmann::json::array();
    bool match = false;
    for (const auto& [known_role, k] : p.known_regions)
      if (known_role == role) {
        known.push_back({{"file", k.second}, {"sha256", k.first}});
        match = match || k.first == r->sha256();
      }
    region_blocks[role] = {{"regions", region_names}, {"size", r->indices.size()}, {"sha256", r->sha256()}, {"known", known},
                           {"matches_known", known.empty() ? nlohmann::json(nullptr) : nlohmann::json(match)}};
    if (!known.empty() && !match) {
      std::string files;  // every known file of the role: the one the user meant may be any of them
      for (size_t i = 0; i < known.size(); ++i)
        files += (i == 0 ? "" : i + 1 == known.size() ? " or " : ", ") + known[i]["file"].get<std::string>();
      warnings.push_back("protocol " + p.name + ": region '" + region_names + "' (" + std::to_string(r->indices.size()) +
                         " vertices, sha256 " + r->sha256().substr(0, 12) + "...) is not the codebase's own (" + files +
                         "): values are not comparable with its tables");
    }
  };
  region_block("lips", regions.lips, req.lips_region);
  region_block("upper_face", regions.upper, req.upper_face);
  if (!regions.named_files.empty())  // --region: the file(s) each role's regions came from
    for (auto* role : {"lips", "upper_face"}) {
      if (!region_blocks.contains(role)) continue;
      nlohmann::json files = nlohmann::json::array();
      for (const auto& n : split_commas(region_blocks[role]["regions"].get<std::string>()))
        if (regions.set.regions.count(n)) files.push_back(regions.set.regions.at(n).source);
      region_blocks[role]["files"] = files;
    }
  nlohmann::json block = {{"name", p.name},
                          {"summary", p.summary},
                          {"source", p.sources},
                          {"metrics", p.metrics},
                          {"regions", region_blocks},
                          {"lip_source", prov.lip_source.is_null() ? nlohmann::json(nullptr) : prov.lip_source},
                          {"pred_fps", req.pred_fps},
                          {"data_fps", d.fps},
                          {"aggregation", p.aggregation},
                          // JSON text (the result's contract): the CLI flags a preset refuses
                          {"flags", "--metrics, --lip-pair, --landmark-ids, --upper-face, --lips-region, --landmarks (unless "
                                    "the preset reads landmarks) and a different --pred-fps are refused with a protocol"}};
  if (!preset_fits(p, d.layout, d.fps)) {
    block["forced"] = true;
    block["made_for"] = p.made_for;
  }
  if (!matched.protocol_conditions.empty()) block["condition_selection"] = matched.protocol_conditions;
  if (p.first_sample_only && matched.by_sample)
    block["sample_selection"] = "the ordinary metrics on the first sample (lowest k) of each (sequence, condition), as the "
                                "script's motion_set[0]; the sample metrics on every sample";
  return block;
}

/// A shard's share of the job (docs/SCALE.md "Shards"): the job's ids are the distinct ids it
/// reports, scored, missing (in --split without a prediction) and unmatched (a prediction without
/// ground truth), sorted; the shard holds the ids shard_select gives it, and every scored file
/// (each condition, each sample) of those ids.
struct ShardShare {
  std::vector<std::string> job_ids;        ///< sorted, distinct
  std::vector<std::string> ids;            ///< the shard's, sorted
  std::vector<io::PredictionFile> files;   ///< the scored files of `ids`, in the job's order
  std::vector<size_t> positions;           ///< files[i]'s position among the job's files
  nlohmann::json first_file = nullptr;     ///< position of files[0] among the job's files (null: none)
};

ShardShare shard_share(const std::vector<io::PredictionFile>& scored, const std::vector<std::string>& missing,
                       const std::vector<std::string>& unmatched, const Shard& shard) {
  ShardShare s;
  std::set<std::string> all(missing.begin(), missing.end());
  all.insert(unmatched.begin(), unmatched.end());
  for (const auto& f : scored) all.insert(f.id);
  s.job_ids.assign(all.begin(), all.end());
  for (size_t i : shard_select(s.job_ids, shard, "sequence ids")) s.ids.push_back(s.job_ids[i]);
  for (size_t i = 0; i < scored.size(); ++i)
    if (std::binary_search(s.ids.begin(), s.ids.end(), scored[i].id)) {
      if (s.files.empty()) s.first_file = i;
      s.files.push_back(scored[i]);
      s.positions.push_back(i);
    }
  return s;
}

/// The result's context (pipeline/eval_result.hpp) of the whole job: data (with the manifest hash
/// of every scored sequence), the prediction settings, regions, lip source, missing and unmatched
/// ids, coverage, the model record, --region files, the protocol's regions. Warnings raised here
/// (the model record's, the protocol's regions) go to `warnings_after`, notes to `run.notes`.
nlohmann::json eval_context(const EvalRequest& req, const Dataset& d, const EvalRegions& regions, const MatchedPredictions& matched,
                            const metrics::ScoreSettings& settings, reports::Provenance& prov,
                            const PredictionConventions& conventions, const ProtocolPreset* protocol, EvalRun& run,
                            std::vector<std::string>& warnings_after) {
  std::vector<std::string> ids;
  for (const auto& f : matched.scored) ids.push_back(f.id);
  nlohmann::json ctx;
  ctx["metrics"] = settings.metrics;
  prov.data = {{"path", req.data}, {"layout", d.layout}, {"fps", d.fps}, {"sha256", data_manifest_sha256(d, ids)},
               {"sha256_of", "manifest: file names + sizes + sequence ids + frame counts"}};
  if (!req.split.empty()) prov.data["split"] = req.split;
  if (d.layout == "3dmead") {  // the ground truth is FLAME parameters (io/mead_layout.hpp, preprocess/mead_layout.hpp)
    if (req.protocol == "probtalk3d")
      prov.data["params"] = {{"layout", "3dmead"},
                             {"width", io::kMeadWidth},
                             {"blocks", "shape zero (columns 0:300 not read), expression 300:350 then 50 zeros, jaw "
                                        "400:403; global, neck and eye pose and translation zero"},
                             {"source", "ProbTalk3D evaluation.py @ c7d157a lines 174, 192-194 (--protocol probtalk3d; "
                                        "through FLAME_PyTorch)"}};
    else
      prov.data["params"] = {{"layout", "3dmead"},
                             {"width", io::kMeadWidth},
                             {"blocks", "shape 0:300, expression 300:400, jaw 400:403; global, neck and eye pose and "
                                        "translation zero"},
                             {"source", "ProbTalk3D pre_process/param_to_vert.py @ c7d157a (through FLAME_PyTorch)"}};
    prov.data["flame_model"] = {{"path", req.flame_model}, {"sha256", sha256_file_cached(req.flame_model)}};
  }
  nlohmann::json paths = {{"data", prov.data}, {"pred", pred_context(req, matched, conventions)}};
  record_absolute_paths(paths);  // data.abs_path, pred.abs_path: report finds them from any folder
  ctx["data"] = paths["data"];
  ctx["pred"] = paths["pred"];
  ctx["pred_samples"] = matched.by_sample || matched.one_sample;
  ctx["regions"] = prov.regions;
  ctx["lip_source"] = prov.lip_source;
  ctx["metric_region"] = prov.metric_region;
  ctx["missing"] = run.missing;
  ctx["unmatched"] = run.unmatched;
  ctx["coverage"] = {{"split", req.split.empty() ? nlohmann::json(nullptr) : nlohmann::json(req.split)},
                     {"expected", req.split.empty() ? nlohmann::json(nullptr) : nlohmann::json(matched.split_ids.size())}};
  if (!matched.coverage_reference.is_null()) ctx["coverage"].update(matched.coverage_reference);
  // Which model (and which Imitator code version) made the predictions, when `lipbench run` did
  // (pipeline/run_provenance.hpp); absent otherwise, so other methods' results are unchanged.
  // Per-file records (<file>.run.json) of the scored files are honoured, looked up in the folder's
  // listing of the match stage (the folder is listed once).
  std::vector<std::string> scored_paths;
  for (const auto& f : matched.scored) scored_paths.push_back(f.path);
  const std::set<std::string>* listing = matched.set.kind == "h5" ? nullptr : &matched.set.names;
  auto record = prediction_provenance(req.pred, scored_paths, &run.notes, &warnings_after, listing);
  ctx["prediction_provenance"] = record ? std::move(*record) : nlohmann::json(nullptr);
  ctx["region_files"] = nullptr;
  if (!regions.named_files.empty()) {  // --region: which file each named region came from
    nlohmann::json files = nlohmann::json::object();
    for (const auto& [name, path] : regions.named_files) files[name] = path;
    ctx["region_files"] = files;
  }
  ctx["protocol"] = protocol ? protocol_context(*protocol, req, d, regions, prov, matched, warnings_after) : nlohmann::json(nullptr);
  return ctx;
}

}  // namespace

EvalRun evaluate_predictions(const EvalRequest& request) {
  if (request.protocol_force && request.protocol.empty())
    throw OptionError("protocol_force", "needs " + option_ref("protocol") + " (the preset to insist on)");
  const ProtocolPreset* protocol = request.protocol.empty() ? nullptr : &protocol_preset(request.protocol);
  // SLCC (--metrics ...,slcc) is a set-level metric beside the registry's (pipeline/slcc_eval.hpp).
  EvalRequest asked = request;
  const bool want_slcc = take_slcc(asked.metrics);
  if (want_slcc && asked.metrics.empty() && protocol) asked.metrics = EvalRequest().metrics;
  EvalRequest req = protocol ? apply_protocol(asked, *protocol) : asked;
  EvalRun run;
  io::LoadOptions load_options;
  load_options.data_fps = req.data_fps;
  load_options.subject = req.subject;
  load_options.verify_finite = false;
  load_options.load_audio = want_slcc;  // the scorer checks the frames it uses (metrics/scoring_engine.cpp)
  // The FLAME model of a parameter dataset (3D MEAD): read once per process (shared with
  // --pred-params), shared by the scoring threads.
  std::shared_ptr<const io::FlameModel> flame;
  if (!req.flame_model.empty()) {
    flame = shared_flame_model(req.flame_model);
    load_options.flame_model = flame.get();
  }
  Dataset d = io::load_dataset(req.data, load_options);
  // What the layout implies when the flags (and the preset) leave it open (io::layout_defaults;
  // BIWI: 25 fps predictions, FDD on fdd.txt, no lip pair). Empty for the VOCASET layouts.
  apply_layout_defaults(req, d);
  const int64_t V = d.sequences.empty() ? 0 : d.sequences.begin()->second.vertices.vertices;
  run.notes.push_back(format_string("data: %s (%s layout, %zu sequences, %lld vertices, %g fps)", req.data.c_str(),
                             d.layout.c_str(), d.sequences.size(), static_cast<long long>(V), d.fps));
  if (protocol) check_preset_fits(*protocol, d, req.protocol_force, run.warnings);

  // ---- 1. regions and the lip source ----
  std::vector<std::string> names = req.metrics.empty() ? std::vector<std::string>{} : metrics::parse_metric_list(req.metrics);
  reports::Provenance prov;
  const EvalRegions regions = select_regions(req, d, protocol, V, names, prov, run.warnings);
  const metrics::ScoreSettings settings = score_settings(req, d, regions, V, names, prov, run.warnings);

  // ---- 2. match the predictions to the data ----
  const PredictionConventions conventions = prediction_conventions(req);
  const MatchedPredictions matched = match_predictions(req, d, protocol, run);
  if (want_slcc) {
    if (req.shard)
      throw OptionError("metrics", "slcc correlates over the whole set of predictions; it cannot be combined with " +
                                       option_ref("shard"));
    check_slcc_inputs(d, matched.scored, req.data);
  }
  // ProbTalk3D's evaluation.py: with _sample_<k> files, its MEE, CE and diversity (the latter only
  // when every group has the 10 samples it splits), and the ordinary metrics on the first sample.
  const bool first_sample_only = protocol && protocol->first_sample_only && matched.by_sample;
  if (protocol && matched.by_sample && req.sample_metrics.empty() && !protocol->sample_metrics.empty()) {
    std::map<std::string, size_t> group_sizes;
    for (const auto& f : matched.scored) ++group_sizes[sample_group_key(f, true)];
    const bool ten = std::all_of(group_sizes.begin(), group_sizes.end(), [](const auto& g) { return g.second == 10; });
    for (const auto& n : protocol->sample_metrics) {
      if (n == "diversity_probtalk3d" && !ten) {
        run.warnings.push_back("protocol " + protocol->name + ": diversity_probtalk3d not computed: evaluation.py splits "
                               "10 samples of each sequence into two halves of 5, and some sequence has another count");
        continue;
      }
      req.sample_metrics += (req.sample_metrics.empty() ? "" : ",") + n;
    }
  }

  // ---- 2b. with a shard, its share of the job's sequences (docs/SCALE.md "Shards") ----
  const ShardShare share = req.shard ? shard_share(matched.scored, run.missing, run.unmatched, *req.shard) : ShardShare{};
  const std::vector<io::PredictionFile>& files = req.shard ? share.files : matched.scored;

  // ---- 3. score ----
  CheckedPredictions predictions(matched.set, files, d, conventions, V);
  const std::vector<metrics::EvalItem> items =
      eval_items(req, d, matched, files, needs_region(names, metrics::RegionKind::kUpperFace) && regions.upper.has_value(),
                 flame ? &*flame : nullptr);
  std::optional<Region> sample_lips;
  const std::vector<std::string> sample_names = checked_sample_metrics(req, regions, matched, sample_lips);
  if (!sample_names.empty()) predictions.keep_scored();  // the sample metrics reuse the engine's loads
  if (want_slcc) predictions.keep_lip_intensity();
  metrics::EvalOptions engine_options;
  engine_options.gt_fps = d.fps;
  engine_options.pred_fps = req.pred_fps;
  engine_options.threads = req.threads > 0 ? req.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  engine_options.progress = req.progress;
  // A shard may hold no sequence (more shards than sequences): it scores nothing.
  const std::vector<std::string> warnings_before = run.warnings;
  metrics::EvalOutcome out;
  if (!items.empty() && !names.empty()) out = metrics::score_items(items, predictions, settings, engine_options);
  else if (want_slcc) predictions.lip_intensity_without_scoring();  // --metrics slcc alone
  run.warnings.insert(run.warnings.end(), out.warnings.begin(), out.warnings.end());
  if (first_sample_only) {  // the ordinary metrics of the first sample (lowest k) of each (sequence, condition)
    std::map<std::string, int64_t> first;
    for (const auto& q : out.sequences) {
      const std::string key = q.id + "\n" + q.condition;
      auto it = first.find(key);
      if (it == first.end() || q.sample < it->second) first[key] = q.sample;
    }
    out.sequences.erase(std::remove_if(out.sequences.begin(), out.sequences.end(),
                                       [&](const metrics::SequenceOutcome& q) { return q.sample != first[q.id + "\n" + q.condition]; }),
                        out.sequences.end());
    run.notes.push_back("note: protocol " + protocol->name + ": " + std::to_string(out.sequences.size()) +
                        " first samples scored with the ordinary metrics (the script's motion_set[0]); the sample "
                        "metrics read every sample");
  }
  nlohmann::json slcc_json;
  if (want_slcc) slcc_json = slcc_block(d, matched.scored, predictions.lip_intensity(), req.data);
  // The sample metrics over the groups (a shard: its own groups, pipeline/sample_metrics.hpp).
  nlohmann::json sample_json, sample_region;
  SampleGroups sample_groups;
  if (!sample_names.empty()) {
    if (sample_lips) sample_region = reports::region_json(*sample_lips);
    if (!req.shard) {
      sample_groups = sample_metric_groups(sample_names, matched.scored, predictions.kept(), matched.by_sample, V, sample_lips, protocol);
    } else {  // the job's files, with this shard's kept where they are among them
      std::vector<ScoredPrediction> kept(matched.scored.size());
      for (size_t i = 0; i < predictions.kept().size(); ++i) kept[share.positions[i]] = predictions.kept()[i];
      const std::set<std::string> own(share.ids.begin(), share.ids.end());
      sample_groups = sample_metric_groups(sample_names, matched.scored, kept, matched.by_sample, V, sample_lips, protocol, &own);
    }
    sample_json = sample_metrics_block(sample_names, sample_groups, matched.by_sample, sample_region, protocol);
  }

  // ---- 4. provenance and the result JSON ----
  // The context (pipeline/eval_result.hpp): what the result says besides the scores, of the whole
  // job (every shard computes the same), then the result from it and the scores.
  std::vector<std::string> warnings_after;
  nlohmann::json ctx = eval_context(req, d, regions, matched, settings, prov, conventions, protocol, run, warnings_after);
  ctx["warnings_before"] = warnings_before;
  ctx["sample_metrics"] = sample_names.empty() ? nlohmann::json(nullptr)
                                               : nlohmann::json{{"names", sample_names}, {"by_sample", matched.by_sample},
                                                                {"region", sample_region}};
  run.warnings.insert(run.warnings.end(), warnings_after.begin(), warnings_after.end());
  ctx["warnings_after"] = std::move(warnings_after);
  EvalScored scored;
  scored.sequences = out.sequences;
  scored.dtypes = scored_dtypes(matched.set, files, predictions.dtypes());
  scored.resampled_from = predictions.resampled().rates();
  scored.warnings = out.warnings;
  scored.alignment_policy = out.alignment_policy;
  if (!req.shard) {
    run.json = assemble_eval_result(ctx, scored, req.command_line, sample_json, &run.notes, &run.outcome);
    if (want_slcc) run.json["slcc"] = slcc_json;
  } else {
    // The shard's own result: its sequences and its share of the missing and unmatched ids; the
    // `shard` block holds the job's context and the exact scores for `lipbench merge`.
    nlohmann::json own = ctx;
    std::vector<std::string> own_ids, own_paths;
    for (const auto& f : files) {
      own_ids.push_back(f.id);
      own_paths.push_back(f.path);
    }
    own["data"]["sha256"] = data_manifest_sha256(d, own_ids);
    own["missing"] = nlohmann::json::array();
    own["unmatched"] = nlohmann::json::array();
    int64_t expected = 0;
    for (const auto& id : share.ids) {
      if (std::binary_search(run.missing.begin(), run.missing.end(), id)) own["missing"].push_back(id);
      if (std::binary_search(run.unmatched.begin(), run.unmatched.end(), id)) own["unmatched"].push_back(id);
      expected += matched.split_ids.count(id) ? 1 : 0;
    }
    if (!req.split.empty()) own["coverage"]["expected"] = expected;
    const std::set<std::string>* listing = matched.set.kind == "h5" ? nullptr : &matched.set.names;
    auto record = files.empty() ? std::nullopt : prediction_provenance(req.pred, own_paths, nullptr, nullptr, listing);
    own["prediction_provenance"] = record ? *record : nlohmann::json(nullptr);
    run.json = assemble_eval_result(own, scored, req.command_line, sample_json, &run.notes, &run.outcome);
    run.json["shard"] = {{"format", kEvalShardFormat},
                         {"index", req.shard->index},
                         {"count", req.shard->count},
                         {"ids", share.job_ids.size()},
                         {"ids_sha256", shard_ids_sha256(share.job_ids)},
                         {"shard_ids", share.ids},
                         {"files", matched.scored.size()},
                         {"first_file", share.first_file},
                         {"context", std::move(ctx)},
                         {"scored", eval_scored_json(scored)},
                         {"sample_groups", sample_names.empty() ? nlohmann::json(nullptr) : sample_groups_json(sample_groups)}};
  }
  run.method = std::filesystem::path(req.pred).filename().string();
  if (run.method.empty()) run.method = std::filesystem::path(req.pred).parent_path().filename().string();
  return run;
}

io::ScanOptions scan_options(const std::string& sample_naming) {
  io::ScanOptions o;
  if (sample_naming == "facediffuser") o.facediffuser_samples = true;
  else if (sample_naming != "sample")
    throw OptionError("sample_naming", "unknown naming '" + sample_naming + "' (valid: sample, facediffuser)");
  return o;
}

io::ScanOptions scan_options(const EvalRequest& r) {
  io::ScanOptions o = scan_options(r.sample_naming);
  if (!r.pred_params.empty() && parse_param_layout(r.pred_params).container == "npz") o.extension = ".npz";
  return o;
}

std::vector<std::string> split_sequence_ids(const Dataset& d, const std::string& split, const std::string& data) {
  std::vector<std::string> ids;
  try {
    ids = io::split_ids(d, split);
  } catch (const InputError& e) {
    throw OptionError("split", e.what());
  }
  if (ids.empty()) throw OptionError("split", "split '" + split + "' of " + data + " has no sequences");
  return ids;
}

std::string prediction_name(const std::string& pred) {
  std::string p = pred;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  std::filesystem::path fp(p);
  std::string n = fp.extension() == ".h5" ? fp.stem().string() : fp.filename().string();
  return n.empty() ? "prediction" : n;
}

int64_t vertex_count(const Dataset& d) {
  if (d.sequences.empty()) throw InputError(d.path, "the data holds no sequences");
  return d.sequences.begin()->second.vertices.vertices;
}

}  // namespace lipbench::pipeline
