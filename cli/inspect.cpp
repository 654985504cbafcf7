// `lipbench inspect FILE [--json]`: what is in an npy/npz/pkl/h5/safetensors/audio/mesh file.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "core/error.hpp"
#include "io/audio.hpp"
#include "io/h5store.hpp"
#include "io/mapped_file.hpp"
#include "io/mesh.hpp"
#include "io/npy.hpp"
#include "io/npz.hpp"
#include "io/pickle.hpp"
#include "io/safetensors.hpp"

namespace lipbench::cli {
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

json pickle_json(const io::PyValue& v, int depth) {
  constexpr size_t kMaxItems = 12;
  if (v.is_array()) {
    json j = array_json(v.as_array());
    j["type"] = "ndarray";
    return j;
  }
  if (v.is_dict()) {
    json j;
    j["type"] = "dict";
    j["len"] = v.as_dict().size();
    if (depth < 4) {
      json items = json::object();
      size_t n = 0;
      for (const auto& [k, val] : v.as_dict()) {
        if (n++ == kMaxItems) break;
        std::string key = k.is_str() ? k.as_str() : k.is_int() ? std::to_string(k.as_int()) : "<" + k.kind_name() + ">";
        items[key] = pickle_json(val, depth + 1);
      }
      j["items"] = items;
      if (v.as_dict().size() > kMaxItems) j["truncated"] = true;
    }
    return j;
  }
  if (v.is_list() || v.is_tuple()) {
    const auto& items = v.is_list() ? v.as_list() : v.as_tuple();
    json j;
    j["type"] = v.kind_name();
    j["len"] = items.size();
    if (depth < 4 && !items.empty()) j["first"] = pickle_json(items.front(), depth + 1);
    return j;
  }
  if (v.is_str()) return json{{"type", "str"}, {"value", v.as_str().substr(0, 80)}};
  if (v.is_bytes()) return json{{"type", "bytes"}, {"len", v.as_bytes().size()}};
  if (v.is_int()) return json{{"type", "int"}, {"value", v.as_int()}};
  if (v.is_float()) return json{{"type", "float"}, {"value", v.as_float()}};
  if (v.is_bool()) return json{{"type", "bool"}, {"value", v.as_bool()}};
  return json{{"type", "None"}};
}

bool starts_with_bytes(const std::string& path, const std::string& magic) {
  std::ifstream in(path, std::ios::binary);
  std::string buf(magic.size(), '\0');
  in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
  return in.gcount() == static_cast<std::streamsize>(magic.size()) && buf == magic;
}

json inspect_file(const std::string& path) {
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
    j["content"] = pickle_json(io::read_pickle(path), 0);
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

void print_tree(const json& j, const std::string& indent) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it.value().is_object()) {
      std::printf("%s%s:\n", indent.c_str(), it.key().c_str());
      print_tree(it.value(), indent + "  ");
    } else {
      std::printf("%s%s: %s\n", indent.c_str(), it.key().c_str(), it.value().dump().c_str());
    }
  }
}

}  // namespace

void add_inspect(CLI::App& app) {
  auto file = std::make_shared<std::string>();
  auto as_json = std::make_shared<bool>(false);
  auto* c = app.add_subcommand("inspect", "Show what is in an npy/npz/pkl/h5/safetensors/wav/mesh file");
  c->add_option("FILE", *file, "The file")->required();
  c->add_flag("--json", *as_json, "Print JSON instead of an indented summary");
  c->callback([file, as_json] {
    json j = inspect_file(*file);
    if (*as_json) std::printf("%s\n", j.dump(2).c_str());
    else print_tree(j, "");
  });
}

}  // namespace lipbench::cli
