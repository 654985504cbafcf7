#include "pipeline/adapt.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <thread>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/progress.hpp"
#include "core/strings.hpp"
#include "core/version.hpp"
#include "io/audio.hpp"
#include "io/dataset.hpp"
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
      throw InputError("--epochs", "expected comma-separated epoch counts ≥ 0, got '" + s + "'");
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

runner::AdaptSettings settings_from(const AdaptRequest& a) {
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
  s.threads = a.threads > 0 ? a.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  s.validate();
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
                                                     std::vector<int32_t>& lip) {
  auto arrs = io::read_npz(path);
  std::vector<runner::AdaptSequence> refs;
  for (int i = 0;; ++i) {
    auto f = arrs.find("features_" + std::to_string(i));
    if (f == arrs.end()) break;
    auto o = arrs.find("offsets_" + std::to_string(i));
    if (o == arrs.end()) throw FormatError(path, "member 'offsets_" + std::to_string(i) + "' is missing");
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
    r.id = "features_" + std::to_string(i);
    r.frames = static_cast<int>(T);
    std::vector<float> fv = f->second.to_float(), ov = o->second.to_float();
    fv.resize(static_cast<size_t>(T) * static_cast<size_t>(m.feature_dim));
    ov.resize(static_cast<size_t>(T) * static_cast<size_t>(m.vertice_dim));
    r.features = std::move(fv);
    r.offsets = std::move(ov);
    refs.push_back(std::move(r));
  }
  if (refs.empty()) throw FormatError(path, "no member 'features_0'");
  if (auto l = arrs.find("lip"); l != arrs.end())
    for (int64_t v : l->second.to_int64()) {
      if (v < 0 || v >= m.vertice_dim / 3) throw FormatError(path, "member 'lip': vertex " + std::to_string(v) + " out of range");
      lip.push_back(static_cast<int32_t>(v));
    }
  return refs;
}

}  // namespace

