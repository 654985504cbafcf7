#pragma once
/// \file npz.hpp
/// numpy .npz archives (zip of .npy, stored or deflated — np.savez / np.savez_compressed).
///
///   std::map<std::string, NdArray> arrs = read_npz("outputs.npz");   // keys without ".npy"
///
/// \note The zip central directory is parsed by io/zip_archive.hpp (zip64 included: numpy writes zip64 local
/// headers for every member, and zip64 records for members or archives beyond 4 GiB). Stored
/// members point into a memory map of the archive (no copy); deflated members are inflated into
/// owned buffers after their npy header has been checked against the declared size. CRC-32 is
/// verified for every member. Sizes are bounded by the file size, by deflate's maximum ratio
/// (1032:1) and by kMaxNpzMemberBytes before anything is allocated.
#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "io/ndarray.hpp"

namespace lipbench::io {

/// Largest uncompressed member accepted (16 GiB).
inline constexpr size_t kMaxNpzMemberBytes = size_t{16} << 30;

/// \throw FormatError(file, ...) for a bad zip, unsupported compression, CRC mismatch, a member that
/// is not a valid npy, or sizes beyond what the file can hold. \throw InputError (cannot open)
/// Errors about a member name it: "outputs.npz: member 'pred.npy': CRC-32 mismatch ...".
/// Each array's `source` is "path[member.npy]".
std::map<std::string, NdArray> read_npz(const std::string& path);
/// The members named in `keys` (without ".npy") only; a key the archive does not have is absent
/// from the result. The other members are not parsed, so an archive may also hold arrays lipbench
/// cannot read (BEAT2's string scalars `model` and `gender`). \throw as read_npz for the members read
std::map<std::string, NdArray> read_npz_members(const std::string& path, const std::vector<std::string>& keys);
/// Names of the members (without ".npy"), in archive order, without decompressing.
std::vector<std::string> list_npz(const std::string& path);

/// Writes an uncompressed archive as np.savez does (members stored, `<name>.npy`, in the order
/// given; each member's bytes a whole .npy file, e.g. npy_bytes()), atomically (temp + rename).
/// Members and the archive stay below 4 GiB (no zip64). 	hrow IOError, InputError (too large)
void write_npz(const std::string& path, const std::vector<std::pair<std::string, std::string>>& members);

}  // namespace lipbench::io
