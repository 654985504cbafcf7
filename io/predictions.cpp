#include "io/predictions.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/error.hpp"
#include "io/h5store.hpp"
#include "io/npy.hpp"

namespace lipbench::io {
namespace fs = std::filesystem;

PredictionSet scan_predictions(const std::string& path) {
  PredictionSet ps;
  ps.path = path;
  std::error_code ec;
  if (fs::is_regular_file(path, ec)) {
    if (!is_store(path))
      throw InputError(path, "predictions must be a folder of .npy files or a lipbench .h5 store");
    ps.kind = "h5";
    for (const auto& id : store_sequence_ids(path)) ps.by_id[id].push_back({id, "", path});
    if (ps.by_id.empty()) throw InputError(path, "the prediction store holds no sequences");
    return ps;
  }
  if (!fs::is_directory(path, ec)) throw InputError(path, "prediction folder not found");
  ps.kind = "folder";
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(path)) {
    if (e.is_regular_file() && e.path().extension() == ".npy") files.push_back(e.path());
    else ps.ignored.push_back(e.path().filename().string());
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    std::string stem = f.stem().string();
    PredictionFile pf;
    pf.path = f.string();
    auto k = stem.find("_condition_");
    if (k != std::string::npos) {
      pf.id = stem.substr(0, k);
      pf.condition = stem.substr(k + 11);
    } else {
      pf.id = stem;
    }
    ps.by_id[pf.id].push_back(pf);
  }
  if (ps.by_id.empty()) throw InputError(path, "no predictions (<subject>_<sentence>[_condition_<name>].npy) in the folder");
  return ps;
}

std::vector<PredictionFile> select_predictions(const PredictionSet& ps, const std::string& condition) {
  std::vector<PredictionFile> out;
  for (const auto& [id, files] : ps.by_id) {
    if (condition.empty()) {
      if (files.size() > 1) {
        std::string conds;
        for (const auto& f : files) conds += (conds.empty() ? "" : ", ") + (f.condition.empty() ? "(none)" : f.condition);
        throw InputError(ps.path, "sequence '" + id + "' has predictions for several conditions (" + conds +
                                      "); choose one with --condition");
      }
      out.push_back(files.front());
    } else {
      auto it = std::find_if(files.begin(), files.end(), [&](const PredictionFile& f) { return f.condition == condition; });
      if (it == files.end()) {
        std::string conds;
        for (const auto& f : files) conds += (conds.empty() ? "" : ", ") + (f.condition.empty() ? "(none)" : f.condition);
        throw InputError(ps.path, "sequence '" + id + "' has no prediction for condition '" + condition + "' (has: " + conds + ")");
      }
      out.push_back(*it);
    }
  }
  return out;
}

VertexArray load_prediction(const PredictionSet& ps, const PredictionFile& f, int64_t expected_vertices,
                            bool scan_finite, double* fps) {
  if (fps) *fps = 0;
  if (ps.kind == "h5") {
    Sequence s = read_store_sequence(f.path, f.id);
    if (expected_vertices > 0 && s.vertices.vertices != expected_vertices)
      throw FormatError(f.path + ":" + f.id, "has " + std::to_string(s.vertices.vertices) + " vertices, expected " +
                                                 std::to_string(expected_vertices));
    if (fps) *fps = s.fps;
    return s.vertices;
  }
  return load_vertices_npy(f.path, expected_vertices, scan_finite);
}

}  // namespace lipbench::io
