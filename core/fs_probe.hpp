#pragma once
/// \file fs_probe.hpp
/// Whether a path is a regular file or a directory, without throwing: a missing path, a broken
/// link or a permission error answer "no". The layout detectors (io/dataset_loader.cpp, pipeline/inspect)
/// and the preprocessors ask this of many candidate names.
#include <filesystem>
#include <system_error>

namespace lipbench {

inline bool is_file(const std::filesystem::path& p) {
  std::error_code ec;
  return std::filesystem::is_regular_file(p, ec);
}

inline bool is_dir(const std::filesystem::path& p) {
  std::error_code ec;
  return std::filesystem::is_directory(p, ec);
}

}  // namespace lipbench
