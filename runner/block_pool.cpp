#include "runner/block_pool.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <mutex>
#include <new>
#include <unordered_map>

namespace lipbench::runner {

namespace {
constexpr size_t kHugeBlock = size_t(2) << 20, kMinPooled = size_t(256) << 10;

// Large blocks freed by the runner, kept for reuse (see alloc_floats). A block is reused for a
// request of its size rounded to 2 MiB up to an eighth (at least 2 MiB) more; a request that no
// cached block fits releases them all before a fresh block is allocated, so cached blocks never
// add to the peak; at most kMaxCached bytes are kept.
class BlockPool {
 public:
  /// A kept block for `rounded` bytes, or nullptr after releasing every kept block (none fits:
  /// the caller allocates a fresh one, and blocks of sizes no longer asked for, an earlier
  /// stage's, must not stay resident next to it and raise the peak).
  void* take(size_t rounded) {
    std::lock_guard<std::mutex> lock(m_);
    auto it = free_.lower_bound(rounded);
    if (it == free_.end() || it->first > rounded + std::max(kHugeBlock, rounded / 8)) {
      release_locked();
      return nullptr;
    }
    void* p = it->second;
    live_[p] = it->first;
    cached_ -= it->first;
    free_.erase(it);
    return p;
  }
  void drop_cached() noexcept {
    std::lock_guard<std::mutex> lock(m_);
    release_locked();
  }
  size_t cached() noexcept {
    std::lock_guard<std::mutex> lock(m_);
    return cached_;
  }
  void added(void* p, size_t rounded) {
    std::lock_guard<std::mutex> lock(m_);
    live_[p] = rounded;
  }
  /// False if `p` is not a pooled block (then it came from malloc).
  bool give_back(void* p) noexcept {
    std::lock_guard<std::mutex> lock(m_);
    auto it = live_.find(p);
    if (it == live_.end()) return false;
    const size_t size = it->second;
    live_.erase(it);
    try {
      if (cached_ + size <= kMaxCached) {
        free_.emplace(size, p);
        cached_ += size;
        return true;
      }
    } catch (...) {  // no memory for the list entry: release the block instead
    }
    std::free(p);
    return true;
  }

 private:
  void release_locked() noexcept {
    for (auto& [size, p] : free_) std::free(p);
    free_.clear();
    cached_ = 0;
  }
  static constexpr size_t kMaxCached = size_t(256) << 20;
  std::mutex m_;
  std::unordered_map<void*, size_t> live_;
  std::multimap<size_t, void*> free_;
  size_t cached_ = 0;
};

BlockPool& block_pool() {
  static BlockPool* pool = new BlockPool();  // never destroyed: buffers may outlive static destructors
  return *pool;
}
}  // namespace

float* alloc_floats(size_t n) {
  const size_t bytes = std::max<size_t>(n, 1) * sizeof(float);
  void* p = nullptr;
  if (bytes >= kMinPooled) {
    const size_t rounded = (bytes + kHugeBlock - 1) / kHugeBlock * kHugeBlock;
    p = block_pool().take(rounded);
    if (p) return static_cast<float*>(p);
    p = std::aligned_alloc(kHugeBlock, rounded);
    if (!p) throw std::bad_alloc();
    ::madvise(p, rounded, MADV_HUGEPAGE);  // advice only: failure leaves 4 KiB pages
    try {
      block_pool().added(p, rounded);
    } catch (...) {
      std::free(p);
      throw;
    }
    return static_cast<float*>(p);
  }
  p = std::malloc(bytes);
  if (!p) throw std::bad_alloc();
  return static_cast<float*>(p);
}

size_t cached_block_bytes() noexcept { return block_pool().cached(); }

void release_cached_blocks() noexcept { block_pool().drop_cached(); }

void advise_huge_pages(const void* p, size_t bytes) noexcept {
  const uintptr_t a = reinterpret_cast<uintptr_t>(p);
  const uintptr_t lo = (a + kHugeBlock - 1) / kHugeBlock * kHugeBlock, hi = (a + bytes) / kHugeBlock * kHugeBlock;
  if (p != nullptr && hi > lo) ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);
}

void free_floats(float* p) noexcept {
  if (p != nullptr && !block_pool().give_back(p)) std::free(p);
}

}  // namespace lipbench::runner
