#include "pipeline/slcc_eval.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "metrics/slcc.hpp"

namespace lipbench::pipeline {
namespace {

constexpr const char* kRepo = "kaist-ami/Perceptual-3D-Talking-Head";
constexpr const char* kCommit = "530d0750f9dd8e7c84409c34d2888a115499f318";

nlohmann::json number(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

nlohmann::json pearson_json(const metrics::Pearson& p) { return {{"r", number(p.r)}, {"p_value", number(p.p)}, {"n", p.n}}; }

std::string trimmed(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t") - a + 1);
}

/// The file whose audio a sequence reads (FaceFormer-like layouts: <data>/wav/<id>.wav).
std::string audio_file(const std::string& data, const std::string& id) {
  return (std::filesystem::path(data) / "wav" / (id + ".wav")).string();
}

}  // namespace

bool take_slcc(std::string& metrics) {
  std::vector<std::string> kept;
  bool found = false;
  for (const std::string& piece : split_on(metrics, ',')) {
    const std::string item = trimmed(piece);
    if (item == "slcc") found = true;
    else kept.push_back(item);
  }
  if (!found) return false;
  std::string out;
  for (size_t i = 0; i < kept.size(); ++i) out += (i ? "," : "") + kept[i];
  metrics = out;
  return true;
}

void check_slcc_inputs(const Dataset& d, const std::vector<io::PredictionFile>& scored, const std::string& data) {
  const auto& map = metrics::slcc_mouth_map();
  const int32_t top = *std::max_element(map.begin(), map.end());
  for (const auto& f : scored) {
    const Sequence& s = d.sequences.at(f.id);
    if (s.vertices.vertices <= top)
      throw InputError(s.source, "SLCC reads FLAME's mouth_map (Perceptual-3D-Talking-Head, indices up to " +
                                     std::to_string(top) + "), but the mesh has " + std::to_string(s.vertices.vertices) +
                                     " vertices");
    if (s.audio.empty())
      throw InputError(audio_file(data, f.id), "SLCC needs the audio of sequence '" + f.id + "' (none found for its prediction " +
                                                   f.path + ")");
    try {
      (void)metrics::parse_slcc_name(f.id, s.subject);
    } catch (const InputError& e) {  // a level or code outside the tables: named by the prediction's file
      throw InputError(f.path, e.reason());
    }
  }
}

nlohmann::json slcc_block(const Dataset& d, const std::vector<io::PredictionFile>& scored, const std::vector<double>& lip,
                          const std::string& data) {
  check_slcc_inputs(d, scored, data);
  const auto& map = metrics::slcc_mouth_map();
  std::vector<metrics::SlccRow> rows;
  for (size_t i = 0; i < scored.size(); ++i) {
    const io::PredictionFile& f = scored[i];
    const Sequence& s = d.sequences.at(f.id);
    metrics::SlccRow r;
    r.key = std::filesystem::path(f.path).stem().string();
    r.name = metrics::parse_slcc_name(f.id, s.subject);
    r.speech = metrics::slcc_speech_rms(s.audio);
    r.lip = lip.at(i);
    rows.push_back(std::move(r));
  }
  const metrics::SlccResult res = metrics::slcc(rows);
  nlohmann::json levels = nlohmann::json::object();
  for (const auto& [level, p] : res.levels) levels[level] = pearson_json(p);
  nlohmann::json per = nlohmann::json::array();
  for (const auto& r : rows)
    per.push_back({{"prediction", r.key},
                   {"identity", r.name.identity},
                   {"emotion", r.name.emotion.empty() ? nlohmann::json(nullptr) : nlohmann::json(r.name.emotion)},
                   {"level", r.name.level.empty() ? nlohmann::json(nullptr) : nlohmann::json(r.name.level)},
                   {"speech_rms", number(r.speech)},
                   {"lip_intensity", number(r.lip)},
                   {"z_speech", number(r.z_speech)},
                   {"z_lip", number(r.z_lip)},
                   {"kept", r.kept}});
  return {{"value", number(res.overall.r)},
          {"p_value", number(res.overall.p)},
          {"n", res.overall.n},
          {"unit", "pearson r"},
          {"better", "higher"},
          {"levels", levels},
          {"identities", res.identities},
          {"dropped", res.dropped},
          {"rows", per},
          {"description",
           "Pearson r between speech intensity (RMS of the sequence audio's int16 samples) and lip intensity (RMS over "
           "frame pairs of the mean over mouth_map of the prediction's frame-to-frame displacement), each z-normalised "
           "per identity (ddof 1); rows with a NaN z dropped; levels: the same z-values per emotion level"},
          {"mouth_map", {{"entries", map.size()}, {"unique", std::set<int32_t>(map.begin(), map.end()).size()}, {"duplicates_kept", true}}},
          {"source", nlohmann::json::array({{{"repository", kRepo}, {"path", "evaluation/extract_rms.py"}, {"commit", kCommit}},
                                            {{"repository", kRepo}, {"path", "evaluation/extract_lip_intensity.py"}, {"commit", kCommit}},
                                            {{"repository", kRepo}, {"path", "evaluation/evaluate_SLCC.py"}, {"commit", kCommit}}})}};
}

}  // namespace lipbench::pipeline
