#include "reports/result_json.hpp"

#include "core/version.hpp"
#include "metrics/registry.hpp"

namespace lipbench::reports {

nlohmann::json region_json(const Region& r) {
  nlohmann::json j;
  j["name"] = r.name;
  j["size"] = r.indices.size();
  j["sha256"] = r.sha256();
  j["deduplicated_from"] = r.original_size;
  j["source"] = r.source;
  return j;
}

nlohmann::json result_json(const metrics::EvalOutcome& out, const Provenance& prov) {
  nlohmann::json j;
  j["lipbench"] = {{"version", kVersion}, {"command", prov.command}};
  j["data"] = prov.data;
  j["pred"] = prov.pred;
  nlohmann::json metrics = nlohmann::json::object();
  for (const auto& name : out.metrics) {
    const metrics::MetricInfo& info = metrics::metric_info(name);
    nlohmann::json m;
    auto it = out.summary.find(name);
    m["value"] = it != out.summary.end() ? nlohmann::json(it->second) : nlohmann::json(nullptr);
    m["unit"] = info.unit;
    m["dialect"] = info.dialect;
    m["aggregation"] = metrics::to_string(info.aggregation);
    m["better"] = metrics::to_string(info.better);
    m["description"] = info.description;
    auto rk = prov.metric_region.find(name);
    if (rk != prov.metric_region.end() && prov.regions.contains(rk->second)) m["region"] = prov.regions[rk->second];
    if (info.region == metrics::RegionKind::kLipPair) m["lip_distance"] = prov.lip_source;
    m["alignment"] = out.alignment_policy;
    metrics[name] = m;
  }
  j["metrics"] = metrics;
  nlohmann::json seqs = nlohmann::json::array();
  for (const auto& s : out.sequences) {
    nlohmann::json q;
    q["id"] = s.id;
    q["subject"] = s.subject;
    if (!s.condition.empty()) q["condition"] = s.condition;
    if (s.sample >= 0) q["sample"] = s.sample;
    q["frames"] = s.frames;
    q["frames_dropped"] = s.frames_dropped;
    q["gt_frames"] = s.gt_frames;
    q["pred_frames"] = s.pred_frames;
    q["pred_file"] = s.pred_source;
    nlohmann::json mv = nlohmann::json::object();
    for (const auto& name : out.metrics) {
      auto it = s.score.values.find(name);
      if (it != s.score.values.end()) mv[name] = it->second;
    }
    q["metrics"] = mv;
    seqs.push_back(q);
  }
  j["sequences"] = seqs;
  j["warnings"] = out.warnings;
  return j;
}

}  // namespace lipbench::reports
