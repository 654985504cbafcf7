#pragma once
/// \file huge_pages.hpp
/// Large buffers on transparent huge pages (2 MB), where the kernel offers them ("madvise" mode,
/// /sys/kernel/mm/transparent_hugepage/enabled): a 50 MB buffer then costs 25 page faults to
/// fill instead of 12 800. Only advice: the values and every result are the same without it.
///
///   std::vector<float> v = huge_vector<float>(n);   // n zeros, the memory advised before it is touched
#include <cstddef>
#include <vector>

namespace lipbench {

/// Buffers at least this large are advised (smaller ones gain nothing).
inline constexpr size_t kHugePageMin = size_t(4) << 20;

/// madvise(MADV_HUGEPAGE) over the 2 MB-aligned part of [p, p + bytes), before it is first
/// written; nothing for fewer than kHugePageMin bytes or where the call fails.
void advise_huge_pages(const void* p, size_t bytes) noexcept;

/// A vector of n value-initialised elements whose memory was advised before the initialisation.
template <class T>
std::vector<T> huge_vector(size_t n) {
  std::vector<T> v;
  v.reserve(n);
  advise_huge_pages(v.data(), n * sizeof(T));
  v.resize(n);
  return v;
}

}  // namespace lipbench
