#include "pipeline/lip_source.hpp"

#include <climits>
#include <exception>
#include <string>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "io/mesh.hpp"
#include "io/pickle.hpp"

namespace lipbench::pipeline {
namespace {

std::pair<int64_t, int64_t> parse_pair(const std::string& s, const std::string& option) {
  auto parts = split_commas(s);
  try {
    size_t a = 0, b = 0;
    if (parts.size() == 2) {
      long long u = std::stoll(parts[0], &a), l = std::stoll(parts[1], &b);
      if (a == parts[0].size() && b == parts[1].size() && u >= 0 && l >= 0) return {u, l};
    }
  } catch (const std::exception&) {
  }
  throw OptionError(option, "expected two non-negative integers 'U,L', got '" + s + "'");
}

}  // namespace

LandmarkEmbedding read_landmark_embedding(const std::string& path) {
  io::PyValue emb = io::read_pickle(path);
  const io::PyValue* fi = emb.get("lmk_face_idx");
  const io::PyValue* bc = emb.get("lmk_b_coords");
  if (!fi || !bc || !fi->is_array() || !bc->is_array())
    throw FormatError(path, "expected a dict with arrays 'lmk_face_idx' and 'lmk_b_coords'");
  return {fi->as_array().to_int64(), bc->as_array().to_double()};
}

std::pair<metrics::Landmark, metrics::Landmark> lip_landmarks_of(const std::vector<std::array<int32_t, 3>>& faces,
                                                                 const LandmarkEmbedding& emb, int64_t upper,
                                                                 int64_t lower, int64_t V, const std::string& source) {
  try {
    const std::vector<metrics::Landmark> lm = metrics::landmarks_from_embedding(faces, emb.face_idx, emb.bary);
    if (upper < 0 || lower < 0 || upper > INT32_MAX || lower > INT32_MAX)
      throw InputError(source, "lip landmark " + std::to_string(upper < 0 || upper > INT32_MAX ? upper : lower) +
                               " is outside [0, " + std::to_string(lm.size()) + ") of the landmark embedding");
    auto out = metrics::imitator_lip_landmarks(lm, static_cast<int>(upper), static_cast<int>(lower));
    metrics::check_landmark(out.first, V, "upper lip landmark");
    metrics::check_landmark(out.second, V, "lower lip landmark");
    return out;
  } catch (const Error& e) {
    throw InputError(source, e.located_reason());
  }
}

LipSource resolve_lip_source(const EvalRequest& a, const Dataset& d, const std::optional<LipPair>& regions_pair,
                             const std::string& regions_source, int64_t V) {
  LipSource out;
  if (!a.landmarks.empty()) {
    std::vector<std::array<int32_t, 3>> faces = d.faces;
    std::string mesh_src = d.path;
    if (!a.mesh.empty()) {
      faces = io::read_mesh(a.mesh).faces;
      mesh_src = a.mesh;
    }
    if (faces.empty()) throw InputError(a.landmarks, "barycentric landmarks need the mesh faces: pass " + option_ref("mesh"));
    const LandmarkEmbedding emb = read_landmark_embedding(a.landmarks);
    auto [u, l] = parse_pair(a.landmark_ids, "landmark_ids");
    out.landmarks = lip_landmarks_of(faces, emb, u, l, V, a.landmarks);
    out.provenance = {{"kind", "barycentric_landmarks"}, {"upper", u}, {"lower", l}, {"source", a.landmarks},
                       {"mesh", mesh_src}};
  } else {
    LipPair lp;
    std::string src;
    if (!a.lip_pair.empty()) {
      auto [u, l] = parse_pair(a.lip_pair, "lip_pair");
      lp = {static_cast<int32_t>(u), static_cast<int32_t>(l)};
      src = "--lip-pair";
    } else if (regions_pair) {
      lp = *regions_pair;
      src = regions_source;
    } else if (V == 5023) {
      lp = {metrics::kFlameUpperLipVertex, metrics::kFlameLowerLipVertex};
      src = "FLAME default (3533/3509)";
    } else {
      throw InputError(a.data, "no lip pair: the mesh has " + std::to_string(V) +
                                   " vertices (not FLAME's 5023) and the regions file has no lip_pair; pass " + option_ref("lip_pair") + " U,L");
    }
    if (lp.upper >= V || lp.lower >= V) {
      const std::string why = "lip pair " + std::to_string(lp.upper) + "," + std::to_string(lp.lower) + " outside [0, " +
                              std::to_string(V) + ")";
      if (!a.lip_pair.empty()) throw OptionError("lip_pair", why);
      throw InputError(src, why);
    }
    out.pair = lp;
    out.provenance = {{"kind", "vertex_pair"}, {"upper", lp.upper}, {"lower", lp.lower}, {"source", src}};
  }
  return out;
}

}  // namespace lipbench::pipeline
