#pragma once
/// \file shard.hpp
/// One shard of a job split over processes or machines (docs/SCALE.md): `--shard K/N` runs the
/// K-th of N shares of the sequences (or jobs) and `lipbench merge` puts the shards' results back
/// together. The split is a function of the sorted ids alone, the same on every machine:
///
///   Shard s = parse_shard("2/4");                    // or "auto" inside a Slurm job array
///   std::vector<size_t> mine = shard_select(ids, s); // positions in `ids` of shard 2's items
///
/// The ids are sorted by their bytes (std::string's <); of n sorted ids, shard K of N holds the
/// contiguous positions [floor((K−1)·n/N), floor(K·n/N)), so the shards' sizes differ by at most
/// one, and a shard may be empty when N > n.
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace lipbench::pipeline {

/// The K-th of N shares of a job (1 ≤ K ≤ N); 1/1 is the whole job.
struct Shard {
  int index = 1;  ///< K, from 1
  int count = 1;  ///< N
  bool whole() const noexcept { return count == 1; }
  /// "K/N".
  std::string text() const;
  bool operator==(const Shard&) const = default;
};

/// The environment, as shard_from_slurm reads it (std::getenv by default; tests pass a map).
using EnvLookup = std::function<std::optional<std::string>(const std::string& name)>;

/// Parses "K/N" (integers, 1 ≤ K ≤ N ≤ 1 000 000) or "auto" (shard_from_slurm).
/// \throw OptionError(option, ...) naming what is wrong: "expected K/N (e.g. 2/4) or auto, got '2-4'"
Shard parse_shard(const std::string& text, const std::string& option = "shard", const EnvLookup& env = {});

/// The shard of this task of a Slurm job array: SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_MIN,
/// SLURM_ARRAY_TASK_COUNT and SLURM_ARRAY_TASK_STEP (1 when unset): K = (ID − MIN) / STEP + 1,
/// N = COUNT. An array of 0-3, of 1-4 or of 0-6:2 gives the shards 1/4 … 4/4.
/// \throw OptionError(option, ...) outside a job array (no SLURM_ARRAY_TASK_ID), or when the
///        task ids are not an evenly stepped range (`--array=1,5,7`: use K/N with your own index)
Shard shard_from_slurm(const std::string& option = "shard", const EnvLookup& env = {});

/// Positions [begin, end) of shard `s` among `n` sorted ids.
std::pair<size_t, size_t> shard_range(size_t n, const Shard& s);

/// The positions in `ids` of shard `s`'s items, in the order of `ids`. The split is made on the
/// ids sorted by their bytes, so it does not depend on the order in which they were listed.
/// \throw InputError(InputName(what), ...) when an id appears twice (the split would be ambiguous)
std::vector<size_t> shard_select(const std::vector<std::string>& ids, const Shard& s, const std::string& what = "ids");

}  // namespace lipbench::pipeline
