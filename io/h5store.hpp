#pragma once
/// \file h5store.hpp
/// lipbench's HDF5 dataset / prediction store (FORMATS.md):
///   /sequences/<subject>/<sentence>/vertices  (T, V, 3) float32, chunked by frame, deflate
///   /sequences/<subject>/<sentence>/audio     float32 mono (optional)
///     attributes on the sentence group: fps (double), sample_rate (int, when audio)
///   /templates/<subject>                      (V, 3) float32
///   /regions/<name>                           int32 (sorted unique); attribute lip_pair (int32[2])
///                                             on /regions when known
///   /mesh/faces                               (F, 3) int32
///   /splits/<name>                            variable-length strings (sequence ids), optional
///   root attributes: format ("lipbench-store"), format_version (1), source, creator
/// Written to a temporary name and renamed into place.
///
///   write_store("d.h5", dataset, {.source = "faceformer:/data/vocaset"});
///   Dataset d = read_store("d.h5");
#include <string>

#include "core/dataset.hpp"

namespace lipbench::io {

struct StoreWriteOptions {
  std::string source;      ///< where the data came from (root attribute)
  int compression = 4;     ///< deflate level 0–9
};

/// Writes the whole dataset (sequences with audio, templates, regions, lip pair, faces, splits).
/// \throw IOError; nothing is left at `path` on failure.
void write_store(const std::string& path, const Dataset& d, const StoreWriteOptions& opt = {});
/// Reads everything (vertices into memory). \throw InputError / FormatError(path, ...) with the HDF5 object named.
Dataset read_store(const std::string& path);
/// True when `path` is an HDF5 file with the lipbench store's root attribute.
bool is_store(const std::string& path);

}  // namespace lipbench::io
