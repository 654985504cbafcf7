#pragma once
/// \file zip_archive.hpp
/// The zip reader shared by numpy's .npz (io/npz.hpp) and PyTorch's checkpoints
/// (io/torch_checkpoint.hpp): the central directory (zip64 included), stored and deflated members,
/// CRC-32, size bounds. The archive is memory-mapped; a stored member is a view into the map (no
/// copy), a deflated one is inflated into an owned buffer.
///
///   ZipArchive z = ZipArchive::open("model.pth", "zip archive");
///   const ZipMember* m = z.find("model/data.pkl");
///   ZipData d = z.read(*m, /*max_bytes=*/size_t{1} << 32);   // d.data, d.size; d.owner keeps it alive
///
/// \note Bounds, checked before anything is allocated: the central directory and every member lie
/// inside the file, a deflated member's declared size is at most 1032 times its compressed size
/// (deflate's maximum ratio) and at most the caller's `max_bytes`; it must inflate to exactly the
/// declared size. Multi-disk archives and encrypted members are refused. Errors about one member
/// are thrown as FormatError with an empty file (the reason only): callers add the member's name
/// ("outputs.npz: member 'pred.npy': CRC-32 mismatch ...").
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace lipbench::io {

class MappedFile;

/// One central-directory entry. Sizes are the zip64 ones when the archive has them.
struct ZipMember {
  std::string name;
  uint16_t flags = 0;
  uint16_t method = 0;  ///< 0 stored, 8 deflated (others are refused when read)
  uint32_t crc = 0;
  uint64_t csize = 0;   ///< compressed bytes
  uint64_t usize = 0;   ///< uncompressed bytes
  uint64_t local_offset = 0;
};

/// A member's bytes. `owner` keeps `data` alive (the map for a stored member, the inflated
/// buffer for a deflated one).
struct ZipData {
  const uint8_t* data = nullptr;
  size_t size = 0;
  std::shared_ptr<const void> owner;
  bool in_map = false;  ///< true when `data` points into the archive's memory map (stored member)
};

/// Raw-deflate stream reader over an in-memory input, for callers that inflate a member in
/// pieces (npz checks the npy header before allocating the whole array). Errors are
/// FormatError with an empty file.
class ZipInflater {
 public:
  /// `source` names the archive (and member) in errors.
  ZipInflater(const uint8_t* in, size_t n, std::string source);
  ~ZipInflater();
  ZipInflater(const ZipInflater&) = delete;
  ZipInflater& operator=(const ZipInflater&) = delete;
  bool finished() const noexcept { return done_; }
  /// Fills out[0..n); returns the bytes produced (fewer only when the stream ended).
  size_t read(uint8_t* out, size_t n);

 private:
  struct State;
  std::unique_ptr<State> s_;
  const uint8_t* in_;
  size_t left_;
  bool done_ = false;
  std::string source_;
};

/// zlib's CRC-32 of n bytes (any n: fed in 1 GiB pieces).
uint32_t zip_crc32(const uint8_t* p, size_t n);
/// "0x1234abcd", for messages.
std::string zip_hex32(uint32_t v);

class ZipArchive {
 public:
  /// Maps `path` and reads its central directory. `kind` names what the file should be in the
  /// messages about a missing end-of-central-directory record ("zip/npz archive", "zip archive").
  /// \throw InputError (cannot open), FormatError(path, ...) for a bad or truncated directory.
  static ZipArchive open(const std::string& path, const std::string& kind = "zip archive");
  /// Same over an existing map.
  static ZipArchive from_map(std::shared_ptr<const MappedFile> map, const std::string& path,
                             const std::string& kind = "zip archive");

  const std::vector<ZipMember>& members() const noexcept { return members_; }
  /// The member of that exact name; nullptr when absent.
  const ZipMember* find(const std::string& name) const noexcept;
  const std::shared_ptr<const MappedFile>& map() const noexcept { return map_; }
  const std::string& path() const noexcept { return path_; }

  /// The compressed bytes of a member, after checking its local header: a view into the map.
  /// \throw FormatError(path(), ...) for an encrypted member, a compression method other than stored
  /// or deflated, a missing or mismatched local header, or data beyond the end of the file.
  ZipData raw(const ZipMember& m) const;
  /// The whole uncompressed member: stored → view into the map; deflated → inflated into an
  /// owned buffer of at most `max_bytes`. CRC-32 is checked unless `verify_crc` is false.
  /// \throw FormatError(path(), ...) as raw(), and for sizes beyond the bounds, truncated or corrupt
  /// compressed data, or a CRC mismatch.
  ZipData read(const ZipMember& m, size_t max_bytes, bool verify_crc = true) const;

 private:
  std::shared_ptr<const MappedFile> map_;
  std::vector<ZipMember> members_;
  std::string path_;
};

}  // namespace lipbench::io
