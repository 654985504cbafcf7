#pragma once
/// \file eval.hpp
/// The `eval` pipeline (load data, regions, lip source, predictions; score; provenance), shared by
/// `lipbench eval` and the commands that evaluate several methods (leaderboard, ablate).
#include <nlohmann/json.hpp>
#include <string>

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

/// Runs the whole evaluation without writing anything. \throw lipbench::Error on bad input.
EvalRun evaluate_predictions(const EvalArgs& a);

}  // namespace lipbench::cli
