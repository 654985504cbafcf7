#pragma once
/// \file output_folder.hpp
/// Folder outputs (synth, preprocess) are written into `<out>.tmp-<pid>` and moved into place at
/// the end, so an interrupted or failed run leaves no half-written folder.
///
///   refuse_nonempty_output(out, force);                  // before any work
///   TempDir tmp{fs::path(out + ".tmp-" + std::to_string(getpid()))};
///   create_temp_tree(tmp, {"vertices_npy", "wav"});
///   ... write into tmp.path ...
///   move_folder_into_place(tmp, out, force);
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <string>
#include <utility>

#include "core/atomic_file.hpp"
#include "core/signals.hpp"

namespace lipbench::preprocess {

/// Removes the temporary output folder unless released (keep = true). The folder is registered
/// with the interrupt handler (core/signals.hpp), so a second Ctrl-C, which exits at once,
/// removes it too.
struct TempDir {
  explicit TempDir(std::filesystem::path p) : path(std::move(p)) { register_temp_dir(path.string()); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  ~TempDir() {
    if (!keep) {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
    unregister_temp_dir(path.string());
  }
  const std::filesystem::path path;
  bool keep = false;
};

/// Total size of the regular files below `dir` (a folder job's summary).
inline uint64_t folder_bytes(const std::filesystem::path& dir) {
  uint64_t n = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    if (e.is_regular_file()) n += e.file_size();
  return n;
}

/// \throw InputError when `out` exists and is not an empty folder, unless `force` (the job then
///        replaces it at the end, move_folder_into_place)
void refuse_nonempty_output(const std::string& out, bool force);

/// Creates `tmp.path` afresh (a stale one left by a killed run is removed) with `subdirs` inside.
/// \throw IOError naming the folder that could not be made
void create_temp_tree(const TempDir& tmp, std::initializer_list<const char*> subdirs);

/// Renames `tmp.path` to `out`. An empty existing `out` is replaced; a non-empty one only with
/// `force` (moved aside first and restored if the rename fails). \throw InputError, IOError
void move_folder_into_place(TempDir& tmp, const std::string& out, bool force);

}  // namespace lipbench::preprocess
