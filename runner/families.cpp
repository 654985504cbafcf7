// The registry of model families and the Imitator family (runner/families.hpp).
#include "runner/families.hpp"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <set>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/error.hpp"
#include "core/finite.hpp"
#include "core/strings.hpp"
#include "runner/codetalker.hpp"
#include "runner/faceformer.hpp"
#include "runner/imitator.hpp"

namespace lipbench::runner {
namespace {

constexpr const char* kFinalReleased = "vertice_map_r.decoder.final_out_layer.";  // the released checkpoint
constexpr const char* kFinalOfficial = "vertice_map_r.final_out_layer.";          // MODEL.md's name
constexpr const char* kPosConv = "audio_encoder.encoder.pos_conv_embed.conv.";

std::string shape_text(const std::vector<int64_t>& s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

const io::TensorView* find(const TensorTable& t, const std::string& name) {
  auto it = t.tensors.find(name);
  return it == t.tensors.end() ? nullptr : &it->second;
}

// ---- the Imitator family ----------------------------------------------------------------------

/// ImitatorModel as a runner::Model: the same computation as `lipbench run` before the families
/// (the one-hot's style through style_for_weights, the viseme features, the motion decoder).
class ImitatorAdapter final : public Model {
 public:
  ImitatorAdapter(ImitatorModel m, bool inferred) : m_(std::move(m)), inferred_(inferred) {}
  std::string arch() const override { return "imitator"; }
  std::string dataset() const override { return "vocaset"; }
  double fps() const override { return m_.config().output_fps; }
  int vertice_dim() const override { return m_.config().vertice_dim; }
  int num_conditions() const override { return m_.config().num_identity_classes; }
  std::vector<std::string> train_subjects() const override { return m_.config().train_subjects; }
  int output_frames(size_t n) const override { return m_.output_frames(n); }
  std::vector<float> predict(const float* audio, size_t n, const float* template_xyz, int condition) const override {
    const int classes = num_conditions();
    if (condition < 0 || condition >= classes)
      throw OptionError("condition", "condition " + std::to_string(condition) + " is outside [0, " +
                                          std::to_string(classes) + ")");
    std::vector<float> w(static_cast<size_t>(classes), 0.0f);
    w[static_cast<size_t>(condition)] = 1.0f;
    const MotionDecoder& md = m_.motion();
    std::vector<float> style = md.style_for_weights(w);
    std::vector<float> out = md.vertices(m_.viseme_features(audio, n, nullptr, style.data()), style.data(), template_xyz);
    if (any_nonfinite(out.data(), out.size()))
      throw FormatError(m_.path(), "the model produced NaN or Inf vertices for this audio");
    return out;
  }
  std::vector<std::string> files() const override { return {m_.path()}; }
  const ImitatorModel& imitator() const { return m_; }
  bool inferred() const { return inferred_; }

 private:
  ImitatorModel m_;
  bool inferred_;  ///< the config was inferred from the tensors (a released checkpoint), not read from metadata
};

int count_layers(const TensorTable& t, const std::string& prefix, const std::string& suffix) {
  int n = 0;
  while (find(t, prefix + std::to_string(n) + suffix)) ++n;
  return n;
}

const io::TensorView& need(const TensorTable& t, const std::string& name) {
  const io::TensorView* v = find(t, name);
  if (!v) throw FormatError(t.path, "tensor '" + name + "' is missing");
  return *v;
}

int64_t dim(const TensorTable& t, const std::string& name, size_t axis) {
  const io::TensorView& v = need(t, name);
  if (v.shape.size() <= axis)
    throw FormatError(t.path, "tensor '" + name + "' has wrong shape: got " + shape_text(v.shape) + ", expected " +
                                  std::to_string(axis + 1) + " or more dimensions");
  return v.shape[axis];
}

int to_int(const std::string& text, const std::string& key, const std::string& file) {
  try {
    size_t used = 0;
    const long v = std::stol(text, &used);
    if (used == text.size() && v > 0 && v < (1L << 30)) return static_cast<int>(v);
  } catch (const std::exception&) {
  }
  throw FormatError(file, "model.params.nn_model_cfg.params." + key + " is '" + text + "', expected a positive integer");
}

bool yaml_true(const std::string& v) {
  std::string l;
  for (char c : v) l += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return l == "true" || l == "yes" || l == "on" || l == "1";
}

/// The sizes tools/export_imitator.py's infer_config takes from the tensors and the yaml (its rules,
/// in its order); `params` are the yaml's model.params.nn_model_cfg.params.
ImitatorConfig infer_imitator_config(const TensorTable& t, const std::map<std::string, std::string>& params,
                                     const std::string& yaml, const nlohmann::json& w2v, const std::string& w2v_file) {
  ImitatorConfig c;
  const std::string fe = "audio_encoder.feature_extractor.conv_layers.";
  const int nconv = count_layers(t, fe, ".conv.weight");
  if (nconv == 0) need(t, fe + "0.conv.weight");
  c.conv_dim.clear();
  c.conv_kernel.clear();
  for (int l = 0; l < nconv; ++l) {
    const std::string n = fe + std::to_string(l) + ".conv.weight";
    c.conv_dim.push_back(static_cast<int>(dim(t, n, 0)));
    c.conv_kernel.push_back(static_cast<int>(dim(t, n, 2)));
  }
  // Not in the tensors: the strides and the encoder's heads, from a wav2vec2 config.json
  // (conv_stride, num_attention_heads) or wav2vec2-base's values, as export_imitator.py takes them.
  std::vector<int> strides{5, 2, 2, 2, 2, 2, 2};
  int heads = 0;
  try {
    if (w2v.contains("conv_stride")) strides = w2v.at("conv_stride").get<std::vector<int>>();
    if (w2v.contains("num_attention_heads")) heads = w2v.at("num_attention_heads").get<int>();
  } catch (const nlohmann::json::exception&) {
    throw FormatError(w2v_file, "conv_stride must be a list of integers and num_attention_heads an integer");
  }
  if (strides.size() < static_cast<size_t>(nconv))
    throw FormatError(w2v_file, "conv_stride has " + std::to_string(strides.size()) + " entries, the checkpoint " +
                                    std::to_string(nconv) + " convolutions");
  c.conv_stride.assign(strides.begin(), strides.begin() + nconv);
  c.hidden_size = static_cast<int>(dim(t, "audio_encoder.feature_projection.projection.weight", 0));
  c.num_layers = count_layers(t, "audio_encoder.encoder.layers.", ".attention.q_proj.weight");
  c.num_heads = heads > 0 ? heads : std::max(1, c.hidden_size / 64);
  if (c.num_layers > 0)
    c.intermediate_size = static_cast<int>(dim(t, "audio_encoder.encoder.layers.0.feed_forward.intermediate_dense.weight", 0));
  const std::string v = find(t, std::string(kPosConv) + "weight_v") ? std::string(kPosConv) + "weight_v"
                                                                     : std::string(kPosConv) + "parametrizations.weight.original1";
  c.pos_conv_kernel = static_cast<int>(dim(t, v, 2));
  const int64_t per_group = dim(t, v, 1);
  if (per_group <= 0 || c.hidden_size % per_group != 0)
    throw FormatError(t.path, "tensor '" + v + "' has wrong shape: got " + shape_text(need(t, v).shape) +
                                  ", its dimension 1 must divide hidden_size " + std::to_string(c.hidden_size));
  c.pos_conv_groups = static_cast<int>(c.hidden_size / per_group);
  auto param = [&](const char* key) -> const std::string* {
    auto it = params.find(key);
    return it == params.end() ? nullptr : &it->second;
  };
  c.feature_dim = param("feature_dim") ? to_int(*param("feature_dim"), "feature_dim", yaml)
                                       : static_cast<int>(dim(t, "audio_feature_map.weight", 0));
  c.decoder_heads = 4;  // hard-coded in the released code
  c.decoder_ffn = static_cast<int>(dim(t, "transformer_decoder.layers.0.linear1.weight", 0));
  c.decoder_layers = count_layers(t, "transformer_decoder.layers.", ".linear1.weight");
  c.num_identity_classes = param("num_identity_classes")
                               ? to_int(*param("num_identity_classes"), "num_identity_classes", yaml)
                               : static_cast<int>(dim(t, "obj_vector.weight", 1));
  // export_imitator.py defaults to 15069 without a yaml; the final layer's shape says the same for
  // every file it accepts, and the right size for the others.
  c.vertice_dim = param("vertice_dim") ? to_int(*param("vertice_dim"), "vertice_dim", yaml)
                                       : static_cast<int>(dim(t, std::string(kFinalOfficial) + "weight", 0));
  c.first_token = "style";  // the released loop's token 0 (docs/MODEL.md "The official code")
  if (const std::string* s = param("train_subjects")) {
    std::istringstream in(*s);
    for (std::string w; in >> w;) c.train_subjects.push_back(w);
    if (static_cast<int>(c.train_subjects.size()) != c.num_identity_classes)
      throw FormatError(yaml, "train_subjects names " + std::to_string(c.train_subjects.size()) +
                                  " subjects, the checkpoint has " + std::to_string(c.num_identity_classes) +
                                  " identity classes");
  }
  if (const std::string* s = param("num_dec_layers"); s && *s != "5")
    throw FormatError(yaml, "num_dec_layers " + *s + ": lipbench supports 5 (4 hidden layers + final)");
  if (const std::string* s = param("style_concat"); s && yaml_true(*s))
    throw FormatError(yaml, "style_concat: True is not supported");
  if (const std::string* s = param("fixed_channel"); s && !yaml_true(*s))
    throw FormatError(yaml, "fixed_channel: False is not supported");
  if (const std::string* s = param("dataset"); s && *s != "vocaset")
    throw FormatError(yaml, "dataset " + *s + ": only the vocaset (50->30 fps interpolation) variant is supported");
  // The same checks as a config read from a model file's metadata.
  return ImitatorConfig::from_json(c.to_json(), t.path);
}

TensorShapes imitator_expected_tensors(const TensorTable& file, const std::string& /*dataset*/) {
  TensorTable t = file;
  const ImitatorConfig c = imitator_config(t, {});
  TensorShapes out = c.expected_tensors(ImitatorModel::parametrized_pos_conv(t));
  // Under the file's own names: the released checkpoint's final layer, and the tensors the network ignores.
  if (find(file, std::string(kFinalReleased) + "weight")) {
    for (const char* p : {"weight", "bias"}) {
      auto node = out.extract(std::string(kFinalOfficial) + p);
      if (!node.empty()) out.emplace(std::string(kFinalReleased) + p, std::move(node.mapped()));
    }
  }
  for (const auto& [name, v] : file.tensors)
    if (ImitatorConfig::ignored_tensor(name)) out.emplace(name, v.shape);
  return out;
}

// ---- recognition --------------------------------------------------------------------------------

/// vertice_dim as the file's shapes give it (0 when none does).
int64_t vertice_dim_of(const TensorTable& t) {
  for (const auto& [name, axis] : std::vector<std::pair<std::string, size_t>>{{"vertice_map.weight", 1},
                                                                              {"vertice_map_r.weight", 0},
                                                                              {"vertice_map_r.final_out_layer.weight", 0},
                                                                              {"vertice_map_r.decoder.final_out_layer.weight", 0}})
    if (const io::TensorView* v = find(t, name); v && v->shape.size() > axis) return v->shape[axis];
  return 0;
}

/// The dataset and why, from the shapes (see recognise); "" when they do not say.
std::pair<std::string, std::string> dataset_of(const TensorTable& t, const std::string& arch) {
  if (arch == "imitator") return {"vocaset", "Imitator is trained on VOCASET only (its 50->30 fps audio path)"};
  const int64_t vd = vertice_dim_of(t);
  if (vd == 15069) return {"vocaset", "vertice_dim 15069 (VOCASET's 5023 vertices)"};
  if (vd == 70110) return {"biwi", "vertice_dim 70110 (BIWI's 23370 vertices)"};
  if (const io::TensorView* pe = find(t, "PPE.pe"); pe && pe->shape.size() == 3) {
    // PeriodicPositionalEncoding(period, max_seq_len=600) stores period · (600 // period + 1) rows.
    if (pe->shape[1] == 30 * (600 / 30 + 1)) return {"vocaset", "PPE.pe has 630 rows: period 30 (VOCASET's 30 fps)"};
    if (pe->shape[1] == 25 * (600 / 25 + 1)) return {"biwi", "PPE.pe has 625 rows: period 25 (BIWI's 25 fps)"};
  }
  int64_t subjects = 0;
  if (const io::TensorView* o = find(t, "obj_vector.weight"); o && o->shape.size() == 2) subjects = o->shape[1];
  if (const io::TensorView* o = find(t, "learnable_style_emb.weight"); o && o->shape.size() == 2) subjects = o->shape[0];
  if (subjects == 8) return {"vocaset", "8 training subjects (VOCASET's)"};
  if (subjects == 6) return {"biwi", "6 training subjects (BIWI's)"};
  if (arch == "faceformer")
    if (const io::TensorView* a = find(t, "audio_feature_map.weight"); a && a->shape.size() == 2) {
      if (a->shape[0] == 64) return {"vocaset", "feature_dim 64 (FaceFormer's VOCASET set-up)"};
      if (a->shape[0] == 128) return {"biwi", "feature_dim 128 (FaceFormer's BIWI set-up)"};
    }
  return {"", ""};
}

std::string join(const std::vector<std::string>& v, size_t max = 4) {
  std::string s;
  for (size_t i = 0; i < v.size() && i < max; ++i) s += (i ? ", " : "") + v[i];
  if (v.size() > max) s += ", ... (" + std::to_string(v.size()) + " in all)";
  return s;
}

std::string family_names() {
  std::string s;
  for (const Family& f : families()) s += (s.empty() ? "" : ", ") + f.arch;
  return s;
}

/// The reason no family fits: the nearest (most tensors under its modules) and what does not fit it.
std::string no_family_reason(const TensorTable& t) {
  if (t.tensors.empty()) return "holds no tensors";
  if (find(t, "quantize.embedding.weight") && !find(t, "audio_encoder.feature_projection.projection.weight"))
    return "is a CodeTalker stage-1 VQ-VAE (quantize.embedding.weight, no audio encoder): give the stage-2 checkpoint "
           "as --model and this file as --vqvae";
  const Family* best = nullptr;
  size_t best_fit = 0;
  for (const Family& f : families()) {
    size_t fit = 0;
    for (const auto& [name, v] : t.tensors)
      for (const std::string& m : f.modules)
        if (name.rfind(m, 0) == 0) {
          ++fit;
          break;
        }
    if (!best || fit > best_fit) best = &f, best_fit = fit;
  }
  std::vector<std::string> missing, outside;
  for (const std::string& m : best->markers)
    if (!find(t, m)) missing.push_back(m);
  for (const auto& [name, v] : t.tensors) {
    bool in = false;
    for (const std::string& m : best->modules) in = in || name.rfind(m, 0) == 0;
    if (!in) outside.push_back(name + " " + shape_text(v.shape));
  }
  std::string r = "not a checkpoint of a known architecture (" + family_names() + "); nearest: " + best->arch + " (" +
                  best->official + ", " + std::to_string(best_fit) + " of the file's " + std::to_string(t.tensors.size()) +
                  " tensors are under its modules)";
  if (!missing.empty()) r += "; it lacks " + join(missing);
  if (!outside.empty()) r += "; tensors that do not fit it: " + join(outside);
  return r;
}

}  // namespace

const std::vector<Family>& families() {
  static const std::vector<Family> all = [] {
    const std::vector<std::string> w2v = {"audio_encoder.", "audio_feature_map.", "transformer_decoder.", "PPE."};
    auto with = [&](std::vector<std::string> extra) {
      extra.insert(extra.begin(), w2v.begin(), w2v.end());
      return extra;
    };
    std::vector<Family> f;
    // Imitator: the motion decoder's Sequential (bala1144/Imitator imitator/models/nn_model.py).
    f.push_back({"imitator", "bala1144/Imitator imitator/models/nn_model.py @ f7bfa82",
                 {"vertice_map_r.decoder.0.weight", "obj_vector.weight"},
                 with({"vertice_map_r.", "obj_vector."}),
                 imitator_expected_tensors, load_imitator, nullptr});
    // FaceFormer: the motion encoder vertice_map, one Linear vertice_map_r, the one-hot obj_vector.
    f.push_back({"faceformer", "EvelynFan/FaceFormer faceformer.py @ dfaea81",
                 {"vertice_map.weight", "vertice_map_r.weight", "obj_vector.weight"},
                 with({"vertice_map.", "vertice_map_r.", "obj_vector."}),
                 faceformer_expected_tensors, load_faceformer, nullptr});
    // CodeTalker stage 2: feat_map to the codebook space and the nn.Embedding style.
    f.push_back({"codetalker", "Doubiiu/CodeTalker models/stage2.py @ 1b7cb95",
                 {"feat_map.weight", "learnable_style_emb.weight", "vertice_map.weight"},
                 with({"vertice_map.", "feat_map.", "learnable_style_emb.", "autoencoder."}),
                 codetalker_expected_tensors, nullptr, load_codetalker});
    return f;
  }();
  return all;
}

const Family* find_family(const std::string& arch) {
  for (const Family& f : families())
    if (f.arch == arch) return &f;
  return nullptr;
}

Recognition recognise(const TensorTable& t, const LoadOptions& o) {
  Recognition r;
  if (!o.dataset.empty() && o.dataset != "vocaset" && o.dataset != "biwi")
    throw OptionError("dataset", "'" + o.dataset + "' is not a dataset set-up the runner knows (vocaset, biwi)");
  if (!o.arch.empty()) {
    if (!find_family(o.arch)) throw OptionError("arch", "'" + o.arch + "' is not a model family (" + family_names() + ")");
    r.arch = o.arch;
    r.reason = "--arch " + o.arch;
  } else {
    for (const Family& f : families()) {
      if (std::all_of(f.markers.begin(), f.markers.end(), [&](const std::string& m) { return find(t, m) != nullptr; })) {
        r.arch = f.arch;
        r.reason = "tensors " + join(f.markers) + " (" + f.official + ")";
        break;
      }
    }
    if (r.arch.empty()) {
      r.reason = no_family_reason(t);
      return r;
    }
  }
  if (!o.dataset.empty()) {
    r.dataset = o.dataset;
    r.reason += "; --dataset " + o.dataset;
  } else {
    auto [d, why] = dataset_of(t, r.arch);
    r.dataset = d;
    r.reason += d.empty() ? "; dataset: the shapes do not say (give --dataset vocaset|biwi)" : "; dataset " + d + ": " + why;
  }
  return r;
}

Recognition recognise_file(const std::string& path, const LoadOptions& o) { return recognise(read_tensor_table(path), o); }

const ImitatorModel* as_imitator(const Model& m) {
  const auto* a = dynamic_cast<const ImitatorAdapter*>(&m);
  return a ? &a->imitator() : nullptr;
}

ImitatorConfig imitator_config(TensorTable& t, const LoadOptions& o) {
  // The released checkpoint keeps the last layer inside the Sequential (docs/MODEL.md "Tensor names").
  std::map<std::string, io::TensorView> renamed;
  for (auto& [name, v] : t.tensors) {
    std::string n = name;
    if (n.rfind(kFinalReleased, 0) == 0) n = kFinalOfficial + n.substr(std::string(kFinalReleased).size());
    v.name = n;
    if (!renamed.emplace(n, v).second)
      throw FormatError(t.path, "tensor '" + n + "' is stored twice (as " + kFinalReleased + "* and " + kFinalOfficial + "*)");
  }
  t.tensors = std::move(renamed);
  auto fmt = t.metadata.find("format");
  if (fmt != t.metadata.end() && fmt->second == kImitatorFormat) {
    auto cfg = t.metadata.find("config");
    if (cfg == t.metadata.end()) throw FormatError(t.path, "safetensors metadata has no 'config'");
    if (!o.config.empty())
      throw OptionError("config", "the model is a lipbench model file, whose config is in its metadata; " + option_ref("config") + " is for "
                                   "a released checkpoint (.ckpt)");
    return ImitatorConfig::from_json(cfg->second, t.path);
  }
  if (fmt != t.metadata.end())
    throw FormatError(t.path, std::string("not a lipbench Imitator model (safetensors metadata 'format' is '") + fmt->second +
                                  "', expected '" + kImitatorFormat + "')");
  // --config: the run's yaml, and/or (a .json file) the wav2vec2 config.json; several comma-separated.
  std::map<std::string, std::string> params;
  nlohmann::json w2v = nlohmann::json::object();
  std::string yaml = t.path, w2v_file;
  for (const std::string& f : split_commas(o.config)) {
    if (lower_extension(f) == ".json") {
      std::ifstream in(f);
      if (!in) throw NotFoundError(f, "cannot read the wav2vec2 config");
      w2v = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
      if (!w2v.is_object()) throw FormatError(f, "not a JSON object (a wav2vec2 config.json)");
      w2v_file = f;
    } else {
      for (auto& [k, v] : read_imitator_yaml(f)) params[k] = v;  // later files override, as the yamls merge
      yaml = f;
    }
  }
  return infer_imitator_config(t, params, yaml, w2v, w2v_file);
}

std::unique_ptr<Model> load_imitator(const TensorTable& file, const LoadOptions& o) {
  if (!o.dataset.empty() && o.dataset != "vocaset")
    throw OptionError("dataset", o.dataset + ": Imitator runs the VOCASET set-up only (its 50 -> 30 fps audio path)");
  TensorTable t = file;
  const ImitatorConfig c = imitator_config(t, o);
  auto fmt = file.metadata.find("format");
  const bool inferred = fmt == file.metadata.end() || fmt->second != kImitatorFormat;
  return std::make_unique<ImitatorAdapter>(ImitatorModel::load(t, c), inferred);
}

bool imitator_config_inferred(const Model& m) {
  const auto* a = dynamic_cast<const ImitatorAdapter*>(&m);
  return a && a->inferred();
}

// ---- the yaml subset ----------------------------------------------------------------------------

namespace {

std::string trim(const std::string& s) {
  size_t b = s.find_first_not_of(" \t\r"), e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

/// A line without its comment (a '#' at the start or after a blank, outside quotes).
std::string strip_comment(const std::string& s) {
  char quote = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '\'' || c == '"') {
      quote = c;
    } else if (c == '#' && (i == 0 || s[i - 1] == ' ' || s[i - 1] == '\t')) {
      return s.substr(0, i);
    }
  }
  return s;
}

std::string unquote(std::string v, const std::string& file, int line) {
  v = trim(v);
  if (!v.empty() && (v[0] == '"' || v[0] == '\'')) {
    if (v.size() < 2 || v.back() != v[0]) throw FormatError(file, "line " + std::to_string(line) + ": unterminated quoted string");
    return v.substr(1, v.size() - 2);
  }
  return v;
}

}  // namespace

std::map<std::string, std::string> read_imitator_yaml(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw NotFoundError(path, "cannot read the yaml config");
  const std::vector<std::string> want{"model", "params", "nn_model_cfg", "params"};
  std::vector<std::pair<int, std::string>> stack;  // (indent, key) of the open mappings
  std::map<std::string, std::string> out;
  std::string last_key;  // the key a block list's "- item" lines belong to
  bool found = false;
  std::string raw;
  for (int line = 1; std::getline(in, raw); ++line) {
    const std::string s = strip_comment(raw);
    if (trim(s).empty() || trim(s) == "---") continue;
    if (s.find('\t') != std::string::npos && s.find_first_not_of('\t') > 0)
      throw FormatError(path, "line " + std::to_string(line) + ": indentation with a tab");
    const int indent = static_cast<int>(s.find_first_not_of(' '));
    const std::string body = trim(s);
    // Whether the mappings open in `keys` are model.params.nn_model_cfg.params.
    auto in_params = [&](size_t depth) {
      if (depth != want.size()) return false;
      for (size_t i = 0; i < want.size(); ++i)
        if (stack[i].second != want[i]) return false;
      return true;
    };
    if (body[0] == '-') {  // an item of the block list of the key just opened
      if (!last_key.empty() && !stack.empty() && stack.back().second == last_key && stack.back().first <= indent &&
          in_params(stack.size() - 1)) {
        std::string& v = out[last_key];
        v += (v.empty() ? "" : " ") + unquote(body.substr(1), path, line);
      }
      continue;
    }
    const size_t colon = body.find(':');
    if (colon == std::string::npos || colon == 0)
      throw FormatError(path, "line " + std::to_string(line) + ": expected 'key: value' (lipbench reads a subset of "
                              "YAML: block mappings, scalars, lists)");
    const std::string key = unquote(body.substr(0, colon), path, line);
    const std::string value = trim(body.substr(colon + 1));
    while (!stack.empty() && stack.back().first >= indent) stack.pop_back();
    if (in_params(stack.size())) {
      found = true;
      if (!value.empty() && value[0] == '[') {
        if (value.back() != ']') throw FormatError(path, "line " + std::to_string(line) + ": a flow list must end on its line");
        std::string items, item;
        std::istringstream li(value.substr(1, value.size() - 2));
        while (std::getline(li, item, ','))
          if (!trim(item).empty()) items += (items.empty() ? "" : " ") + unquote(item, path, line);
        out[key] = items;
      } else if (!value.empty()) {
        out[key] = unquote(value, path, line);
      }
    }
    if (value.empty()) stack.emplace_back(indent, key);
    if (value.empty() && in_params(stack.size())) found = true;  // the section itself, maybe empty
    last_key = value.empty() ? key : std::string();
  }
  if (!found) throw FormatError(path, "no model.params.nn_model_cfg.params section");
  for (auto it = out.begin(); it != out.end();) it = it->second.empty() ? out.erase(it) : std::next(it);
  return out;
}

}  // namespace lipbench::runner
