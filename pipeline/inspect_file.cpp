#include "pipeline/inspect_file.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "core/error.hpp"
#include "io/audio.hpp"
#include "io/h5store.hpp"
#include "io/json_file.hpp"
#include "io/mapped_file.hpp"
#include "io/mesh.hpp"
#include "io/npy.hpp"
#include "io/npz.hpp"
#include "io/flame_model.hpp"
#include "io/pickle.hpp"
#include "io/safetensors.hpp"
#include "io/torch_checkpoint.hpp"
#include "runner/families.hpp"
#include "reports/compare.hpp"

namespace lipbench::pipeline {
namespace {
using nlohmann::json;

std::string lower_ext(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

json shape_json(const std::vector<int64_t>& shape) { return json(shape); }

/// min/max/mean of an array; streams float32 data in place (no copy), converts other dtypes.
json array_json(const io::NdArray& a, const io::MappedFile* map = nullptr) {
  json j;
  j["dtype"] = a.dtype.descr();
  j["shape"] = shape_json(a.shape);
  j["fortran_order"] = a.fortran_order;
  j["elements"] = a.size();
  if (a.size() == 0) return j;
  double mn = std::numeric_limits<double>::infinity(), mx = -mn, sum = 0;
  int64_t nonfinite = 0;
  auto feed = [&](double v) {
    if (!std::isfinite(v)) {
      ++nonfinite;
      return;
    }
    mn = std::min(mn, v);
    mx = std::max(mx, v);
    sum += v;
  };
  if (a.is_c_float32() && reinterpret_cast<uintptr_t>(a.bytes) % alignof(float) == 0) {
    // Streams through the map in 64 MB chunks, dropping each from the resident set once read, so
    // that a several-GB data_verts.npy is summarised in constant memory.
    auto p = reinterpret_cast<const float*>(a.bytes);
    constexpr int64_t kChunk = int64_t(1) << 24;  // floats
    for (int64_t c = 0; c < a.size(); c += kChunk) {
      const int64_t e = std::min(a.size(), c + kChunk);
      for (int64_t i = c; i < e; ++i) feed(p[i]);
      if (map) map->release(static_cast<size_t>(a.bytes - map->data()) + static_cast<size_t>(c) * 4,
                            static_cast<size_t>(e - c) * 4);
    }
  } else {
    for (double v : a.to_double()) feed(v);
  }
  const int64_t finite = a.size() - nonfinite;
  j["min"] = finite ? json(mn) : json(nullptr);
  j["max"] = finite ? json(mx) : json(nullptr);
  j["mean"] = finite ? json(sum / static_cast<double>(finite)) : json(nullptr);
  if (nonfinite) j["nan_or_inf"] = nonfinite;
  return j;
}

/// How much of a long container `inspect` shows: without --full, the first kShownItems entries of
/// every dict/list at every nesting level (then "… N more") and kShownDepth levels, so that
/// subj_seq_to_idx.pkl (subject → sentence → frame → row, ~100k entries) stays a screenful.
struct Limits {
  bool full = false;
  static constexpr size_t kShownItems = 10;
  static constexpr int kShownDepth = 4;
  static constexpr size_t kShownChars = 80;
  size_t items(size_t n) const { return full ? n : std::min(n, kShownItems); }
  bool descend(int depth) const { return full || depth < kShownDepth; }
};

/// What the FLAME layer reads from a FLAME model file (io/flame_model.hpp).
json flame_model_json(const io::FlameModel& m) {
  const int64_t expression = m.shape_dirs > 300 ? m.shape_dirs - 300 : 0;
  return {{"vertices", m.vertices},
          {"faces", m.faces.size()},
          {"shape_directions", std::min<int64_t>(m.shape_dirs, 300)},
          {"expression_directions", expression},
          {"pose_directions", m.pose_dirs},
          {"joints", m.joints},
          {"parents", m.parents},
          {"j_regressor", {{"storage", m.j_regressor_storage}, {"nonzeros", m.j_regressor_nonzeros}}},
          {"note", "read as the FLAME layer uses it: arrays rounded to float32, parents[0] = -1; the file's J is not used"}};
}

std::string pickle_key(const io::PyValue& k) {
  if (k.is_str()) return k.as_str();
  if (k.is_int()) return std::to_string(k.as_int());
  return "<" + k.kind_name() + ">";
}

json pickle_json(const io::PyValue& v, int depth, const Limits& lim) {
  if (v.is_array()) {
    json j = array_json(v.as_array());
    j["type"] = "ndarray";
    return j;
  }
  if (v.is_dict()) {
    const auto& d = v.as_dict();
    json j;
    j["type"] = "dict";
    j["len"] = d.size();
    if (lim.descend(depth)) {
      json items = json::object();
      const size_t shown = lim.items(d.size());
      size_t n = 0;
      for (const auto& [k, val] : d) {
        if (n++ == shown) break;
        items[pickle_key(k)] = pickle_json(val, depth + 1, lim);
      }
      j["items"] = items;
      if (d.size() > shown) {
        j["truncated"] = true;
        j["more"] = d.size() - shown;
      }
    }
    return j;
  }
  if (v.is_list() || v.is_tuple()) {
    const auto& items = v.is_list() ? v.as_list() : v.as_tuple();
    json j;
    j["type"] = v.kind_name();
    j["len"] = items.size();
    if (lim.descend(depth) && !items.empty()) {
      j["first"] = pickle_json(items.front(), depth + 1, lim);  // kept for scripts written before "items"
      json shown_items = json::array();
      const size_t shown = lim.items(items.size());
      for (size_t i = 0; i < shown; ++i) shown_items.push_back(pickle_json(items[i], depth + 1, lim));
      j["items"] = shown_items;
      if (items.size() > shown) {
        j["truncated"] = true;
        j["more"] = items.size() - shown;
      }
    }
    return j;
  }
  if (v.is_str()) {
    const std::string& str = v.as_str();
    json j{{"type", "str"}, {"value", lim.full ? str : str.substr(0, Limits::kShownChars)}};
    if (!lim.full && str.size() > Limits::kShownChars) j["len"] = str.size();
    return j;
  }
  if (v.is_tensor()) {  // a tensor of a PyTorch checkpoint outside its state dict (never read)
    const io::TorchTensorRef& t = v.as_tensor();
    return json{{"type", "tensor"}, {"dtype", t.dtype}, {"shape", t.size}};
  }
  if (v.is_object()) {  // a class outside the allow-list, named and never called
    const io::OpaqueObject& o = v.as_object();
    json j{{"type", "object"}, {"class", o.cls}};
    if (!o.instance) j["type"] = "global";
    if (!o.state.is_none()) j["state"] = pickle_json(o.state, depth + 1, lim);
    // a dict or list subclass (Lightning's AttributeDict): its items, shown as a dict or list
    if (!o.items.empty()) j["items"] = pickle_json(io::PyValue(io::PyValue::Dict(o.items)), depth + 1, lim);
    if (!o.list_items.empty()) j["list"] = pickle_json(io::PyValue(io::PyValue::List(o.list_items)), depth + 1, lim);
    return j;
  }
  if (v.is_bytes()) return json{{"type", "bytes"}, {"len", v.as_bytes().size()}};
  if (v.is_int()) return json{{"type", "int"}, {"value", v.as_int()}};
  if (v.is_float()) return json{{"type", "float"}, {"value", v.as_float()}};
  if (v.is_bool()) return json{{"type", "bool"}, {"value", v.as_bool()}};
  return json{{"type", "None"}};
}

const char* json_type_name(const json& v) {
  switch (v.type()) {
    case json::value_t::object: return "object";
    case json::value_t::array: return "array";
    case json::value_t::string: return "string";
    case json::value_t::boolean: return "bool";
    case json::value_t::null: return "null";
    case json::value_t::number_float: return "number";
    default: return "integer";
  }
}

/// A JSON value in one line: its type, and its size for containers or its value for scalars.
json json_member(const json& v) {
  json m{{"type", json_type_name(v)}};
  if (v.is_object() || v.is_array()) m["size"] = v.size();
  else if (v.is_string()) m["value"] = v.get<std::string>().substr(0, Limits::kShownChars);
  else m["value"] = v;
  return m;
}

const json* member(const json& j, const char* a, const char* b = nullptr) {
  if (!j.is_object() || !j.contains(a)) return nullptr;
  const json* p = &j[a];
  if (b) {
    if (!p->is_object() || !p->contains(b)) return nullptr;
    p = &(*p)[b];
  }
  return p;
}

/// A lipbench result JSON (`eval --json`, recognised by its "lipbench" and "metrics" keys) in the
/// terms a user compares runs by; anything else as its top-level keys with types and sizes.
json json_file_summary(const std::string& path, const Limits& lim) {
  const json doc = io::read_json_file(path);
  json j;
  if (doc.is_object() && doc.contains("lipbench") && doc.contains("metrics") && doc["metrics"].is_object()) {
    j["type"] = "lipbench-result";
    const json* version = member(doc, "lipbench", "version");
    j["lipbench_version"] = version ? *version : json(nullptr);
    j["method"] = doc.contains("method") && doc["method"].is_string() ? doc["method"].get<std::string>()
                                                                       : reports::method_name(doc);
    const json* data = member(doc, "data", "path");
    j["data"] = data ? *data : json(nullptr);
    const json* layout = member(doc, "data", "layout");
    if (layout) j["layout"] = *layout;
    const json* split = member(doc, "coverage", "split");
    j["split"] = split ? *split : json(nullptr);
    json metrics = json::object();
    for (const auto& [name, m] : doc["metrics"].items()) {
      const json* value = member(m, "value");
      const json* unit = member(m, "unit");
      metrics[name] = {{"value", value ? *value : json(nullptr)}, {"unit", unit ? *unit : json("")}};
    }
    j["metrics"] = metrics;
    const json* seqs = member(doc, "sequences");
    j["sequences"] = seqs && seqs->is_array() ? json(seqs->size()) : json(nullptr);
    const json* warnings = member(doc, "warnings");
    j["warnings"] = warnings && warnings->is_array() ? warnings->size() : 0;
    return j;
  }
  j["type"] = "json";
  j["top_level"] = json_type_name(doc);
  if (doc.is_object()) {
    json keys = json::object();
    const size_t shown = lim.items(doc.size());
    size_t n = 0;
    for (const auto& [k, v] : doc.items()) {
      if (n++ == shown) break;
      keys[k] = json_member(v);
    }
    j["len"] = doc.size();
    j["keys"] = keys;
    if (doc.size() > shown) j["more"] = doc.size() - shown;
  } else if (doc.is_array()) {
    j["len"] = doc.size();
    json items = json::array();
    for (size_t i = 0; i < lim.items(doc.size()); ++i) items.push_back(json_member(doc[i]));
    j["items"] = items;
    if (doc.size() > lim.items(doc.size())) j["more"] = doc.size() - lim.items(doc.size());
  } else {
    j["value"] = doc;
  }
  return j;
}

bool is_torch_name(const std::string& path) {
  std::string lower = std::filesystem::path(path).filename().string();
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  for (const char* e : {".pth", ".pt", ".ckpt", ".pth.tar"})
    if (lower.size() >= std::strlen(e) && lower.compare(lower.size() - std::strlen(e), std::string::npos, e) == 0) return true;
  return false;
}

json checkpoint_json(const CheckpointListing& l, const Limits& lim) {
  json j;
  j["type"] = "pytorch";
  j["archive"] = l.archive;
  j["version"] = l.version;
  j["state_dict"] = l.state_dict_key.empty() ? json(nullptr) : json(l.state_dict_key);
  if (!l.architecture.empty()) j["architecture"] = l.architecture;
  json tensors = json::object();
  for (const auto& t : l.tensors)
    tensors[t.name] = {{"dtype", t.dtype}, {"shape", t.shape}, {"elements", t.elements}, {"bytes", t.bytes}};
  j["tensors"] = tensors;
  j["tensor_count"] = l.tensors.size();
  j["parameters"] = l.elements;
  j["tensor_bytes"] = l.bytes;
  j["zero_copy"] = l.zero_copy;
  json entries = json::object();
  for (const auto& [k, v] : l.entries) entries[pickle_key(k)] = pickle_json(v, 1, lim);
  j["entries"] = entries;
  return j;
}

bool starts_with_bytes(const std::string& path, const std::string& magic) {
  std::ifstream in(path, std::ios::binary);
  std::string buf(magic.size(), '\0');
  in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
  return in.gcount() == static_cast<std::streamsize>(magic.size()) && buf == magic;
}

json inspect_one_file(const std::string& path, const Limits& lim) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw InputError(path, "no such file");
  const std::string ext = lower_ext(path);
  json j;
  j["file"] = path;
  j["bytes"] = std::filesystem::file_size(path, ec);
  if (ext == ".npy" || starts_with_bytes(path, "\x93NUMPY")) {
    j["type"] = "npy";
    auto map = io::MappedFile::open(path);
    j["array"] = array_json(io::map_npy(map), map.get());
  } else if (ext == ".npz") {
    j["type"] = "npz";
    json members = json::object();
    for (const auto& [name, arr] : io::read_npz(path)) members[name] = array_json(arr);
    j["arrays"] = members;
  } else if (ext == ".pkl" || ext == ".pickle") {
    j["type"] = "pickle";
    const io::PyValue root = io::read_pickle(path);
    j["content"] = pickle_json(root, 0, lim);
    if (root.is_dict()) {
      std::vector<std::string> keys;
      for (const auto& kv : root.as_dict())
        if (kv.first.is_str()) keys.push_back(kv.first.as_str());
      if (io::looks_like_flame_model(keys)) j["flame_model"] = flame_model_json(io::flame_model_from_pickle(root, path));
    }
  } else if (ext == ".json") {
    json summary = json_file_summary(path, lim);
    for (auto& [k, v] : summary.items()) j[k] = v;
  } else if (ext == ".h5" || ext == ".hdf5" || starts_with_bytes(path, "\x89HDF\r\n\x1a\n")) {
    j["type"] = io::is_store(path) ? "lipbench-store" : "hdf5";
    j["tree"] = io::h5_summary(path);
  } else if (ext == ".safetensors") {
    j["type"] = "safetensors";
    io::SafeTensors st = io::SafeTensors::open(path);
    json tensors = json::object();
    int64_t params = 0;
    for (const auto& [name, t] : st.tensors()) {
      tensors[name] = {{"dtype", t.dtype}, {"shape", t.shape}};
      params += t.numel();
    }
    j["tensors"] = tensors;
    j["parameters"] = params;
    j["metadata"] = st.metadata();
  } else if (is_torch_name(path) || io::is_torch_checkpoint(path)) {
    json c = checkpoint_json(list_checkpoint(path), lim);
    for (auto& [k, v] : c.items()) j[k] = v;
  } else if (io::is_mesh_file(path)) {
    j["type"] = "mesh";
    io::Mesh m = io::read_mesh(path);
    j["vertices"] = m.vertices();
    j["faces"] = m.faces.size();
    float mn[3] = {INFINITY, INFINITY, INFINITY}, mx[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int64_t v = 0; v < m.vertices(); ++v)
      for (int c = 0; c < 3; ++c) {
        mn[c] = std::min(mn[c], m.positions[static_cast<size_t>(v * 3 + c)]);
        mx[c] = std::max(mx[c], m.positions[static_cast<size_t>(v * 3 + c)]);
      }
    if (m.vertices() > 0) j["bbox"] = {{"min", {mn[0], mn[1], mn[2]}}, {"max", {mx[0], mx[1], mx[2]}}};
  } else {
    io::AudioInfo ai = io::audio_info(path);  // throws InputError when not audio either
    j["type"] = "audio";
    j["format"] = ai.format;
    j["sample_rate"] = ai.sample_rate;
    j["channels"] = ai.channels;
    j["frames"] = ai.frames;
    j["duration_s"] = ai.sample_rate > 0 ? static_cast<double>(ai.frames) / ai.sample_rate : 0.0;
  }
  return j;
}

}  // namespace

CheckpointListing list_checkpoint(const std::string& path) {
  const io::TorchCheckpoint ck = io::TorchCheckpoint::open(path);
  CheckpointListing l;
  l.path = path;
  l.archive = ck.archive_name();
  l.version = ck.version();
  l.state_dict_key = ck.state_dict_key();
  for (const auto& [name, t] : ck.tensors()) {
    l.tensors.push_back({name, t.dtype, t.shape, t.numel(), t.nbytes});
    l.elements += t.numel();
    l.bytes += t.nbytes;
  }
  l.zero_copy = ck.zero_copy_count();
  l.entries = ck.entries();
  // The runner's recognition (runner/families.hpp): the family and set-up, or the nearest family
  // and the tensors that do not fit it.
  try {
    const runner::Recognition r = runner::recognise_file(path);
    l.architecture = r.arch.empty() ? "none (" + r.reason + ")"
                                    : r.arch + (r.dataset.empty() ? "" : " (" + r.dataset + ")") + ": " + r.reason;
  } catch (const Error& e) {
    l.architecture = std::string("none (") + e.what() + ")";
  }
  return l;
}

nlohmann::json inspect_file(const std::string& path, bool full) {
  Limits lim;
  lim.full = full;
  return inspect_one_file(path, lim);
}

}  // namespace lipbench::pipeline
