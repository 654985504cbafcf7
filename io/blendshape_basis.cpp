#include "io/blendshape_basis.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "core/error.hpp"
#include "io/mesh.hpp"
#include "io/ndarray.hpp"
#include "io/npz.hpp"

namespace lipbench::io {
namespace fs = std::filesystem;
namespace {

void check_finite(const std::vector<float>& v, const std::string& file, const std::string& what) {
  for (size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) throw FormatError(file, what + " holds a non-finite value (element " + std::to_string(i) + ")");
}

std::string trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r\n"), b = s.find_last_not_of(" \t\r\n");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

BlendshapeBasis read_npz_basis(const std::string& path, const std::vector<std::string>& order) {
  const auto arrs = read_npz_members(path, {"meanshape", "blendshape"});
  for (const char* key : {"meanshape", "blendshape"})
    if (!arrs.count(key))
      throw FormatError(path, std::string("has no '") + key + "' array (a blendshape basis .npz holds meanshape (V, 3) and "
                                                          "blendshape (C, V, 3), as UniTalker's)");
  const NdArray& m = arrs.at("meanshape");
  const NdArray& b = arrs.at("blendshape");
  const int64_t n = m.size();
  if (n % 3 != 0 || n == 0 || !(m.shape.size() == 1 || (m.shape.size() == 2 && m.shape[1] == 3)))
    throw FormatError(path, "'meanshape' has shape " + format_shape(m.shape) + ", expected (V, 3) or (V*3,)");
  const int64_t V = n / 3;
  const bool ok = (b.shape.size() == 3 && b.shape[1] == V && b.shape[2] == 3) || (b.shape.size() == 2 && b.shape[1] == 3 * V);
  if (!ok)
    throw FormatError(path, "'blendshape' has shape " + format_shape(b.shape) + ", expected (C, " + std::to_string(V) +
                                ", 3) or (C, " + std::to_string(3 * V) + ") for the " + std::to_string(V) + " vertices of 'meanshape'");
  const int64_t C = b.shape[0];
  if (C != static_cast<int64_t>(order.size()))
    throw FormatError(path, "has " + std::to_string(C) + " blendshapes, but the channel order of its rows names " +
                                std::to_string(order.size()) + " (give the order with --basis-channels)");
  BlendshapeBasis basis;
  basis.source = path;
  basis.kind = "npz";
  basis.vertices = V;
  basis.names = order;
  basis.neutral = m.to_float();
  basis.deltas = b.to_float();
  check_finite(basis.neutral, path, "'meanshape'");
  check_finite(basis.deltas, path, "'blendshape'");
  return basis;
}

bool is_mesh(const fs::path& p) {
  const std::string e = p.extension().string();
  return e == ".obj" || e == ".ply" || e == ".off" || e == ".OBJ" || e == ".PLY" || e == ".OFF";
}

BlendshapeBasis read_mesh_basis(const std::string& dir) {
  std::map<std::string, fs::path> meshes;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file() || !is_mesh(e.path())) continue;
    const std::string name = e.path().stem().string();
    if (meshes.count(name))
      throw FormatError(dir, "channel '" + name + "' is given twice (" + meshes[name].filename().string() + " and " +
                                 e.path().filename().string() + ")");
    meshes[name] = e.path();
  }
  const auto neutral = meshes.find("neutral");
  if (neutral == meshes.end())
    throw FormatError(dir, "has no neutral mesh (neutral.obj, .ply or .off): a blendshape folder holds neutral.<ext> and one "
                           "<channel>.<ext> per channel");
  BlendshapeBasis basis;
  basis.source = dir;
  basis.kind = "meshes";
  basis.neutral = read_mesh_positions(neutral->second.string());
  basis.vertices = static_cast<int64_t>(basis.neutral.size() / 3);
  for (const auto& [name, p] : meshes) {
    if (name == "neutral") continue;
    const std::vector<float> v = read_mesh_positions(p.string());
    if (v.size() != basis.neutral.size())
      throw FormatError(p.string(), "has " + std::to_string(v.size() / 3) + " vertices, but neutral has " +
                                        std::to_string(basis.vertices) + ": every mesh of a blendshape basis has its vertices");
    basis.names.push_back(name);
    for (size_t k = 0; k < v.size(); ++k) basis.deltas.push_back(v[k] - basis.neutral[k]);
  }
  if (basis.names.empty()) throw FormatError(dir, "has a neutral mesh but no channel meshes");
  return basis;
}

}  // namespace

const std::vector<std::string>& emotalk_channels() {
  static const std::vector<std::string> names = {
      "browDownLeft",      "browDownRight",     "browInnerUp",     "browOuterUpLeft",  "browOuterUpRight",
      "cheekPuff",         "cheekSquintLeft",   "cheekSquintRight", "eyeBlinkLeft",    "eyeBlinkRight",
      "eyeLookDownLeft",   "eyeLookDownRight",  "eyeLookInLeft",   "eyeLookInRight",   "eyeLookOutLeft",
      "eyeLookOutRight",   "eyeLookUpLeft",     "eyeLookUpRight",  "eyeSquintLeft",    "eyeSquintRight",
      "eyeWideLeft",       "eyeWideRight",      "jawForward",      "jawLeft",          "jawOpen",
      "jawRight",          "mouthClose",        "mouthDimpleLeft", "mouthDimpleRight", "mouthFrownLeft",
      "mouthFrownRight",   "mouthFunnel",       "mouthLeft",       "mouthLowerDownLeft", "mouthLowerDownRight",
      "mouthPressLeft",    "mouthPressRight",   "mouthPucker",     "mouthRight",       "mouthRollLower",
      "mouthRollUpper",    "mouthShrugLower",   "mouthShrugUpper", "mouthSmileLeft",   "mouthSmileRight",
      "mouthStretchLeft",  "mouthStretchRight", "mouthUpperUpLeft", "mouthUpperUpRight", "noseSneerLeft",
      "noseSneerRight",    "tongueOut"};
  return names;
}

std::vector<std::string> blendshape_order(const std::string& spec, const std::string& option) {
  if (spec == "emotalk" || spec == "unitalker") return emotalk_channels();
  std::string text = spec;
  if (!spec.empty() && spec[0] == '@') {
    std::ifstream in(spec.substr(1));
    if (!in) throw InputError(spec.substr(1), "cannot read the channel names");
    std::stringstream ss;
    ss << in.rdbuf();
    text = ss.str();
    std::replace(text.begin(), text.end(), '\n', ',');
  }
  std::vector<std::string> names;
  std::set<std::string> seen;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    item = trim(item);
    if (item.empty()) continue;
    if (!seen.insert(item).second) throw OptionError(option, "channel '" + item + "' is named twice in the channel order");
    names.push_back(item);
  }
  if (names.empty())
    throw OptionError(option, "names no channels: give emotalk (UniTalker's and EmoTalk's 52 ARKit names), @FILE or the names "
                              "joined by commas");
  return names;
}

BlendshapeBasis read_blendshape_basis(const std::string& path, const std::vector<std::string>& npz_order) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw NotFoundError(path, "blendshape basis not found");
  if (fs::is_directory(path, ec)) return read_mesh_basis(path);
  return read_npz_basis(path, npz_order.empty() ? emotalk_channels() : npz_order);
}

}  // namespace lipbench::io
