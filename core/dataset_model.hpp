#pragma once
/// \file dataset_model.hpp
/// The data model: sequences, templates, regions and a dataset holding them.
#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "core/vertex_array.hpp"

namespace lipbench {

/// One recorded (or predicted) sequence.
struct Sequence {
  std::string id;        ///< "<subject>_<sentence>", e.g. FaceTalk_170731_00024_TA_sentence21
  std::string subject;
  std::string sentence;
  double fps = 0;        ///< frame rate of `vertices`
  VertexArray vertices;  ///< T×V×3, meters
  std::vector<float> audio;  ///< mono samples in [-1, 1]; empty when absent
  int sample_rate = 0;       ///< of `audio`; 0 when absent
  std::string source;        ///< file the vertices came from (for error messages)
};

/// A subject's neutral mesh, in two precisions.
///
///   const Template& t = d.templates.at(seq.subject);
///   const std::vector<float>& f32 = t.positions;   // what the runner, baselines, adaptation read
///   metrics::fdd(a.pred, a.gt, t.positions_f64.data(), upper.indices);  // the metrics: double
///
/// \note Why two: VOCASET's and FaceFormer's templates.pkl hold float64 arrays. FDD subtracts the
///       template from every frame and takes the std over time of a squared distance, so rounding
///       the template to float32 shifts it by ~1e-6 relative; the metrics read `positions_f64`.
///       Everything that fed on the float template before (the runner, adaptation, baselines,
///       heat maps) keeps reading `positions`, so their outputs are unchanged.
struct Template {
  std::string subject;
  int64_t vertices = 0;              ///< V
  std::vector<float> positions;      ///< V×3 row-major, meters, rounded to float32
  /// V×3 row-major, meters, as the file stores them: float64 values unrounded, float32 values
  /// widened exactly (then double(positions[i]) == positions_f64[i]). Filled by every loader.
  std::vector<double> positions_f64;
  /// Sets positions_f64 to the exact widening of positions (for sources that store float32).
  void widen_positions() { positions_f64.assign(positions.begin(), positions.end()); }
};

/// A named vertex set (e.g. FLAME "lips"). Indices are sorted and unique.
struct Region {
  std::string name;
  std::vector<int32_t> indices;  ///< sorted, unique
  int64_t original_size = 0;     ///< entries in the source before de-duplication
  std::string source;            ///< file it came from
  bool deduplicated() const noexcept { return original_size != static_cast<int64_t>(indices.size()); }
  /// sha256 (hex) of the sorted indices as little-endian int32 — the provenance hash.
  std::string sha256() const;
  /// Builds a region from raw indices: sorts, de-duplicates, records the original size.
  static Region from_indices(std::string name, std::vector<int64_t> raw, std::string source);
};

/// A lip pair (upper, lower) vertex index.
struct LipPair {
  int32_t upper = 0;
  int32_t lower = 0;
};

struct Dataset {
  std::string path;
  std::string layout;  ///< "vocaset_raw", "faceformer", "external", "h5"
  double fps = 0;      ///< ground-truth frame rate
  std::map<std::string, Sequence> sequences;  ///< by id
  std::map<std::string, Template> templates;  ///< by subject
  std::map<std::string, Region> regions;      ///< by name
  std::optional<LipPair> lip_pair;
  std::string regions_source;                 ///< file the regions came from, empty if none
  std::vector<std::array<int32_t, 3>> faces;  ///< mesh triangles, may be empty
  std::map<std::string, std::set<std::string>> splits;  ///< split name → sequence ids
};

}  // namespace lipbench
