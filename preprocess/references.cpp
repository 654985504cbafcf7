#include "preprocess/references.hpp"

#include <algorithm>

#include "core/error.hpp"
#include "preprocess/synth.hpp"

namespace lipbench::preprocess {

std::vector<std::string> reference_candidates(const Dataset& d, const std::string& subject, const std::string& split,
                                              std::string* source) {
  std::vector<std::string> mine;  // sorted: d.sequences is a map by id
  for (const auto& [id, s] : d.sequences)
    if (s.subject == subject) mine.push_back(id);
  if (mine.empty()) throw InputError(d.path, "subject '" + subject + "' has no sequences in the dataset");
  std::vector<std::string> cand;
  std::string src;
  if (auto it = d.splits.find(split); it != d.splits.end())
    for (const auto& id : mine)
      if (it->second.count(id)) cand.push_back(id);
  if (!cand.empty()) {
    src = "split '" + split + "'";
  } else {
    auto test = d.splits.find("test");
    for (const auto& id : mine)
      if (test == d.splits.end() || !test->second.count(id)) cand.push_back(id);
    src = test == d.splits.end() ? "fallback: all of the subject's sequences (no split '" + split + "')"
                                 : "fallback: the subject's sequences not in split 'test'";
  }
  if (cand.empty())
    throw InputError(d.path, "subject '" + subject + "' has no sequences in split '" + split +
                                 "' and all of its sequences are in split 'test'");
  if (source) *source = src;
  return cand;
}

ReferenceSelection select_reference_set(const Dataset& d, const std::string& subject, int n, uint64_t seed,
                                        const std::string& split, const std::vector<std::string>& exclude) {
  if (n < 1) throw InputError(d.path, "the number of reference sequences must be at least 1, got " + std::to_string(n));
  ReferenceSelection r;
  r.subject = subject;
  r.n = n;
  r.seed = seed;
  r.split = split;
  std::vector<std::string> cand = reference_candidates(d, subject, split, &r.source);
  for (const std::string& x : exclude) {
    auto it = std::find(cand.begin(), cand.end(), x);
    if (it != cand.end()) {
      cand.erase(it);
      r.excluded.push_back(x);
    }
  }
  r.available = static_cast<int>(cand.size());
  if (n > r.available) {
    std::string held;
    for (const std::string& x : r.excluded) held += (held.empty() ? "" : ", ") + x;
    throw InputError(d.path, "asked for " + std::to_string(n) + " reference sequences of '" + subject + "' but there are only " +
                                 std::to_string(r.available) + " (" + r.source + ")" +
                                 (held.empty() ? std::string()
                                               : " besides the validation sequences " + held +
                                                     " (pass fewer " + option_ref("refs") + ", other " + option_ref("val_sentences") + ", or " + option_ref("val_sentences") + " none)"));
  }

  Rng rng = Rng::derive(seed, "references:" + subject);
  const int m = r.available;
  for (int i = 0; i < n; ++i) {
    const int j = i + rng.below(m - i);
    std::swap(cand[static_cast<size_t>(i)], cand[static_cast<size_t>(j)]);
  }
  cand.resize(static_cast<size_t>(n));
  r.ids = std::move(cand);
  return r;
}

std::vector<std::string> select_references(const Dataset& d, const std::string& subject, int n, uint64_t seed,
                                           const std::string& split) {
  return select_reference_set(d, subject, n, seed, split).ids;
}

nlohmann::json ReferenceSelection::to_json() const {
  nlohmann::json j = {{"subject", subject}, {"n", n},           {"seed", seed},          {"split", split},
                      {"source", source},   {"available", available}, {"ids", ids}};
  if (!excluded.empty()) j["excluded"] = excluded;
  return j;
}

}  // namespace lipbench::preprocess
