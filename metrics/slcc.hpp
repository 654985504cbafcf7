#pragma once
/// \file slcc.hpp
/// SLCC, the speech–lip intensity correlation coefficient of kaist-ami/Perceptual-3D-Talking-Head
/// (evaluation/extract_rms.py, extract_lip_intensity.py, evaluate_SLCC.py; docs/METRICS.md "SLCC"):
/// a set-level metric. Each scored prediction is one row (speech intensity of its sequence's audio,
/// lip intensity of the prediction); both are z-normalised within each identity and the Pearson r
/// of the z-values is taken over all rows, and over the rows of each emotion level.
///
///   std::vector<metrics::SlccRow> rows = ...;   // one per prediction file
///   metrics::SlccResult r = metrics::slcc(rows);
///   r.overall.r;                                 // Pearson r; r.levels["level_2"].r
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/vertex_array.hpp"

namespace lipbench::metrics {

/// `mouth_map` of extract_lip_intensity.py as the file lists it: 254 FLAME indices, with the
/// duplicates it has (1590, 1593, 2726, 2729 twice each). The mean over it counts them twice.
const std::vector<int32_t>& slcc_mouth_map();

/// extract_rms.py's speech intensity: sqrt(mean(x²)) of the int16 sample values (no
/// normalisation), from lipbench's mono samples in [-1, 1] (int16 / 32768; a stereo file's channel
/// mean, as the script's np.mean(axis=1)). In double. NaN when `audio` is empty.
double slcc_speech_rms(const std::vector<float>& audio);

/// extract_lip_intensity.py's lip intensity of one sequence: per frame pair the mean over `map`
/// (duplicates kept) of ‖x_{t+1,v} − x_{t,v}‖, then the root mean square over the T − 1 pairs. In
/// the vertices' unit (metres). NaN when T < 2 (numpy's mean of nothing). \throw InputError
/// (InputName "mouth_map") when an index is outside [0, V).
double slcc_lip_intensity(const VertexArray& v, const std::vector<int32_t>& map);

/// What the script reads from a file name. `level` is "level_1".."level_3", or empty when the
/// name carries no emotion level (then SLCC is the overall r only).
struct SlccName {
  std::string identity, emotion, level, clip;
};

/// The identity, emotion and level of a sequence id, as the scripts parse them:
/// - Perceptual-3D-Talking-Head's `<identity>_<emotion>_level_<n>_<clip>` (split on '_':
///   [0], [1], "level_" + [3], [4]), n in 1..3;
/// - ProbTalk3D's 3D MEAD `<subject>_<seq>_<emotion code 0-7>_<intensity code 0-2>`
///   (datasets/3DMEAD_preprocess/process_animation.py: intensity 0 = level_1);
/// - anything else: identity `subject`, no emotion, no level.
/// \throw InputError(InputName(id)) for a level outside level_1..3 or a code outside the tables.
SlccName parse_slcc_name(const std::string& id, const std::string& subject);

/// One row of the script's table.
struct SlccRow {
  std::string key;       ///< the prediction (file stem), for the per-row output
  SlccName name;
  double speech = 0;     ///< slcc_speech_rms
  double lip = 0;        ///< slcc_lip_intensity
  double z_speech = 0, z_lip = 0;  ///< filled by slcc(); NaN for a dropped row
  bool kept = false;               ///< filled by slcc(): not dropped by the dropna
};

/// scipy.stats.pearsonr: r and its two-sided p-value (exact, from the beta distribution of r
/// under independence). r is NaN for fewer than 2 rows or a constant input (the script raises /
/// warns there); p is NaN then, and for n = 2.
struct Pearson {
  int64_t n = 0;
  double r = 0, p = 0;
};
Pearson pearson(const std::vector<double>& x, const std::vector<double>& y);

struct SlccResult {
  Pearson overall;
  std::map<std::string, Pearson> levels;    ///< by level, the levels present among the kept rows
  std::map<std::string, int64_t> identities;  ///< rows per identity (all rows)
  int64_t dropped = 0;                      ///< rows dropped for a NaN z-value
};

/// evaluate_SLCC.py on `rows` (their z-values and `kept` are filled in): z = (x − mean) / std per
/// identity, pandas' way (NaN values skipped, std with ddof = 1: a one-row identity gets NaN),
/// rows with a NaN z dropped, then Pearson r over the kept rows and over each level's kept rows.
SlccResult slcc(std::vector<SlccRow>& rows);

}  // namespace lipbench::metrics
