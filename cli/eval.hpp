#pragma once
/// \file eval.hpp
/// The `eval` pipeline (load data, regions, lip source, predictions; score; provenance), shared by
/// `lipbench eval` and the commands that evaluate several methods (leaderboard, ablate).
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>

#include "core/dataset.hpp"
#include "metrics/lip_distance.hpp"

#include "reports/evaluation.hpp"

namespace lipbench::cli {

struct EvalArgs {
  std::string data, pred, regions, lip_pair, landmarks, mesh, landmark_ids = "45,49";
  std::string metrics = "all", split, condition, json, csv, markdown, subject;
  std::string upper_face = "forehead,eye_region", lips_region = "lips";
  double data_fps = 0, pred_fps = 30;
  int threads = 0;
  bool quiet = false;
};

struct EvalRun {
  reports::EvalOutcome outcome;
  nlohmann::json json;  ///< the result JSON (DESIGN.md)
  std::string method;   ///< name for tables: the prediction folder's name
};

/// The lip-distance source (docs/CLI.md): --landmarks (+ --mesh, default the data's faces) with
/// --landmark-ids, else --lip-pair, else the regions file's lip_pair, else FLAME's 3533/3509 when
/// V = 5023. Shared by `eval` and `plot lip-distance`.
struct LipSource {
  std::optional<LipPair> pair;
  std::optional<std::pair<metrics::Landmark, metrics::Landmark>> landmarks;
  nlohmann::json provenance;  ///< {"kind", "upper", "lower", "source"[, "mesh"]}
};
/// \throw InputError / FormatError naming the flag or file
LipSource resolve_lip_source(const EvalArgs& a, const Dataset& d, const std::optional<LipPair>& regions_pair,
                             const std::string& regions_source, int64_t V);

/// The ids of `split` in `d`, for commands that take --split: an unknown split or one with no
/// sequences is an InputError naming --split (and `data`).
std::vector<std::string> split_sequence_ids(const Dataset& d, const std::string& split, const std::string& data);

/// Runs the whole evaluation without writing anything. \throw lipbench::Error on bad input.
EvalRun evaluate_predictions(const EvalArgs& a);

}  // namespace lipbench::cli
