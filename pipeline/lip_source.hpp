#pragma once
/// \file lip_source.hpp
/// Where the lip distance of lip_sync and the lip-distance plots comes from: FLAME's barycentric
/// lip landmarks, a vertex pair given or from the regions file, or FLAME's default pair.
///
///   LipSource ls = resolve_lip_source(request, dataset, regions.lip_pair, regions.source, V);
///   settings.lip_pair = ls.pair;  settings.lip_landmarks = ls.landmarks;
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/dataset_model.hpp"
#include "metrics/lip_distance.hpp"
#include "pipeline/eval_request.hpp"

namespace lipbench::pipeline {

/// FLAME's static landmark embedding: a pickle holding the arrays lmk_face_idx (L,) and
/// lmk_b_coords (L, 3). \throw FormatError naming `path` when it holds something else
struct LandmarkEmbedding {
  std::vector<int64_t> face_idx;
  std::vector<double> bary;  ///< L×3, row-major
};
LandmarkEmbedding read_landmark_embedding(const std::string& path);

/// The lip landmarks number `upper` and `lower` of `emb` placed on `faces` (Imitator's 45/49 by
/// default), each checked against V. \throw InputError naming `source` for a face or landmark
/// index out of range
std::pair<metrics::Landmark, metrics::Landmark> lip_landmarks_of(const std::vector<std::array<int32_t, 3>>& faces,
                                                                 const LandmarkEmbedding& emb, int64_t upper,
                                                                 int64_t lower, int64_t V, const std::string& source);

/// The lip-distance source (docs/CLI.md): --landmarks (+ --mesh, default the data's faces) with
/// --landmark-ids, else --lip-pair, else the regions file's lip_pair, else FLAME's 3533/3509 when
/// V = 5023. Shared by evaluation and the lip-distance plots.
struct LipSource {
  std::optional<LipPair> pair;
  std::optional<std::pair<metrics::Landmark, metrics::Landmark>> landmarks;
  nlohmann::json provenance;  ///< {"kind", "upper", "lower", "source"[, "mesh"]}
};
/// \throw InputError / FormatError naming the flag or file
LipSource resolve_lip_source(const EvalRequest& r, const Dataset& d, const std::optional<LipPair>& regions_pair,
                             const std::string& regions_source, int64_t V);

}  // namespace lipbench::pipeline
