#pragma once
/// \file block_pool.hpp
/// The runner's activation memory: float blocks that are huge-page backed when large and kept for
/// reuse when freed, so that a forward pass faults its activation memory in once, not once per
/// layer.
///
///   FloatBuffer h(static_cast<size_t>(T) * C);   // T × C floats, contents unspecified
///   linear(x, T, in, W, b, C, h.data());          // kernels.hpp
///   release_cached_blocks();                      // the stage is over: give the kept blocks back
#include <cstddef>
#include <memory>
#include <vector>

namespace lipbench::runner {

/// Memory for activations: blocks of 256 KiB and more are 2 MiB-aligned and advised as
/// transparent huge pages (MADV_HUGEPAGE): the first touch of fresh memory costs one page fault
/// per page, which can dominate the cost of an activation buffer where faults are expensive (under
/// virtualisation), and a 2 MiB page takes one fault instead of 512 (the measured cost per fault
/// is in bench/RESULTS.md, section "Machine notes"); smaller blocks come from malloc.
/// Released with free_floats, which keeps large blocks (up to 256 MiB in all) and hands them out
/// again to requests of about their size, so that a forward pass touches its activation memory
/// once instead of once per layer; a request that none fits releases the kept blocks first, so
/// they never raise the peak.
/// Contents of a block from alloc_floats are unspecified (never assume zeros).
float* alloc_floats(size_t n);
void free_floats(float* p) noexcept;
/// Bytes of freed blocks kept for reuse right now (diagnostics and tests).
size_t cached_block_bytes() noexcept;
/// Releases the kept blocks: called when a stage that used them is over and what comes next is
/// allocated elsewhere (the runner's output vectors), so that they do not add to the peak.
void release_cached_blocks() noexcept;
/// Advises the 2 MiB-aligned interior of [p, p + bytes) as transparent huge pages, for memory that
/// is not from alloc_floats but is about to be touched for the first time (a std::vector the
/// runner returns: reserve, advise, then fill), so that its first touch takes one fault per 2 MiB
/// instead of one per 4 KiB. Advice only; a no-op for blocks under 2 MiB.
void advise_huge_pages(const void* p, size_t bytes) noexcept;

/// A float buffer whose contents start uninitialised (no zero-fill pass over large activations).
class FloatBuffer {
 public:
  FloatBuffer() = default;
  explicit FloatBuffer(size_t n) : p_(alloc_floats(n)), n_(n), cap_(n) {}
  /// Grows (contents lost) when `n` exceeds the capacity; never shrinks.
  void reserve_uninit(size_t n) {
    if (n > cap_) {
      p_.reset(alloc_floats(n));
      cap_ = n;
    }
    n_ = n;
  }
  float& operator[](size_t i) noexcept { return p_.get()[i]; }
  float operator[](size_t i) const noexcept { return p_.get()[i]; }
  float* data() noexcept { return p_.get(); }
  const float* data() const noexcept { return p_.get(); }
  size_t size() const noexcept { return n_; }
  std::vector<float> to_vector() const { return std::vector<float>(p_.get(), p_.get() + n_); }

 private:
  struct Free {
    void operator()(float* p) const noexcept { free_floats(p); }
  };
  std::unique_ptr<float, Free> p_;
  size_t n_ = 0, cap_ = 0;
};

}  // namespace lipbench::runner
