#include "pipeline/sample_metrics.hpp"

#include <algorithm>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "metrics/alignment.hpp"
#include "metrics/samples.hpp"
#include "pipeline/peer_sources.hpp"
#include "reports/result_json.hpp"

namespace lipbench::pipeline {

using namespace peer;  // the repositories and commits (pipeline/peer_sources.hpp)

/// The group of a prediction for the sample metrics: without samples a sequence's predictions are
/// its conditions (key: the id); with samples, the samples of one (sequence, condition) (key: the
/// file name without the sample part).
std::string sample_group_key(const io::PredictionFile& f, bool by_sample) {
  return by_sample && !f.condition.empty() ? f.id + "_condition_" + f.condition : f.id;
}

/// ProbTalk3D's evaluation.py splits 10 samples of a sequence into two halves of 5.
void check_probtalk3d_groups(const std::vector<io::PredictionFile>& scored, bool by_sample) {
  std::map<std::string, size_t> n;
  for (const auto& f : scored) ++n[sample_group_key(f, by_sample)];
  for (const auto& [key, count] : n)
    if (count != 10)
      throw OptionError("sample_metrics", "diversity_probtalk3d: ProbTalk3D's evaluation.py splits 10 samples of a "
                                           "sequence into two halves of 5; " + key + " has " + std::to_string(count) +
                                           " predictions");
}

SampleGroups sample_metric_groups(const std::vector<std::string>& sample_names, const std::vector<io::PredictionFile>& scored,
                                  const std::vector<ScoredPrediction>& kept, bool by_sample, int64_t V,
                                  const std::optional<Region>& sample_lips, const ProtocolPreset* protocol,
                                  const std::set<std::string>* only_ids) {
  // Each sequence's predictions, aligned with its ground truth as eval aligned them, cut to the
  // shortest of the group (the peers' scripts need equally long samples).
  // Without samples a sequence's predictions are its conditions (key: the id); with samples, the
  // samples of one (sequence, condition) (key: the file name without the sample part).
  if (kept.size() != scored.size()) throw std::logic_error("sample_metrics_json: one kept prediction per scored file");
  std::map<std::string, std::vector<size_t>> groups;
  for (size_t i = 0; i < scored.size(); ++i) groups[sample_group_key(scored[i], by_sample)].push_back(i);
  SampleGroups out;
  auto wants = [&](const char* name) { return std::count(sample_names.begin(), sample_names.end(), name) > 0; };
  // FaceDiffuser's compute_diversity reads only the predictions (never the ground truth): under its
  // preset a sequence's predictions are cut to their shortest, not to the ground truth.
  const bool fd_script = protocol && protocol->diversity_without_gt;
  // ProbTalk3D's shuffles follow one another through the sequences (numpy's seeded generator).
  metrics::ProbTalk3dShuffle pt_shuffle;
  for (const auto& [key, members] : groups) {
    if (only_ids && !only_ids->count(scored[members.front()].id)) {
      // Another shard's group: its shuffle is drawn all the same, so that the next group's is the
      // one the unsharded run draws (docs/SCALE.md).
      if (wants("diversity_probtalk3d")) pt_shuffle.next_order(members.size());
      continue;
    }
    SampleGroupSums& sums = out.sums[key];
    std::vector<const io::PredictionFile*> files;
    std::vector<const VertexArray*> loaded;
    std::vector<const metrics::AlignedPair*> aligned;
    for (size_t i : members) {
      files.push_back(&scored[i]);
      loaded.push_back(&kept[i].vertices);
      aligned.push_back(&kept[i].aligned);
    }
    const std::string& id = files.front()->id;
    int64_t T = std::numeric_limits<int64_t>::max();
    for (const metrics::AlignedPair* a : aligned) T = std::min(T, a->gt.frames);
    const size_t n = static_cast<size_t>(T * V * 3);
    std::vector<std::vector<float>> buf(aligned.size(), std::vector<float>(n));
    std::vector<float> gt(n);
    std::vector<const float*> ptrs;
    for (size_t i = 0; i < aligned.size(); ++i) {
      VertexArray v = aligned[i]->pred;
      v.frames = T;
      v.copy_frames_to(buf[i].data());
      ptrs.push_back(buf[i].data());
    }
    VertexArray g = aligned.front()->gt;
    g.frames = T;
    g.copy_frames_to(gt.data());
    nlohmann::json q = {{"predictions", files.size()}, {"frames", T}};
    if (by_sample) {
      q["sequence"] = id;
      if (!files.front()->condition.empty()) q["condition"] = files.front()->condition;
      std::vector<int64_t> ks;
      for (const io::PredictionFile* f : files) ks.push_back(f->sample);
      q["samples"] = ks;
    }
    if (files.size() >= 2 && wants("diversity_facediffuser")) {
      double dv = 0;
      if (fd_script) {
        int64_t Tp = std::numeric_limits<int64_t>::max();
        for (const VertexArray* p : loaded) Tp = std::min(Tp, p->frames);
        std::vector<std::vector<float>> raw(loaded.size(), std::vector<float>(static_cast<size_t>(Tp * V * 3)));
        std::vector<const float*> raw_ptrs;
        for (size_t i = 0; i < loaded.size(); ++i) {
          VertexArray v = *loaded[i];
          v.frames = Tp;
          v.copy_frames_to(raw[i].data());
          raw_ptrs.push_back(raw[i].data());
        }
        dv = metrics::diversity_m(raw_ptrs, Tp, V);
        q["diversity_facediffuser_frames"] = Tp;
      } else {
        dv = metrics::diversity_m(ptrs, T, V);
      }
      q["diversity_facediffuser"] = dv;
      sums.diversity = dv;
    }
    if (wants("diversity_probtalk3d")) {  // 10 predictions each: check_probtalk3d_groups
      const std::vector<size_t> order = pt_shuffle.next_order(files.size());
      const double dv = metrics::diversity_halves_m(ptrs, order, T, V);
      nlohmann::json halves = nlohmann::json::array();
      auto label = [&](size_t i) {
        return by_sample ? nlohmann::json(files[i]->sample) : nlohmann::json(files[i]->condition);
      };
      for (size_t i = 0; i < order.size() / 2; ++i) halves.push_back({label(order[i]), label(order[order.size() / 2 + i])});
      q["diversity_probtalk3d"] = dv;
      q["diversity_probtalk3d_pairs"] = halves;
      sums.diversity_probtalk3d = dv;
    }
    if (sample_lips) {
      const metrics::MeeCe e = metrics::mee_ce(gt.data(), ptrs, T, V, sample_lips->indices);
      q["mee_probtalk3d"] = e.mee_sum_m2 / static_cast<double>(T);
      q["ce_probtalk3d"] = e.ce_sum_m2 / static_cast<double>(T);
      const io::PredictionFile& closest = *files[static_cast<size_t>(e.closest)];
      q["ce_closest"] = by_sample ? nlohmann::json(closest.sample) : nlohmann::json(closest.condition);
      sums.mee_sum = e.mee_sum_m2;
      sums.ce_sum = e.ce_sum_m2;
      sums.frames = T;
    }
    out.per[key] = q;
  }
  return out;
}

nlohmann::json sample_metrics_block(const std::vector<std::string>& sample_names, const SampleGroups& groups, bool by_sample,
                                    const nlohmann::json& sample_lips_region, const ProtocolPreset* protocol) {
  // The aggregates add the groups up in the order of their keys, as the groups were scored.
  double div_sum = 0, mee_sum = 0, ce_sum = 0, pt_div_sum = 0;
  int64_t div_n = 0, frames_total = 0, pt_div_n = 0;
  for (const auto& [key, g] : groups.sums) {
    if (g.diversity) {
      div_sum += *g.diversity;
      ++div_n;
    }
    if (g.diversity_probtalk3d) {
      pt_div_sum += *g.diversity_probtalk3d;
      ++pt_div_n;
    }
    mee_sum += g.mee_sum;
    ce_sum += g.ce_sum;
    frames_total += g.frames;
  }
  const bool fd_script = protocol && protocol->diversity_without_gt;
  nlohmann::json sample_json = nlohmann::json::object();
  const nlohmann::json fd_src = src(kFaceDiffuser, "evaluation/compute_objective_metrics.py", kFaceDiffuserCommit);
  const nlohmann::json pt_src = src(kProbTalk3D, "evaluation.py", kProbTalk3DCommit);
  for (const auto& n : sample_names) {
    nlohmann::json m;
    if (n == "diversity_facediffuser") {
      m = {{"value", div_n > 0 ? nlohmann::json(div_sum / static_cast<double>(div_n)) : nlohmann::json(nullptr)},
           {"unit", "m"}, {"better", "higher"}, {"aggregation", "mean_over_sequences_with_2_or_more_predictions"},
           {"sequences", div_n}, {"source", fd_src},
           {"description", "mean over pairs i < j of a sequence's predictions of mean over t, v of |P_i - P_j|"}};
      if (fd_script)
        m["alignment"] = "facediffuser preset: as compute_diversity, a sequence's predictions at their own rate cut "
                         "to the shortest of them (not to the ground truth)";
    } else if (n == "diversity_probtalk3d") {
      m = {{"value", pt_div_n > 0 ? nlohmann::json(pt_div_sum / static_cast<double>(pt_div_n)) : nlohmann::json(nullptr)},
           {"unit", "m"}, {"better", "higher"}, {"aggregation", "mean_over_sequences"}, {"sequences", pt_div_n},
           {"source", pt_src},
           {"shuffle", {{"generator", "numpy legacy MT19937 (np.random.seed by pl.seed_everything)"},
                        {"seed", metrics::ProbTalk3dShuffle::kSeed},
                        {"draws_before_each_shuffle", "12 np.random.uniform per sample (HuBERT base layer drop)"},
                        {"sequence_order", "the groups' keys, sorted"}}},
           {"description", "10 samples shuffled as np.random.shuffle after seed 1234, then the mean over the 5 pairs "
                           "(first half, second half) of mean over t, v of |P_a - P_b|"}};
    } else {
      const bool mee = n == "mee_probtalk3d";
      m = {{"value", (mee ? mee_sum : ce_sum) / static_cast<double>(frames_total)}, {"unit", "m^2"}, {"better", "lower"},
           {"aggregation", "pooled_frames"}, {"region", sample_lips_region}, {"source", pt_src},
           {"description", mee ? "lve_codetalker of the mean of a sequence's predictions, pooled over all frames"
                               : "lve_codetalker of the prediction with the smallest summed LVE, pooled over all frames"}};
    }
    sample_json[n] = m;
  }
  sample_json["sequences"] = groups.per;
  sample_json["alignment"] = "each prediction aligned as eval aligns it, then a sequence's predictions cut to the shortest";
  if (by_sample) sample_json["predictions"] = "the _sample_<k> files of each (sequence, condition)";
  return sample_json;
}

nlohmann::json sample_metrics_json(const std::vector<std::string>& sample_names, const std::vector<io::PredictionFile>& scored,
                                   const std::vector<ScoredPrediction>& kept, bool by_sample, int64_t V,
                                   const std::optional<Region>& sample_lips, const ProtocolPreset* protocol) {
  const SampleGroups g = sample_metric_groups(sample_names, scored, kept, by_sample, V, sample_lips, protocol);
  return sample_metrics_block(sample_names, g, by_sample,
                              sample_lips ? reports::region_json(*sample_lips) : nlohmann::json(nullptr), protocol);
}

}  // namespace lipbench::pipeline
