#pragma once
/// \file vertex_array.hpp
/// A T×V×3 float view (meters), frames outermost, that may own its buffer or point into a
/// memory map. Frames need not be adjacent: `frame_stride` (in floats) lets a 60 fps array be
/// read every other frame without copying.
///
///   VertexArray a = VertexArray::from_vector(std::move(buf), T, V);
///   VertexArray half = a.every(2);              // the field's G[::2], no copy
///   auto f0 = half.frame_matrix(0);             // V×3 row-major Eigen::Map
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace lipbench {

using RowMatrixX3f = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
using ConstFrameMap = Eigen::Map<const RowMatrixX3f>;

/// Something that can drop pages of a memory map from the resident set (io::MappedFile).
struct PageReleaser {
  virtual ~PageReleaser() = default;
  virtual void release_range(const void* p, size_t n) const noexcept = 0;
  /// Maps the range's pages in one go (cheaper than faulting them in one by one); a hint only.
  virtual void populate_range(const void* /*p*/, size_t /*n*/) const noexcept {}
  /// Copies the n mapped bytes at `p` into `out` by reading the file (pread) instead of touching
  /// the map. Why: the data is read once, so touching the map pays a page fault per 4 KiB page for
  /// pages that are never used again, while a read copies from the page cache with no fault; where
  /// faults are expensive (virtual machines with shadow page tables) that is most of the time
  /// (measured facts: bench/RESULTS.md, "Machine notes").
  /// Returns false when it could not (the caller then copies from the map).
  virtual bool read_range(const void* /*p*/, size_t /*n*/, void* /*out*/) const noexcept { return false; }
};

struct VertexArray {
  std::shared_ptr<const void> owner;  ///< keeps the buffer / mapping alive
  const float* data = nullptr;        ///< first float of frame 0
  int64_t frames = 0;                 ///< T
  int64_t vertices = 0;               ///< V
  int64_t frame_stride = 0;           ///< floats between frame t and t+1 (>= 3V)
  std::shared_ptr<const PageReleaser> pages;  ///< set when `data` points into a memory map

  /// Drops the mapped pages this view spans from the resident set (no-op for owned buffers);
  /// the view stays valid (pages are re-read from the page cache on access).
  void release_pages() const noexcept;
  /// Pre-faults the mapped pages this view spans (no-op for owned buffers).
  void prefetch_pages() const noexcept;

  bool empty() const noexcept { return frames == 0; }
  const float* frame(int64_t t) const noexcept { return data + t * frame_stride; }
  /// V×3 row-major view of frame t.
  ConstFrameMap frame_matrix(int64_t t) const noexcept { return ConstFrameMap(frame(t), vertices, 3); }
  /// Every `step`-th frame starting at frame 0 (step ≥ 1), as a view.
  VertexArray every(int64_t step) const;
  /// The first `n` frames (n ≤ frames), as a view.
  VertexArray first(int64_t n) const;
  /// A contiguous copy (frame_stride = 3V).
  std::vector<float> to_vector() const;
  /// Copies the frames into `out` (T·V·3 floats), through the file when the view is mapped.
  void copy_frames_to(float* out) const;

  /// Takes ownership of a contiguous T·V·3 buffer.
  static VertexArray from_vector(std::vector<float> buf, int64_t T, int64_t V);
};

}  // namespace lipbench
