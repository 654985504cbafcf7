#include "pipeline/adapt.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <thread>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/progress.hpp"
#include "core/rng.hpp"
#include "core/signals.hpp"
#include "core/strings.hpp"
#include "core/version.hpp"
#include "io/audio.hpp"
#include "io/dataset_loader.hpp"
#include "io/npz.hpp"
#include "metrics/alignment.hpp"
#include "preprocess/references.hpp"
#include "runner/config.hpp"

namespace lipbench::pipeline {
namespace {

using nlohmann::json;

std::vector<int> parse_epochs(const std::string& s) {
  std::vector<int> out;
  for (const std::string& t : split_commas(s)) {
    size_t used = 0;
    long v = -1;
    try {
      v = std::stol(t, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != t.size() || v < 0 || v > 10'000'000)
      throw OptionError("epochs", "expected comma-separated epoch counts ≥ 0, got '" + s + "'");
    out.push_back(static_cast<int>(v));
  }
  return out;
}

}  // namespace

std::string fmt_loss(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

AdaptRequest with_protocol_defaults(const AdaptRequest& in) {
  AdaptRequest a = in;
  const bool official = a.protocol == "official";
  if (!official && a.protocol != "lipbench")
    throw OptionError("protocol", "unknown protocol '" + a.protocol + "' (valid: official, lipbench)");
  // The official configuration (docs/ADAPT.md "The official protocol"): cfg/style_adaption/*.yaml
  // and main.py of github.com/bala1144/Imitator.
  if (a.order.empty()) a.order = official ? "shuffle" : "given";
  if (a.select.empty()) a.select = official ? "best-val" : "last";
  if (a.val_every <= 0) a.val_every = official ? 2 : 1;
  if (a.patience < 0) a.patience = official ? 50 : 0;
  if (a.val_sentences.empty()) a.val_sentences = official ? "auto" : "none";
  return a;
}

runner::AdaptSettings settings_from(const AdaptRequest& in) {
  const AdaptRequest a = with_protocol_defaults(in);
  runner::AdaptSettings s;
  s.stages = split_commas(a.stages);
  s.epochs = parse_epochs(a.epochs);
  s.lr = a.lr;
  s.basis_lr = a.basis_lr;
  s.lambda_mse = a.lambda_mse;
  s.lambda_vel = a.lambda_vel;
  s.lambda_lip = a.lambda_lip;
  s.order = a.order;
  s.seed = a.seed;
  s.select = a.select;
  s.val_every = a.val_every;
  s.patience = a.patience;
  s.official_callbacks = a.protocol == "official";
  s.threads = a.threads > 0 ? a.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  s.validate();
  if (!(a.cache_dropout >= 0 && a.cache_dropout < 1))
    throw OptionError("cache_dropout", "must be in [0, 1), got " + std::to_string(a.cache_dropout));
  if (a.cache_dropout > 0 && a.protocol != "official")
    throw OptionError("cache_dropout", "is part of the official protocol (pass " + option_ref("protocol") + " official)");
  return s;
}

namespace {

float leaky_slope_of(const io::SafeTensors& st) {
  auto it = st.metadata().find("config");
  if (it == st.metadata().end()) return 0.01f;
  json c = json::parse(it->second, nullptr, false);
  if (c.is_discarded() || !c.is_object()) throw FormatError(st.path(), "config: metadata 'config' is not a JSON object");
  if (!c.contains("leaky_slope")) return 0.01f;
  if (!c["leaky_slope"].is_number()) throw FormatError(st.path(), "config: leaky_slope is not a number");
  return c["leaky_slope"].get<float>();
}

// The hidden bench/test mode: features and aligned offsets given in an npz (features_<i> T×fd,
// offsets_<i> T×D or T×V×3, optional `lip`), the motion decoder read from the model file directly.
std::vector<runner::AdaptSequence> read_features_npz(const std::string& path, const runner::MotionDecoder& m,
                                                     std::vector<int32_t>& lip, const std::string& prefix = "") {
  auto arrs = io::read_npz(path);
  std::vector<runner::AdaptSequence> refs;
  for (int i = 0;; ++i) {
    auto f = arrs.find(prefix + "features_" + std::to_string(i));
    if (f == arrs.end()) break;
    auto o = arrs.find(prefix + "offsets_" + std::to_string(i));
    if (o == arrs.end()) throw FormatError(path, "member '" + prefix + "offsets_" + std::to_string(i) + "' is missing");
    const auto& fs = f->second.shape;
    const auto& os = o->second.shape;
    if (fs.size() != 2 || fs[1] != m.feature_dim)
      throw FormatError(path, "member 'features_" + std::to_string(i) + "' has shape " + io::format_shape(fs) +
                                  ", expected (T, " + std::to_string(m.feature_dim) + ")");
    const int64_t od = os.size() == 2 ? os[1] : (os.size() == 3 ? os[1] * os[2] : -1);
    if (od != m.vertice_dim || (os.size() == 3 && os[2] != 3))
      throw FormatError(path, "member 'offsets_" + std::to_string(i) + "' has shape " + io::format_shape(os) +
                                  ", expected (T, " + std::to_string(m.vertice_dim) + ")");
    const int64_t T = std::min(fs[0], os[0]);
    runner::AdaptSequence r;
    r.id = prefix + "features_" + std::to_string(i);
    r.frames = static_cast<int>(T);
    std::vector<float> fv = f->second.to_float(), ov = o->second.to_float();
    fv.resize(static_cast<size_t>(T) * static_cast<size_t>(m.feature_dim));
    ov.resize(static_cast<size_t>(T) * static_cast<size_t>(m.vertice_dim));
    r.features = std::move(fv);
    r.offsets = std::move(ov);
    refs.push_back(std::move(r));
  }
  if (!prefix.empty()) return refs;  // validation sequences: optional
  if (refs.empty()) throw FormatError(path, "no member 'features_0'");
  if (auto l = arrs.find("lip"); l != arrs.end())
    for (int64_t v : l->second.to_int64()) {
      if (v < 0 || v >= m.vertice_dim / 3) throw FormatError(path, "member 'lip': vertex " + std::to_string(v) + " out of range");
      lip.push_back(static_cast<int32_t>(v));
    }
  return refs;
}

}  // namespace

namespace {

// The dropout seed of one sequence's features: from a.seed, the stage and the id (the same draw
// for the same sequence whatever else is adapted with it).
uint64_t feature_seed(uint64_t seed, int stage, const std::string& id) {
  return Rng::derive(seed, "cache-dropout " + std::to_string(stage) + " " + id).next();
}

// The viseme features of one sequence: its audio resampled to 16 kHz; `style` is the decoder's
// token 0 (first_token "style" models); frames > 0 = exactly that many (the official protocol),
// with train-mode dropout `dropout` seeded by `seed`.
std::vector<float> sequence_features(const runner::ImitatorModel& model, const std::vector<float>& audio16,
                                     const float* style, int frames, double dropout, uint64_t seed) {
  runner::FeatureOptions fo;
  fo.style_token = style;
  fo.frames = frames;
  fo.dropout = dropout;
  fo.seed = seed;
  return model.viseme_features(audio16.data(), audio16.size(), fo);
}

}  // namespace

std::vector<runner::AdaptSequence> dataset_references(const AdaptRequest& in, const runner::ImitatorModel& model,
                                                      const Dataset& d, const std::vector<std::string>& ids,
                                                      const std::vector<float>* style, double dropout, int stage) {
  const AdaptRequest a = with_protocol_defaults(in);
  const bool official = a.protocol == "official";
  const runner::MotionDecoder& m = model.motion();
  auto tp = d.templates.find(a.subject);
  if (tp == d.templates.end()) throw InputError(a.data, "no template for subject '" + a.subject + "'");
  const Template& tmpl = tp->second;
  if (tmpl.vertices * 3 != m.vertice_dim)
    throw InputError(a.data, "subject '" + a.subject + "' has " + std::to_string(tmpl.vertices) + " vertices, model " +
                                 a.model + " predicts " + std::to_string(m.vertice_dim / 3));
  const double model_fps = model.config().output_fps;
  const std::string fps_error = "ground truth at " + std::to_string(d.fps) + " fps is not an integer multiple of the model's " +
                                std::to_string(model_fps) + " fps";
  const std::vector<float> style0 = style ? *style : m.style_for_condition(a.condition);
  int64_t stride = 0;
  try {
    stride = metrics::ground_truth_stride(model_fps, d.fps);
  } catch (const InputError&) {
    throw InputError(a.data, fps_error);
  }
  std::vector<runner::AdaptSequence> refs;
  Progress p("features", static_cast<int64_t>(ids.size()));
  for (const std::string& id : ids) {
    check_interrupted();
    const Sequence& seq = d.sequences.at(id);
    if (seq.audio.empty() || seq.sample_rate <= 0)
      throw InputError(seq.source.empty() ? id : seq.source, "sequence '" + id + "' has no audio");
    if (seq.vertices.vertices * 3 != m.vertice_dim)
      throw InputError(seq.source, "has " + std::to_string(seq.vertices.vertices) + " vertices, expected " +
                                       std::to_string(m.vertice_dim / 3));
    const std::vector<float> audio = io::resample_samples(seq.audio, seq.sample_rate, 16000);
    const int64_t gt30 = (seq.vertices.frames + stride - 1) / stride;  // G[::stride]
    const int natural = model.output_frames(audio.size());
    runner::AdaptSequence r;
    r.id = id;
    r.reference_frames = static_cast<int>(gt30);
    // Features of the generalized model with the start condition (its style is token 0 of the
    // decoder for first_token "style" models; ignored otherwise).
    int frames = 0;
    if (official) {
      // nn_model.style_forward: the features interpolated to the ground truth's frame count.
      const int64_t tol = std::max<int64_t>(3, natural / 10);
      if (std::llabs(gt30 - natural) > tol)
        throw InputError(seq.source.empty() ? id : seq.source,
                         "ground truth has " + std::to_string(gt30) + " frames at " + std::to_string(model_fps) +
                             " fps but the audio gives " + std::to_string(natural) +
                             ": audio and motion do not fit (wrong " + option_ref("data") + " fps, or a mismatched recording)");
      frames = static_cast<int>(gt30);
    }
    r.features = official ? sequence_features(model, audio, style0.data(), frames, dropout, feature_seed(a.seed, stage, id))
                          : sequence_features(model, audio, style0.data(), 0, 0, 0);
    const int64_t tf = static_cast<int64_t>(r.features.size()) / m.feature_dim;
    r.feature_frames = static_cast<int>(tf);
    int64_t T = tf;
    if (!official) {
      // Features and ground truth aligned as the evaluation aligns (gt[::k], both cut to the shorter).
      metrics::AlignmentPlan plan;
      try {
        plan = metrics::plan_alignment(tf, model_fps, seq.vertices.frames, d.fps);
      } catch (const InputError&) {
        throw InputError(a.data, fps_error);
      }
      if (plan.pred_stride != 1 || plan.gt_stride != stride) throw InputError(a.data, fps_error);
      T = plan.frames;
    }
    if (T < 2) throw InputError(seq.source, "fewer than 2 aligned frames for adaptation");
    r.frames = static_cast<int>(T);
    r.features.resize(static_cast<size_t>(T * m.feature_dim));
    r.offsets.resize(static_cast<size_t>(T) * static_cast<size_t>(m.vertice_dim));
    for (int64_t t = 0; t < T; ++t) {
      const float* g = seq.vertices.frame(t * stride);
      float* o = r.offsets.data() + t * m.vertice_dim;
      for (int j = 0; j < m.vertice_dim; ++j) o[j] = g[j] - tmpl.positions[static_cast<size_t>(j)];
    }
    refs.push_back(std::move(r));
    p.tick();
  }
  p.done();
  return refs;
}

runner::FirstVisitFeatures first_visit_features(const AdaptRequest& in, const runner::ImitatorModel& model,
                                                const Dataset& d, const std::vector<runner::AdaptSequence>& refs,
                                                const std::vector<runner::AdaptSequence>& val,
                                                const std::vector<float>& style0) {
  const AdaptRequest a = with_protocol_defaults(in);
  if (a.protocol != "official" || !model.features_depend_on_style()) return {};
  struct Item {
    std::string id;
    int frames = 0;
    std::vector<float> start;  // computed by dataset_references with style0 (stage 0's seed)
  };
  auto items = [](const std::vector<runner::AdaptSequence>& seqs) {
    std::vector<Item> out;
    for (const runner::AdaptSequence& q : seqs) out.push_back({q.id, q.frames, q.features});
    return out;
  };
  // Under the official protocol a sequence's features have exactly its frames (no truncation).
  return [a, &model, &d, r = items(refs), v = items(val), style0](size_t stage, bool validation, size_t index,
                                                                   const std::vector<float>& style) {
    const Item& it = validation ? v.at(index) : r.at(index);
    if (stage == 0 && style == style0) return it.start;  // the same computation, already done
    const Sequence& seq = d.sequences.at(it.id);
    // Validation runs in eval mode in the official code: no dropout.
    return sequence_features(model, io::resample_samples(seq.audio, seq.sample_rate, 16000), style.data(), it.frames,
                             validation ? 0.0 : a.cache_dropout, feature_seed(a.seed, static_cast<int>(stage), it.id));
  };
}

std::vector<std::string> validation_ids(const AdaptRequest& in, const Dataset& d, std::string* source) {
  const AdaptRequest a = with_protocol_defaults(in);
  std::vector<std::string> out;
  auto say = [&](const std::string& s) {
    if (source) *source = s;
  };
  if (a.val_sentences == "none") {
    say("none");
    return out;
  }
  if (a.val_sentences != "auto") {
    for (const std::string& sn : split_commas(a.val_sentences)) {
      const std::string id = a.subject + "_" + sn;
      if (!d.sequences.count(id)) throw OptionError("val_sentences", "no sequence '" + id + "' in " + a.data);
      out.push_back(id);
    }
    if (out.empty()) throw OptionError("val_sentences", "no sentences given (or 'auto', 'none')");
    say("--val-sentences");
    return out;
  }
  if (auto it = d.splits.find("adapt_val"); it != d.splits.end())
    for (const std::string& id : it->second)
      if (d.sequences.count(id) && d.sequences.at(id).subject == a.subject) out.push_back(id);
  if (!out.empty()) {
    say("split 'adapt_val'");
    return out;
  }
  std::string src;
  const std::vector<std::string> cand = preprocess::reference_candidates(d, a.subject, "adapt", &src);
  if (cand.size() < 3) {
    say("none: the subject has fewer than 3 adaptation sequences");
    return out;
  }
  out.assign(cand.end() - 2, cand.end());  // ids sort by sentence: the two highest-numbered
  say("the two highest-numbered of the adaptation sequences (" + src + ")");
  return out;
}

void settle_selection(const AdaptRequest& in, bool have_validation, runner::AdaptSettings& s) {
  if (have_validation || s.select != "best-val") return;
  if (with_protocol_defaults(in).val_sentences != "auto")
    throw OptionError("val_sentences", "selection 'best-val' needs validation sentences (or pass " + option_ref("select") + " last)");
  s.select = "last";  // "auto" found none: the documented fallback, recorded in the log
}

std::vector<std::string> reference_ids(const AdaptRequest& a, const Dataset& d, const std::vector<std::string>& val,
                                       nlohmann::json* selection) {
  std::vector<std::string> ids;
  if (a.refs > 0) {
    preprocess::ReferenceSelection r = preprocess::select_reference_set(d, a.subject, a.refs, a.seed, "adapt", val);
    ids = r.ids;
    if (selection) *selection = r.to_json();
    return ids;
  }
  for (const std::string& sn : split_commas(a.ref_sentences)) {
    const std::string id = a.subject + "_" + sn;
    if (!d.sequences.count(id)) throw InputError(a.data, "no sequence '" + id + "'");
    if (std::find(val.begin(), val.end(), id) != val.end())
      throw OptionError("ref_sentences", id + " is also a validation sequence (see " + option_ref("val_sentences") + ")");
    ids.push_back(id);
  }
  if (ids.empty()) throw OptionError("ref_sentences", "no sentences given");
  return ids;
}

json adaptation_record(const runner::AdaptResult& r, const std::vector<runner::AdaptSequence>& refs,
                       const std::vector<std::string>& val_ids) {
  json log;
  json stages = json::array();
  for (const runner::AdaptStage& sr : r.stages) {
    json st = {{"name", sr.name}, {"losses", sr.losses}};
    if (!val_ids.empty()) {
      json v = json::array();
      for (double x : sr.val_losses) v.push_back(std::isnan(x) ? json(nullptr) : json(x));
      st["val_losses"] = v;
      st["val_loss_start"] = sr.val_start;
    }
    st["selected_epoch"] = sr.selected_epoch;
    st["epochs_run"] = sr.epochs_run;
    stages.push_back(st);
  }
  log["stages"] = stages;
  json ids = json::array(), frames = json::array(), ff = json::array(), used = json::array();
  for (const auto& q : refs) {
    ids.push_back(q.id);
    frames.push_back(q.reference_frames > 0 ? q.reference_frames : q.frames);
    ff.push_back(q.feature_frames > 0 ? q.feature_frames : q.frames);
    used.push_back(q.frames);
  }
  log["references"] = ids;
  log["reference_frames"] = frames;
  log["feature_frames"] = ff;
  log["trained_frames"] = used;
  log["validation"] = val_ids;
  return log;
}

json settings_record(const AdaptRequest& in, const runner::AdaptSettings& s, size_t lip_vertices) {
  const AdaptRequest a = with_protocol_defaults(in);
  return {{"model", a.model},
          {"data", a.data},
          {"subject", a.subject},
          {"refs", a.refs},
          {"seed", a.seed},
          {"ref_sentences", split_commas(a.ref_sentences)},
          {"features_npz", a.features_npz},
          {"protocol", a.protocol},
          {"stages", s.stages},
          {"epochs", s.epochs},
          {"lr", s.lr},
          {"basis_lr", s.basis_lr > 0 ? s.basis_lr : s.lr},
          {"adam", {{"beta1", s.beta1}, {"beta2", s.beta2}, {"eps", s.eps}}},
          {"lambda_mse", s.lambda_mse},
          {"lambda_vel", s.lambda_vel},
          {"lambda_lip", s.lambda_lip},
          {"lip_vertices", lip_vertices},
          {"condition", a.condition},
          {"order", s.order},
          {"order_seed", s.seed},
          {"select", s.select},
          {"val_sentences", a.val_sentences},
          {"val_every", s.val_every},
          {"patience", s.patience},
          {"callbacks", s.official_callbacks ? "official" : "lipbench"},
          {"cache_dropout", a.cache_dropout},
          {"threads", s.threads}};
}

AdaptOutcome adapt_model(const AdaptRequest& in) {
  // Everything cheap is checked before the model, the data and the long loop.
  const runner::AdaptSettings s = settings_from(in);
  const AdaptRequest a = with_protocol_defaults(in);
  const bool features_mode = !a.features_npz.empty();
  if (!features_mode) {
    if (a.data.empty()) throw OptionError("data", "is required");
    if (a.subject.empty()) throw OptionError("subject", "is required");
    if ((a.refs > 0) == !a.ref_sentences.empty())
      throw OptionError("refs", "give exactly one of " + option_ref("refs") + " N and " + option_ref("ref_sentences") + " a,b,..");
    if (a.refs < 0) throw OptionError("refs", "must be ≥ 1");
  }
  {
    const std::filesystem::path parent = std::filesystem::absolute(a.out).parent_path();
    if (!std::filesystem::is_directory(parent)) throw InputError(a.out, "output folder does not exist");
  }
  const io::SafeTensors st = io::SafeTensors::open(a.model);

  std::vector<runner::AdaptSequence> refs, val;
  std::vector<std::string> val_ids;
  std::string val_source = "none";
  std::vector<int32_t> lip;
  runner::MotionDecoder start;
  json selection;
  std::unique_ptr<runner::ImitatorModel> model;
  std::unique_ptr<Dataset> d;
  runner::FirstVisitFeatures first_visit;
  runner::AdaptSettings run_settings = s;
  if (features_mode) {
    start = runner::read_motion_decoder(st, leaky_slope_of(st));
    refs = read_features_npz(a.features_npz, start, lip);
    std::vector<int32_t> unused;
    val = read_features_npz(a.features_npz, start, unused, "val_");
    for (const auto& q : val) val_ids.push_back(q.id);
    val_source = val.empty() ? "none" : "--features-npz val_features_<i>";
    if (val.empty() && run_settings.select == "best-val") run_settings.select = "last";
  } else {
    runner::set_runner_threads(s.threads);
    model = std::make_unique<runner::ImitatorModel>(runner::ImitatorModel::load(a.model));
    start = model->motion();
    io::LoadOptions lo;
    lo.load_audio = true;
    lo.load_regions = a.lambda_lip > 0;
    d = std::make_unique<Dataset>(io::load_dataset(a.data, lo));
    val_ids = validation_ids(a, *d, &val_source);
    const std::vector<std::string> ids = reference_ids(a, *d, val_ids, &selection);
    lip = adaptation_lip_region(a, *d);
    refs = dataset_references(a, *model, *d, ids, nullptr, a.cache_dropout, 0);
    val = dataset_references(a, *model, *d, val_ids, nullptr, 0, 0);
    settle_selection(a, !val.empty(), run_settings);
  }
  const std::vector<float> style0 = start.style_for_condition(a.condition);
  if (model) first_visit = first_visit_features(a, *model, *d, refs, val, style0);

  std::unique_ptr<Progress> bar;
  runner::AdaptResult res = runner::adapt(start, style0, refs, lip, run_settings,
                                          [&](const runner::EpochReport& e) {
                                            check_interrupted();
                                            if (e.epoch == 1)
                                              bar = std::make_unique<Progress>("adapt " + e.stage, e.epochs,
                                                                               a.progress && Progress::default_enabled());
                                            bar->set_status("loss " + fmt_loss(e.loss) +
                                                            (std::isnan(e.val_loss) ? "" : ", val " + fmt_loss(e.val_loss)));
                                            bar->tick();
                                            if (e.last) bar->done();
                                          },
                                          val, {}, first_visit);

  // The output model: every tensor of the input, obj_vector's column `condition` = adapted style,
  // final_out_layer = refined basis; metadata kept plus provenance.
  std::vector<io::TensorToWrite> tensors;
  for (const auto& [name, view] : st.tensors()) {
    io::TensorToWrite t{name, view.shape, view.to_float()};
    if (name == "obj_vector.weight") {
      for (int i = 0; i < start.feature_dim; ++i)
        t.data[static_cast<size_t>(i * start.num_classes + a.condition)] = res.style[static_cast<size_t>(i)];
    } else if (name == "vertice_map_r.final_out_layer.weight") {
      t.data = res.final_weight;
    } else if (name == "vertice_map_r.final_out_layer.bias") {
      t.data = res.final_bias;
    }
    tensors.push_back(std::move(t));
  }
  std::map<std::string, std::string> meta = st.metadata();
  meta["adapted_from"] = a.model;
  meta["subject"] = a.subject;
  meta["adapted_condition"] = std::to_string(a.condition);

  json log = adaptation_record(res, refs, val_ids);
  if (!selection.is_null()) log["selection"] = selection;
  log["validation_source"] = val_source;
  log["settings"] = settings_record(a, run_settings, lip.size());
  log["settings"]["feature_cache"] = first_visit ? "first visit" : "once";
  log["lipbench"] = {{"version", kVersion}, {"command", a.command_line}};

  AdaptOutcome o;
  o.tensors = std::move(tensors);
  o.metadata = std::move(meta);
  o.log = std::move(log);
  o.stages = res.stages;
  o.references = refs.size();
  return o;
}

void write_adapted_model(const AdaptOutcome& o, const std::string& out) {
  check_interrupted();
  // Model and log are written to temporary files and renamed together (core/atomic_file.hpp).
  AtomicFile model_out(out), log_out(out + ".log.json");
  try {
    io::write_safetensors(model_out.temp_path(), o.tensors, o.metadata);
  } catch (const IOError& e) {
    throw IOError(out, e.reason());  // name the destination, not the temporary file
  }
  log_out.write(o.log.dump(1) + "\n");
  commit_together({&model_out, &log_out});
}

std::vector<int32_t> adaptation_lip_region(const AdaptRequest& a, const Dataset& d) {
  if (a.lambda_lip <= 0) return {};
  auto it = d.regions.find("lips");
  if (it == d.regions.end())
    throw InputError(a.data, "no 'lips' region (regions.json or FLAME_masks.pkl beside the data), needed for " + option_ref("lambda_lip") + " > 0");
  return it->second.indices;
}

}  // namespace lipbench::pipeline
