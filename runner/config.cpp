#include "runner/config.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "runner/wav2vec2.hpp"

namespace lipbench::runner {
namespace {

using nlohmann::json;

[[noreturn]] void bad(const std::string& file, const std::string& what) { throw FormatError(file, "config: " + what); }

int get_int(const json& j, const char* key, int def, const std::string& file) {
  if (!j.contains(key)) return def;
  const json& v = j.at(key);
  if (!v.is_number_integer()) bad(file, std::string("'") + key + "' must be an integer");
  int64_t x = v.get<int64_t>();
  if (x <= 0 || x > (1 << 24)) bad(file, std::string("'") + key + "' = " + std::to_string(x) + " is out of range");
  return static_cast<int>(x);
}

double get_double(const json& j, const char* key, double def, const std::string& file) {
  if (!j.contains(key)) return def;
  const json& v = j.at(key);
  if (!v.is_number()) bad(file, std::string("'") + key + "' must be a number");
  return v.get<double>();
}

std::vector<int> get_list(const json& j, const char* key, const std::vector<int>& def, size_t n, const std::string& file) {
  if (!j.contains(key)) return def;
  const json& v = j.at(key);
  std::vector<int> out;
  if (v.is_number_integer()) {
    out.assign(n ? n : def.size(), 0);
    for (int& x : out) x = get_int(j, key, 0, file);
    return out;
  }
  if (!v.is_array() || v.empty() || v.size() > 64) bad(file, std::string("'") + key + "' must be a non-empty list of integers");
  for (const json& e : v) {
    if (!e.is_number_integer() || e.get<int64_t>() <= 0 || e.get<int64_t>() > (1 << 20))
      bad(file, std::string("'") + key + "' must hold positive integers");
    out.push_back(static_cast<int>(e.get<int64_t>()));
  }
  return out;
}

}  // namespace

ImitatorConfig ImitatorConfig::from_json(const std::string& text, const std::string& file) {
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) bad(file, "not a JSON object");
  ImitatorConfig c;
  c.conv_kernel = get_list(j, "conv_kernel", c.conv_kernel, 0, file);
  c.conv_stride = get_list(j, "conv_stride", c.conv_stride, c.conv_kernel.size(), file);
  c.conv_dim = get_list(j, "conv_dim", c.conv_dim, c.conv_kernel.size(), file);
  if (c.conv_dim.size() != c.conv_kernel.size() || c.conv_stride.size() != c.conv_kernel.size())
    bad(file, "conv_dim, conv_kernel and conv_stride must have the same length (" + std::to_string(c.conv_dim.size()) +
                  ", " + std::to_string(c.conv_kernel.size()) + ", " + std::to_string(c.conv_stride.size()) + ")");
  c.hidden_size = get_int(j, "hidden_size", c.hidden_size, file);
  c.num_layers = get_int(j, "num_layers", c.num_layers, file);
  c.num_heads = get_int(j, "num_heads", c.num_heads, file);
  c.intermediate_size = get_int(j, "intermediate_size", c.intermediate_size, file);
  c.pos_conv_kernel = get_int(j, "pos_conv_kernel", c.pos_conv_kernel, file);
  c.pos_conv_groups = get_int(j, "pos_conv_groups", c.pos_conv_groups, file);
  c.feature_dim = get_int(j, "feature_dim", c.feature_dim, file);
  c.decoder_heads = get_int(j, "decoder_heads", c.decoder_heads, file);
  c.decoder_ffn = get_int(j, "decoder_ffn", c.decoder_ffn, file);
  c.decoder_layers = get_int(j, "decoder_layers", c.decoder_layers, file);
  c.num_identity_classes = get_int(j, "num_identity_classes", c.num_identity_classes, file);
  c.vertice_dim = get_int(j, "vertice_dim", c.vertice_dim, file);
  c.leaky_slope = get_double(j, "leaky_slope", c.leaky_slope, file);
  c.input_fps = get_double(j, "input_fps", c.input_fps, file);
  c.output_fps = get_double(j, "output_fps", c.output_fps, file);
  if (j.contains("positional_encoding")) {
    if (!j["positional_encoding"].is_string()) bad(file, "'positional_encoding' must be a string");
    c.positional_encoding = j["positional_encoding"].get<std::string>();
  }
  if (c.positional_encoding != "imitator-constant" && c.positional_encoding != "sinusoidal")
    bad(file, "positional_encoding '" + c.positional_encoding + "' is not \"imitator-constant\" or \"sinusoidal\"");
  if (j.contains("first_token")) {
    if (!j["first_token"].is_string()) bad(file, "'first_token' must be a string");
    c.first_token = j["first_token"].get<std::string>();
  }
  if (c.first_token != "zeros" && c.first_token != "style")
    bad(file, "first_token '" + c.first_token + "' is not \"zeros\" or \"style\"");
  if (j.contains("train_subjects")) {
    const json& v = j["train_subjects"];
    if (!v.is_array()) bad(file, "'train_subjects' must be a list of subject names");
    for (const json& e : v) {
      if (!e.is_string() || e.get<std::string>().empty()) bad(file, "'train_subjects' must hold non-empty strings");
      const std::string name = e.get<std::string>();
      if (std::find(c.train_subjects.begin(), c.train_subjects.end(), name) != c.train_subjects.end())
        bad(file, "'train_subjects' names '" + name + "' twice");
      c.train_subjects.push_back(name);
    }
    if (static_cast<int>(c.train_subjects.size()) != c.num_identity_classes)
      bad(file, "'train_subjects' names " + std::to_string(c.train_subjects.size()) + " subjects, but the model has " +
                    std::to_string(c.num_identity_classes) + " identity classes (num_identity_classes)");
  }
  if (c.hidden_size % c.num_heads)
    bad(file, "hidden_size " + std::to_string(c.hidden_size) + " is not divisible by num_heads " + std::to_string(c.num_heads));
  if (c.hidden_size % c.pos_conv_groups)
    bad(file, "hidden_size " + std::to_string(c.hidden_size) + " is not divisible by pos_conv_groups " +
                  std::to_string(c.pos_conv_groups));
  if (c.feature_dim % c.decoder_heads)
    bad(file, "feature_dim " + std::to_string(c.feature_dim) + " is not divisible by decoder_heads " +
                  std::to_string(c.decoder_heads));
  if (c.vertice_dim % 3) bad(file, "vertice_dim " + std::to_string(c.vertice_dim) + " is not a multiple of 3");
  if (!(c.input_fps > 0 && c.input_fps < 1e4) || !(c.output_fps > 0 && c.output_fps < 1e4))
    bad(file, "input_fps and output_fps must be positive");
  if (!(c.leaky_slope >= 0 && c.leaky_slope < 1)) bad(file, "leaky_slope must be in [0, 1)");
  return c;
}

