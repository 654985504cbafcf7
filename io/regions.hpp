#pragma once
/// \file regions.hpp
/// Vertex regions (METRICS.md "Region sources"):
///  - FLAME's `FLAME_masks.pkl` (Python-2 pickle, dict name → int64 ndarray) or any pickle of that shape
///  - lipbench's `regions.json`: {"regions": {name: [indices]}, "lip_pair": {"upper": u, "lower": l}}
///    (a flat {name: [indices], "lip_pair": [u, l]} object is accepted too)
///  - index text files (CodeTalker's `lve.txt`: "1, 2, 3"; whitespace- or newline-separated): one
///    region named after the file stem
/// Indices are sorted and de-duplicated (Region::from_indices records it).
///
///   RegionSet rs = read_regions("FLAME_masks.pkl", 5023);
///   const Region& lips = rs.at("lips");      // 250 unique of 254
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/dataset_model.hpp"

namespace lipbench::io {

struct RegionSet {
  std::map<std::string, Region> regions;
  std::optional<LipPair> lip_pair;
  std::string source;
  /// \throw InputError(source, "no region 'x' (has: a, b, c)")
  const Region& at(const std::string& name) const;
};

/// Reads a region file by its extension (.pkl/.pickle, .json, anything else as an index text
/// file). `num_vertices` > 0 checks every index (and the lip pair) against [0, V): an error names
/// the file, the region and the first bad index. \throw InputError / FormatError
RegionSet read_regions(const std::string& path, int64_t num_vertices = 0);
/// Checks every region and the lip pair against [0, V). \throw InputError naming the source.
void check_regions(const RegionSet& rs, int64_t num_vertices);
/// Writes lipbench's regions.json (atomic).
void write_regions_json(const std::string& path, const RegionSet& rs);
/// `--region NAME=FILE` values: each "name=file", or a comma list "a=x.txt,b=y.txt".
/// \throw OptionError("region") for a part without '=', an empty name or file, a name given twice
std::vector<std::pair<std::string, std::string>> parse_region_files(const std::vector<std::string>& specs);
/// Adds (or replaces) each region `name` of `files` in `rs`, read from its file with read_regions:
/// an index file (a peer's lve.txt / fdd.txt) is one region, taken under `name`; a .json / .pkl must
/// hold one region or one named `name`. `rs.source` then names every file. \throw InputError / FormatError
void add_region_files(RegionSet& rs, const std::vector<std::pair<std::string, std::string>>& files,
                      int64_t num_vertices = 0);
/// Union of named regions (e.g. "forehead,eye_region") as a new Region named "a+b".
Region region_union(const RegionSet& rs, const std::vector<std::string>& names);

}  // namespace lipbench::io
