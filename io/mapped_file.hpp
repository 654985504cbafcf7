#pragma once
/// \file mapped_file.hpp
/// A read-only memory map of a whole file (large arrays are never read whole:
/// docs/ARCHITECTURE.md "Performance targets").
///
///   auto m = MappedFile::open("data_verts.npy");   // shared_ptr, keeps the map alive
///   const uint8_t* p = m->data(); size_t n = m->size();
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "core/vertex_array.hpp"

namespace lipbench::io {

class MappedFile : public PageReleaser {
 public:
  /// \throw InputError when the file cannot be opened or mapped. Empty files map to size 0.
  /// `huge_pages`: advise transparent huge pages (MADV_HUGEPAGE) from the start. Where the file
  /// is not yet in the page cache, the kernel then reads it (from the header's first read on) into
  /// 2 MiB folios that are mapped with one page-table entry each; on a VM with shadow page tables,
  /// the first touch of a 4 KiB mapping costs a hypervisor fault, so a 380 MB model is read 3–5×
  /// faster in a new process (bench/RESULTS.md, "Imitator inference"). Cached pages keep their size.
  static std::shared_ptr<const MappedFile> open(const std::string& path, bool huge_pages = false);
  ~MappedFile() override;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  const uint8_t* data() const noexcept { return data_; }
  size_t size() const noexcept { return size_; }
  const std::string& path() const noexcept { return path_; }
  /// The open file the map was made from (valid while the map lives): for reading its identity
  /// (fstat) or hashing the same file (runner::read_tensor_table) without opening the path again.
  int fd() const noexcept { return fd_; }
  /// Tells the kernel the pages in [offset, offset+len) will not be needed again (drops them from
  /// this process's resident set; they stay in the page cache).
  void release(size_t offset, size_t len) const noexcept;
  /// PageReleaser: `p` must point into this map.
  void release_range(const void* p, size_t n) const noexcept override;
  /// Pre-faults [offset, offset+len) with MADV_POPULATE_READ (Linux ≥ 5.14; ignored elsewhere).
  void populate(size_t offset, size_t len) const noexcept;
  void populate_range(const void* p, size_t n) const noexcept override;
  bool read_range(const void* p, size_t n, void* out) const noexcept override;

 private:
  MappedFile() = default;
  const uint8_t* data_ = nullptr;
  size_t size_ = 0;
  int fd_ = -1;  ///< kept open for read_range
  std::string path_;
};

}  // namespace lipbench::io