std::string ImitatorConfig::to_json() const {
  json j = {{"conv_dim", conv_dim},
            {"conv_kernel", conv_kernel},
            {"conv_stride", conv_stride},
            {"hidden_size", hidden_size},
            {"num_layers", num_layers},
            {"num_heads", num_heads},
            {"intermediate_size", intermediate_size},
            {"pos_conv_kernel", pos_conv_kernel},
            {"pos_conv_groups", pos_conv_groups},
            {"feature_dim", feature_dim},
            {"decoder_heads", decoder_heads},
            {"decoder_ffn", decoder_ffn},
            {"decoder_layers", decoder_layers},
            {"num_identity_classes", num_identity_classes},
            {"vertice_dim", vertice_dim},
            {"leaky_slope", leaky_slope},
            {"input_fps", input_fps},
            {"output_fps", output_fps},
            {"positional_encoding", positional_encoding},
            {"first_token", first_token}};
  if (!train_subjects.empty()) j["train_subjects"] = train_subjects;
  return j.dump();
}

Wav2Vec2Config ImitatorConfig::wav2vec2() const {
  Wav2Vec2Config w;
  w.conv_dim = conv_dim;
  w.conv_kernel = conv_kernel;
  w.conv_stride = conv_stride;
  w.hidden_size = hidden_size;
  w.num_layers = num_layers;
  w.num_heads = num_heads;
  w.intermediate_size = intermediate_size;
  w.pos_conv_kernel = pos_conv_kernel;
  w.pos_conv_groups = pos_conv_groups;
  return w;
}

std::map<std::string, std::vector<int64_t>> ImitatorConfig::expected_tensors(bool parametrized_pos_conv) const {
  std::map<std::string, std::vector<int64_t>> t;
  const int64_t H = hidden_size, D = feature_dim, C = num_identity_classes;
  t = wav2vec2_expected_tensors(wav2vec2(), "audio_encoder.", parametrized_pos_conv);
  t["audio_feature_map.weight"] = {D, H};
  t["audio_feature_map.bias"] = {D};
  for (int l = 0; l < decoder_layers; ++l) {
    const std::string p = "transformer_decoder.layers." + std::to_string(l) + ".";
    for (const char* a : {"self_attn", "multihead_attn"}) {
      t[p + a + ".in_proj_weight"] = {3 * D, D};
      t[p + a + ".in_proj_bias"] = {3 * D};
      t[p + a + ".out_proj.weight"] = {D, D};
      t[p + a + ".out_proj.bias"] = {D};
    }
    t[p + "linear1.weight"] = {decoder_ffn, D};
    t[p + "linear1.bias"] = {decoder_ffn};
    t[p + "linear2.weight"] = {D, decoder_ffn};
    t[p + "linear2.bias"] = {D};
    for (const char* n : {"norm1", "norm2", "norm3"}) {
      t[p + n + ".weight"] = {D};
      t[p + n + ".bias"] = {D};
    }
  }
  t["obj_vector.weight"] = {D, C};
  for (int k : {0, 2, 4, 6}) {
    t["vertice_map_r.decoder." + std::to_string(k) + ".weight"] = {D, D};
    t["vertice_map_r.decoder." + std::to_string(k) + ".bias"] = {D};
  }
  t["vertice_map_r.final_out_layer.weight"] = {vertice_dim, D};
  t["vertice_map_r.final_out_layer.bias"] = {vertice_dim};
  return t;
}

bool ImitatorConfig::ignored_tensor(const std::string& name) {
  return name == "PPE.pe" || name == "audio_encoder.masked_spec_embed" || name.rfind("lm_head.", 0) == 0 ||
         name.rfind("audio_encoder.lm_head.", 0) == 0;
}

}  // namespace lipbench::runner
