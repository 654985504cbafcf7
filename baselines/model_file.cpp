// save_model / load_model: baselines as safetensors (docs/BASELINES.md "Model files").
#include <cmath>
#include <nlohmann/json.hpp>

#include "baselines/baselines.hpp"
#include "core/error.hpp"
#include "io/safetensors.hpp"

namespace lipbench::baselines {
namespace {

using nlohmann::json;

const std::string& meta(const std::map<std::string, std::string>& m, const std::string& key, const std::string& path) {
  auto it = m.find(key);
  if (it == m.end()) throw FormatError(path, "model metadata lacks '" + key + "'");
  return it->second;
}

int64_t meta_int(const std::map<std::string, std::string>& m, const std::string& key, const std::string& path,
                 int64_t lo, int64_t hi) {
  const std::string& s = meta(m, key, path);
  size_t used = 0;
  long long v = 0;
  try {
    v = std::stoll(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != s.size() || v < lo || v > hi)
    throw FormatError(path, "model metadata '" + key + "' = '" + s + "' is not an integer in [" + std::to_string(lo) +
                                ", " + std::to_string(hi) + "]");
  return v;
}

json meta_json(const std::map<std::string, std::string>& m, const std::string& key, const std::string& path) {
  try {
    return json::parse(meta(m, key, path));
  } catch (const json::exception& e) {
    throw FormatError(path, "model metadata '" + key + "' is not valid JSON: " + e.what());
  }
}

}  // namespace

void save_model(const std::string& path, const Model& m) {
  std::vector<io::TensorToWrite> ts;
  for (const auto& [name, t] : m.tensors) ts.push_back({name, t.shape, t.data});
  io::write_safetensors(path, ts, m.metadata);
}

Model load_model(const std::string& path) {
  io::SafeTensors st = io::SafeTensors::open(path);
  const auto& md = st.metadata();
  auto f = md.find("format");
  if (f == md.end() || f->second != "lipbench-baseline")
    throw InputError(path, "not a lipbench baseline model (safetensors metadata 'format' is " +
                               (f == md.end() ? std::string("missing") : "'" + f->second + "'") +
                               ", expected 'lipbench-baseline')");
  if (meta(md, "format_version", path) != "1")
    throw FormatError(path, "unsupported baseline model format_version '" + md.at("format_version") + "' (expected 1)");
  Model m;
  m.path = path;
  m.metadata = md;
  m.name = meta(md, "name", path);
  if (!is_baseline_name(m.name)) throw InputError(path, "unknown baseline '" + m.name + "' in the model metadata");
  m.vertices = meta_int(md, "vertices", path, 1, 100'000'000);
  const int64_t V = m.vertices;
  // Build the expected tensor table from the metadata, then validate (whisper-style).
  std::map<std::string, std::vector<int64_t>> expected;
  try {
    if (m.name == "mean") {
      expected["mean_offset"] = {V, 3};
    } else if (m.name == "ridge" || m.name == "retrieval") {
      json fc = meta_json(md, "feature_config", path);
      const int64_t mels = fc.at("n_mels").get<int64_t>();
      if (mels < 1 || mels > 1024) throw FormatError(path, "feature_config n_mels out of range");
      if (m.name == "ridge") {
        json settings = meta_json(md, "settings", path);
        const int64_t ctx = settings.at("context").get<int64_t>();
        if (ctx < 0 || ctx > 50) throw FormatError(path, "settings context out of range");
        const int64_t F = mels * (2 * ctx + 1);
        const int64_t K = meta_int(md, "K", path, 1, 100000);
        expected["feature.mean"] = {F};
        expected["feature.std"] = {F};
        expected["pca.mean"] = {3 * V};
        expected["pca.components"] = {K, 3 * V};
        expected["pca.explained_variance"] = {K};
        expected["ridge.weight"] = {F, K};
      } else {
        expected["feature.mean"] = {mels};
        expected["feature.std"] = {mels};
        const std::vector<int64_t> frames = meta_json(md, "train_frames", path).get<std::vector<int64_t>>();
        if (frames.empty()) throw FormatError(path, "train_frames is empty");
        for (size_t i = 0; i < frames.size(); ++i) {
          if (frames[i] < 1) throw FormatError(path, "train_frames holds a non-positive count");
          expected["train." + std::to_string(i) + ".features"] = {frames[i], mels};
          expected["train." + std::to_string(i) + ".offsets"] = {frames[i], 3 * V};
        }
      }
    }
  } catch (const json::exception& e) {
    throw FormatError(path, std::string("model metadata is inconsistent: ") + e.what());
  }
  st.validate(expected);
  for (const auto& [name, tv] : st.tensors()) {
    if (tv.dtype != "F32") throw FormatError(path, "tensor '" + name + "' has dtype " + tv.dtype + ", expected F32");
    Tensor t;
    t.shape = tv.shape;
    t.data = tv.to_float();
    for (float x : t.data)
      if (!std::isfinite(x)) throw FormatError(path, "tensor '" + name + "' holds a non-finite value");
    m.tensors[name] = std::move(t);
  }
  return m;
}

}  // namespace lipbench::baselines
