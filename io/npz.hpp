#pragma once
/// \file npz.hpp
/// numpy .npz archives (zip of .npy, stored or deflated — np.savez / np.savez_compressed).
///
///   std::map<std::string, NdArray> arrs = read_npz("outputs.npz");   // keys without ".npy"
#include <map>
#include <string>

#include "io/ndarray.hpp"

namespace lipbench::io {

/// \throw FormatError(file, ...) for a bad zip, unsupported compression, CRC mismatch, a member that
/// is not a valid npy, or sizes beyond what the file can hold.
std::map<std::string, NdArray> read_npz(const std::string& path);
/// Names of the members (without ".npy") without decompressing.
std::vector<std::string> list_npz(const std::string& path);

}  // namespace lipbench::io
