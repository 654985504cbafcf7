#pragma once
/// \file h5store.hpp
/// lipbench's HDF5 dataset / prediction store (FORMATS.md):
///   /sequences/<subject>/<sentence>/vertices  (T, V, 3) float32, chunked by frame (chunk (k, V, 3),
///                                             k frames ≈ 256 KB), shuffle + deflate
///   /sequences/<subject>/<sentence>/audio     float32 mono (optional), chunked, shuffle + deflate
///     attributes on the sentence group: fps (float64), sample_rate (int32, when audio)
///   /templates/<subject>                      (V, 3) float32
///   /regions/<name>                           int32 (sorted unique); attribute original_size (int64)
///     attributes on /regions: lip_pair (int32[2], upper, lower) when known, source (string)
///   /mesh/faces                               (F, 3) int32
///   /splits/<name>                            1-D variable-length UTF-8 strings (sequence ids)
///   root attributes: format ("lipbench-store"), format_version (1), source, creator
///                    ("lipbench <version>"), layout (layout the data was packed from), fps (float64)
/// Every group is optional (a prediction store holds only /sequences). Strings are written as
/// variable-length UTF-8; fixed-length strings (numpy 'S') are read too.
/// Written to a temporary name and renamed into place.
///
///   write_store("d.h5", dataset, {.source = "faceformer:/data/vocaset"});
///   Dataset d = read_store("d.h5");                         // everything, into memory
///   for (auto& id : store_sequence_ids("pred.h5"))           // or one sequence at a time
///     Sequence s = read_store_sequence("pred.h5", id);
///   nlohmann::json tree = h5_summary("any.h5");  // any HDF5 file, for `lipbench inspect` (h5summary.hpp)
///
/// \note Sequence ids in a store are always "<subject>_<sentence>": a sequence whose `id` differs
///       is read back under that id.
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"
#include "io/h5summary.hpp"  // h5_summary, declared here before it had its own file

namespace lipbench::io {

struct StoreWriteOptions {
  std::string source;      ///< where the data came from (root attribute)
  int compression = 4;     ///< deflate level 0–9 (0: no filters)
  /// Called after each sequence is written (progress; releasing its mapped pages). May be empty.
  std::function<void(const Sequence&)> on_sequence;
};

/// Sanity limits a store must respect (a lying header must fail before allocating).
inline constexpr int64_t kStoreMaxVertices = 10'000'000;      ///< V
inline constexpr int64_t kStoreMaxFrames = 100'000'000;       ///< T
inline constexpr int64_t kStoreMaxAudioSamples = 4'000'000'000;
inline constexpr int64_t kStoreMaxSequences = 10'000'000;     ///< members of one group

/// Writes the whole dataset (sequences with audio, templates, regions, lip pair, faces, splits).
/// Every sequence needs a non-empty subject and sentence (no '/'), distinct per sequence.
/// \throw IOError (cannot create / write; nothing is left at `path`, an existing file is kept)
/// \throw InputError (dataset cannot be stored: missing names, duplicates, inconsistent sizes)
void write_store(const std::string& path, const Dataset& d, const StoreWriteOptions& opt = {});

/// Reads everything (vertices into memory, owning buffers); layout "h5", ids "<subject>_<sentence>".
/// \throw InputError (not HDF5, or HDF5 but not a lipbench store)
/// \throw FormatError(path, "<object>: ...") for a malformed store (wrong rank/dtype, V differing
///        from the subject's template, NaN/Inf naming the frame, sizes beyond the limits).
Dataset read_store(const std::string& path);

/// True when `path` is an HDF5 file whose root attribute format is "lipbench-store". Never throws.
bool is_store(const std::string& path) noexcept;

/// Ids ("<subject>_<sentence>") of the store's sequences, sorted. \throw as read_store
std::vector<std::string> store_sequence_ids(const std::string& path);

/// Reads one sequence (checked as in read_store, V against the subject's template when present).
/// \throw InputError when `id` is not in the store, else as read_store
Sequence read_store_sequence(const std::string& path, const std::string& id);

}  // namespace lipbench::io
