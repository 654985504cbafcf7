#pragma once
/// \file h5summary.hpp
/// The generic key tree of any HDF5 file, for `lipbench inspect` (not only lipbench stores):
///
///   nlohmann::json tree = h5_summary("any.h5");
///   tree["members"]["sequences"]["type"];   // "group"
#include <nlohmann/json.hpp>
#include <string>

namespace lipbench::io {

/// Generic key tree of any HDF5 file, for `lipbench inspect`:
///   {"type": "group", "attributes": {...}, "members": {name: node, ...}}
///   dataset nodes: {"type": "dataset", "shape": [...], "dtype": "float32", "chunks": [...],
///                   "filters": ["shuffle", "gzip"], "attributes": {...}}
///   links to elsewhere: {"type": "soft link" | "external link"} (not followed)
/// Attribute values are given when small (strings, ≤ 16 numbers), else {"shape", "dtype"}.
/// At most 20 000 nodes and 32 levels are listed; a larger tree gets "truncated": true at the root.
/// \throw InputError when `path` is not an HDF5 file, FormatError when it cannot be read.
nlohmann::json h5_summary(const std::string& path);

}  // namespace lipbench::io