std::vector<runner::AdaptSequence> dataset_references(const AdaptRequest& a, const runner::ImitatorModel& model,
                                                      const Dataset& d, const std::vector<std::string>& ids) {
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
  const std::vector<float> style0 = m.style_for_condition(a.condition);
  std::vector<runner::AdaptSequence> refs;
  Progress p("features", static_cast<int64_t>(ids.size()));
  for (const std::string& id : ids) {
    check_interrupted();
    const Sequence& seq = d.sequences.at(id);
    if (seq.audio.empty() || seq.sample_rate <= 0)
      throw InputError(seq.source.empty() ? id : seq.source, "sequence '" + id + "' has no audio");
    const std::vector<float> audio = io::resample_samples(seq.audio, seq.sample_rate, 16000);
    runner::AdaptSequence r;
    r.id = id;
    // Features of the generalized model with the start condition (its style is token 0 of the
    // decoder for first_token "style" models; ignored otherwise).
    r.features = model.viseme_features(audio.data(), audio.size(), nullptr, style0.data());
    const int64_t t30 = static_cast<int64_t>(r.features.size()) / m.feature_dim;
    if (seq.vertices.vertices * 3 != m.vertice_dim)
      throw InputError(seq.source, "has " + std::to_string(seq.vertices.vertices) + " vertices, expected " +
                                       std::to_string(m.vertice_dim / 3));
    // Features and ground truth aligned as the evaluation aligns (gt[::k], both cut to the shorter).
    metrics::AlignmentPlan plan;
    try {
      plan = metrics::plan_alignment(t30, model_fps, seq.vertices.frames, d.fps);
    } catch (const InputError&) {
      throw InputError(a.data, fps_error);
    }
    if (plan.pred_stride != 1) throw InputError(a.data, fps_error);
    const int64_t stride = plan.gt_stride, T = plan.frames;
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

AdaptOutcome adapt_model(const AdaptRequest& a) {
  // Everything cheap is checked before the model, the data and the long loop.
  const runner::AdaptSettings s = settings_from(a);
  const bool features_mode = !a.features_npz.empty();
  if (!features_mode) {
    if (a.data.empty()) throw InputError("--data", "is required");
    if (a.subject.empty()) throw InputError("--subject", "is required");
    if ((a.refs > 0) == !a.ref_sentences.empty())
      throw InputError("--refs", "give exactly one of --refs N and --ref-sentences a,b,..");
    if (a.refs < 0) throw InputError("--refs", "must be ≥ 1");
  }
  {
    const std::filesystem::path parent = std::filesystem::absolute(a.out).parent_path();
    if (!std::filesystem::is_directory(parent)) throw InputError(a.out, "output folder does not exist");
  }
  const io::SafeTensors st = io::SafeTensors::open(a.model);

  std::vector<runner::AdaptSequence> refs;
  std::vector<int32_t> lip;
  runner::MotionDecoder start;
  json selection;
  std::unique_ptr<runner::ImitatorModel> model;
  if (features_mode) {
    start = runner::read_motion_decoder(st, leaky_slope_of(st));
    refs = read_features_npz(a.features_npz, start, lip);
  } else {
    runner::set_runner_threads(s.threads);
    model = std::make_unique<runner::ImitatorModel>(runner::ImitatorModel::load(a.model));
    start = model->motion();
    io::LoadOptions lo;
    lo.load_audio = true;
    lo.load_regions = a.lambda_lip > 0;
    Dataset d = io::load_dataset(a.data, lo);
    std::vector<std::string> ids;
    if (a.refs > 0) {
      preprocess::ReferenceSelection r = preprocess::select_reference_set(d, a.subject, a.refs, a.seed);
      ids = r.ids;
      selection = r.to_json();
    } else {
      for (const std::string& sn : split_commas(a.ref_sentences)) {
        const std::string id = a.subject + "_" + sn;
        if (!d.sequences.count(id)) throw InputError(a.data, "no sequence '" + id + "'");
        ids.push_back(id);
      }
      if (ids.empty()) throw InputError("--ref-sentences", "no sentences given");
    }
    lip = adaptation_lip_region(a, d);
    refs = dataset_references(a, *model, d, ids);
  }
  const std::vector<float> style0 = start.style_for_condition(a.condition);

  std::unique_ptr<Progress> bar;
  runner::AdaptResult res = runner::adapt(start, style0, refs, lip, s,
                                          [&](const std::string& stage, int epoch, int epochs, double loss) {
                                            check_interrupted();
                                            if (epoch == 1)
                                              bar = std::make_unique<Progress>("adapt " + stage, epochs,
                                                                               a.progress && Progress::default_enabled());
                                            bar->set_status("loss " + fmt_loss(loss));
                                            bar->tick();
                                            if (epoch == epochs) bar->done();
                                          });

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

  json log;
  json stages = json::array();
  for (const runner::AdaptStage& sr : res.stages) stages.push_back({{"name", sr.name}, {"losses", sr.losses}});
  log["stages"] = stages;
  json ids = json::array(), frames = json::array();
  for (const auto& r : refs) {
    ids.push_back(r.id);
    frames.push_back(r.frames);
  }
  log["references"] = ids;
  log["reference_frames"] = frames;
  if (!selection.is_null()) log["selection"] = selection;
  log["settings"] = {{"model", a.model},
                     {"data", a.data},
                     {"subject", a.subject},
                     {"refs", a.refs},
                     {"seed", a.seed},
                     {"ref_sentences", split_commas(a.ref_sentences)},
                     {"features_npz", a.features_npz},
                     {"stages", s.stages},
                     {"epochs", s.epochs},
                     {"lr", s.lr},
                     {"basis_lr", s.basis_lr > 0 ? s.basis_lr : s.lr},
                     {"adam", {{"beta1", s.beta1}, {"beta2", s.beta2}, {"eps", s.eps}}},
                     {"lambda_mse", s.lambda_mse},
                     {"lambda_vel", s.lambda_vel},
                     {"lambda_lip", s.lambda_lip},
                     {"lip_vertices", lip.size()},
                     {"condition", a.condition},
                     {"order", s.order},
                     {"threads", s.threads}};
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
    throw InputError(a.data, "no 'lips' region (regions.json or FLAME_masks.pkl beside the data), needed for --lambda-lip > 0");
  return it->second.indices;
}

}  // namespace lipbench::pipeline
