#pragma once
/// \file result_json.hpp
/// lipbench's result JSON (docs/CLI.md, "Result JSON") from a scoring outcome
/// (metrics/scoring_engine.hpp) and the provenance of the run.
///
///   metrics::EvalOutcome out = metrics::score_items(items, settings, opt);
///   nlohmann::json j = reports::result_json(out, provenance);
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "core/dataset_model.hpp"
#include "metrics/scoring_engine.hpp"

namespace lipbench::reports {

/// Provenance of a run, for the JSON.
struct Provenance {
  std::string command;
  nlohmann::json data;  ///< {"path", "layout", "fps", "sha256"}
  nlohmann::json pred;  ///< {"path", "fps", "condition"}
  nlohmann::json regions;  ///< name → {"name","size","sha256","deduplicated_from","source"} per metric region
  nlohmann::json lip_source;  ///< {"kind": "vertex_pair", "upper": u, "lower": l, "source": ...} or landmarks
  std::map<std::string, std::string> metric_region;  ///< metric → key into `regions`
};

nlohmann::json result_json(const metrics::EvalOutcome& out, const Provenance& prov);

/// Region provenance block: {"name", "size", "sha256", "deduplicated_from", "source"}.
nlohmann::json region_json(const Region& r);

}  // namespace lipbench::reports
