#pragma once
/// \file references.hpp
/// Reference-sequence selection for style adaptation: which N recordings of a new subject the
/// adaptation may see. The draw is seeded and deterministic, and recorded, so an adaptation run
/// can say exactly which sequences it used.
///
///   ReferenceSelection r = select_reference_set(dataset, "FaceTalk_170731_00024_TA", 4, 7);
///   // r.ids: 4 sequence ids in draw order; r.to_json() → {"subject", "n", "seed", "split", ...}
///   std::vector<std::string> ids = select_references(dataset, subject, 4, 7);   // the ids only
///
/// \note Candidates: the subject's sequences in `split` (default "adapt", which `lipbench synth`'s
/// splits.json defines for the test subjects). When the dataset defines no such split, or it holds
/// none of the subject's sequences, the fallback is the subject's sequences that are not in the
/// "test" split (all of them when there is no test split); `source` records which rule applied.
/// \note The draw: candidates sorted by id, then a partial Fisher–Yates shuffle with
/// `Rng::derive(seed, "references:" + subject)` (core/rng.hpp: xoshiro256** seeded through
/// splitmix64, identical on every platform): for i = 0 … n−1, j = i + below(m − i), swap(i, j); the
/// first n in that order. Consequences: the same (dataset, subject, seed) gives the same ids;
/// a larger n extends a smaller one (the first n of a draw of n' > n are the draw of n).
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"

namespace lipbench::preprocess {

struct ReferenceSelection {
  std::string subject;
  int n = 0;
  uint64_t seed = 0;
  std::string split;        ///< the split asked for
  std::string source;       ///< "split 'adapt'" or "fallback: not in split 'test'" / "fallback: all"
  int available = 0;        ///< number of candidates
  std::vector<std::string> ids;  ///< n ids, in draw order
  std::vector<std::string> excluded;  ///< candidates held out before the draw (validation sequences)
  /// {"subject", "n", "seed", "split", "source", "available", "ids"} (+ "excluded" when any)
  nlohmann::json to_json() const;
};

/// \throw InputError(d.path, ...) when `n` < 1, the subject has no sequences in the dataset, or `n`
///        exceeds the candidates ("... has only 3 sequences in split 'adapt' ...").
/// `exclude`: ids removed from the candidates before the draw (the validation sequences).
ReferenceSelection select_reference_set(const Dataset& d, const std::string& subject, int n, uint64_t seed,
                                        const std::string& split = "adapt", const std::vector<std::string>& exclude = {});

/// The candidates of the draw (sorted ids) and the rule that gave them (`source`).
/// \throw InputError(d.path, ...) when the subject has no sequences or none outside 'test'
std::vector<std::string> reference_candidates(const Dataset& d, const std::string& subject, const std::string& split,
                                              std::string* source = nullptr);

/// The ids of select_reference_set.
std::vector<std::string> select_references(const Dataset& d, const std::string& subject, int n, uint64_t seed,
                                           const std::string& split = "adapt");

}  // namespace lipbench::preprocess
