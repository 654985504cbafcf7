#include "core/fs_probe.hpp"
#include "pipeline/inspect.hpp"

#include <algorithm>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <vector>

#include "core/dataset_model.hpp"
#include "core/error.hpp"
#include "io/dataset_loader.hpp"
#include "io/flame_model.hpp"
#include "io/mead_layout.hpp"
#include "io/npy.hpp"
#include "io/predictions.hpp"

namespace lipbench::pipeline {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

// Audio is not loaded (a raw VOCASET's raw_audio_fixed.pkl is GBs); instead the files the loaders
// would read are looked for, by the same names as io/dataset_loader.cpp uses.
json audio_presence(const Dataset& d, const std::string& path) {
  const fs::path dir(path);
  if (d.layout == "vocaset_raw") {
    const bool present = is_file(dir / "raw_audio_fixed.pkl");
    return {{"present", present}, {"source", present ? json((dir / "raw_audio_fixed.pkl").string()) : json(nullptr)}};
  }
  const fs::path wav_dir =
      d.layout == "faceformer" || d.layout == "biwi" || d.layout == "multiface" || d.layout == "scantalk" || d.layout == "3dmead"
          ? dir / "wav"
          : dir;
  int64_t n = 0;
  for (const auto& [id, s] : d.sequences) n += is_file(wav_dir / (id + ".wav")) ? 1 : 0;
  return {{"present", n > 0}, {"sequences_with_audio", n}, {"source", wav_dir.string()}};
}

json dataset_summary(const std::string& path) {
  io::LoadOptions opt;
  opt.load_audio = false;
  opt.verify_finite = false;
  const std::string layout = io::detect_layout(path);
  // External sequences do not record their frame rate; any positive value lets them load (the
  // frame rate is not used here) and the summary reports null rather than a made-up number.
  if (layout == "external") opt.data_fps = 1;
  // 3D MEAD holds FLAME parameters: the summary reads their headers only, no model is needed (the
  // vertex count is the model's: null here).
  const io::FlameModel no_model;
  if (layout == "3dmead") opt.flame_model = &no_model;
  const Dataset d = io::load_dataset(path, opt);

  json j;
  j["kind"] = "dataset";
  j["path"] = path;
  j["layout"] = d.layout;
  j["fps"] = layout == "external" ? json(nullptr) : json(d.fps);
  if (layout == "external") j["fps_note"] = "not recorded in the files; pass --data-fps to eval";
  int64_t V = 0, frames = 0;
  std::set<std::string> subjects;
  for (const auto& [id, s] : d.sequences) {
    subjects.insert(s.subject);
    frames += s.vertices.frames;
    if (V == 0) V = s.vertices.vertices;
  }
  if (V == 0 && !d.templates.empty()) V = d.templates.begin()->second.vertices;
  j["vertices"] = V;
  j["subjects"] = json(std::vector<std::string>(subjects.begin(), subjects.end()));
  j["sequences"] = d.sequences.size();
  j["frames"] = frames;
  json templates = json::array();
  for (const auto& [subject, t] : d.templates) templates.push_back(subject);
  j["templates"] = templates;
  json regions = json::object();
  for (const auto& [name, r] : d.regions) regions[name] = r.indices.size();
  j["regions"] = regions;
  j["regions_source"] = d.regions_source.empty() ? json(nullptr) : json(d.regions_source);
  j["lip_pair"] = d.lip_pair ? json{{"upper", d.lip_pair->upper}, {"lower", d.lip_pair->lower}} : json(nullptr);
  json splits = json::object();
  for (const auto& [name, ids] : d.splits) splits[name] = ids.size();
  j["splits"] = splits;
  j["audio"] = audio_presence(d, path);
  if (layout == "3dmead") {
    j["vertices"] = nullptr;
    json emotions = json::object(), intensities = json::object();
    for (const auto& [id, s] : d.sequences) {
      const io::MeadName n = io::parse_mead_name(id, s.source);
      emotions[n.emotion_name()] = emotions.value(n.emotion_name(), 0) + 1;
      intensities[n.intensity_name()] = intensities.value(n.intensity_name(), 0) + 1;
    }
    j["emotions"] = emotions;
    j["intensities"] = intensities;
    j["params"] = {{"layout", "3dmead"}, {"width", io::kMeadWidth},
                   {"note", "FLAME 2020 parameters (300 shape, 100 expression, 3 jaw): eval needs --flame-model"}};
  }
  return j;
}

// Header only (io::read_npy_header): the data is never read.
json npy_header_summary(const std::string& file) {
  const io::NpyHeader h = io::read_npy_header(file);
  json j;
  j["file"] = fs::path(file).filename().string();
  j["dtype"] = h.dtype.descr();
  j["shape"] = h.shape;
  // (T, V·3) or (T, V, 3), as io::load_prediction accepts them.
  if (h.shape.size() == 2 && h.shape[1] % 3 == 0) {
    j["frames"] = h.shape[0];
    j["vertices"] = h.shape[1] / 3;
  } else if (h.shape.size() == 3 && h.shape[2] == 3) {
    j["frames"] = h.shape[0];
    j["vertices"] = h.shape[1];
  } else {
    j["frames"] = nullptr;
    j["vertices"] = nullptr;
    j["note"] = "not (T, V*3) or (T, V, 3): eval will reject it";
  }
  return j;
}

json predictions_summary(const io::PredictionSet& ps, const InspectFolderOptions& opt) {
  json j;
  j["kind"] = "predictions";
  j["path"] = ps.path;
  j["sequences"] = ps.by_id.size();
  std::set<std::string> conditions;
  size_t files = 0;
  std::vector<const io::PredictionFile*> all;
  for (const auto& [id, fs_] : ps.by_id)
    for (const auto& f : fs_) {
      ++files;
      if (!f.condition.empty()) conditions.insert(f.condition);
      all.push_back(&f);
    }
  j["files"] = files;
  j["conditions"] = json(std::vector<std::string>(conditions.begin(), conditions.end()));
  j["ignored"] = ps.ignored.size();
  if (ps.has_samples) {
    // _sample_<k> files: which sample numbers, and how many samples each (sequence, condition) has.
    std::set<int64_t> ks;
    std::map<std::string, int64_t> per_group;
    for (const io::PredictionFile* f : all)
      if (f->sample >= 0) {
        ks.insert(f->sample);
        ++per_group[f->id + "\n" + f->condition];
      }
    int64_t lo = std::numeric_limits<int64_t>::max(), hi = 0;
    for (const auto& [g, n] : per_group) {
      lo = std::min(lo, n);
      hi = std::max(hi, n);
    }
    j["sample_numbers"] = json(std::vector<int64_t>(ks.begin(), ks.end()));
    j["sampled_sequences"] = per_group.size();
    j["samples_per_sequence"] = {{"min", lo}, {"max", hi}};
  }
  json samples = json::array();
  for (size_t i = 0; i < all.size() && static_cast<int>(i) < opt.sample_files; ++i)
    samples.push_back(npy_header_summary(all[i]->path));
  j["samples"] = samples;
  return j;
}

}  // namespace

json inspect_folder(const std::string& path, const InspectFolderOptions& opt) {
  std::error_code ec;
  if (!fs::is_directory(path, ec)) throw InputError(path, "no such folder");
  try {
    io::detect_layout(path);
  } catch (const InputError& layout_error) {
    // Not a dataset: a prediction folder, else the dataset error (what was found, what was
    // expected), which names more possibilities than the prediction scanner's.
    io::PredictionSet ps;
    try {
      ps = io::scan_predictions(path, opt.scan);
    } catch (const InputError&) {
      throw layout_error;
    }
    return predictions_summary(ps, opt);
  }
  return dataset_summary(path);
}

}  // namespace lipbench::pipeline
