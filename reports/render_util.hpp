#pragma once
// Internal helpers of the VTK renderers (not part of the public API).
#include <filesystem>
#include <string>

#include "core/error.hpp"

namespace lipbench::reports::detail {

/// VTK writers report failures through error codes and log lines, not exceptions: check that
/// `temp` exists and is non-empty. \throw IOError naming `final_path`
inline void check_written(const std::string& temp, const std::string& final_path, unsigned long vtk_error_code) {
  std::error_code ec;
  auto size = std::filesystem::file_size(temp, ec);
  if (vtk_error_code != 0 || ec || size == 0)
    throw IOError(final_path, "could not write the image (VTK error code " + std::to_string(vtk_error_code) + ")");
}

}  // namespace lipbench::reports::detail
