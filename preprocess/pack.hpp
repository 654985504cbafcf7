#pragma once
/// \file pack.hpp
/// `lipbench pack`: any dataset layout io::load_dataset reads (raw VOCASET, FaceFormer layout,
/// external sequences, a lipbench .h5) → one lipbench HDF5 store (io/h5store.hpp): sequences with
/// their audio, templates, regions and lip pair, mesh faces and splits, in one file written to a
/// temporary name and renamed into place.
///
///   PackOptions o; o.data = "/data/vocaset"; o.out = "vocaset.h5";
///   PackSummary s = pack_dataset(o);
///   std::puts(s.text().c_str());
///
/// \note Nothing is resampled: vertices keep the layout's frame rate (60 fps for VOCASET; the
/// `fps` attribute says so) and audio its own sample rate, so `eval --data F.h5` scores exactly as
/// `eval --data DIR`.
/// \note Ids: a store names sequences "<subject>_<sentence>". The raw and FaceFormer layouts
/// already do; an external-sequence folder's sequence "seq01" of subject "actor" is stored as
/// "actor_seq01" (splits are renamed alike) and PackSummary::renamed counts them.
/// \note Memory: mapped vertex pages are released after each sequence is written, so packing a
/// several-GB data_verts.npy keeps a small resident set (audio is held in memory: ~4 bytes per sample).
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace lipbench::preprocess {

struct PackOptions {
  std::string data;        ///< dataset folder or .h5
  std::string out;         ///< the .h5 to write; an existing file is refused unless `force`
  double data_fps = 0;     ///< overrides the layout's frame rate; required for external sequences
  std::string subject;     ///< subject name of an external-sequence folder (default: its name)
  int compression = 4;     ///< deflate level 0–9
  bool force = false;      ///< replace an existing `out`
  bool progress = true;    ///< progress bar on stderr (only when stderr is a terminal)
};

struct PackSummary {
  std::string out;
  std::string layout;          ///< layout packed from
  double fps = 0;
  int subjects = 0;
  int sequences = 0;
  int sequences_with_audio = 0;
  int renamed = 0;             ///< sequences whose id changed to "<subject>_<sentence>"
  int64_t frames = 0;          ///< over all sequences
  int64_t vertices = 0;        ///< V
  double audio_seconds = 0;
  int templates = 0;
  std::vector<std::string> regions;       ///< region names
  bool lip_pair = false;
  int64_t faces = 0;
  std::map<std::string, int> splits;      ///< split name → sequences
  uint64_t bytes = 0;                     ///< size of the written file
  /// A few human-readable lines: what was packed.
  std::string text() const;
};

/// \throw InputError / FormatError from loading (naming the file), InputError when `out` exists
///        (without force) or is the input itself, IOError (writing failed; nothing is left at
///        `out`), Interrupted.
PackSummary pack_dataset(const PackOptions& opt);

}  // namespace lipbench::preprocess
