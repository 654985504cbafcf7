#pragma once
/// \file finite.hpp
/// NaN/Inf detection on vertex data, branch-free so it vectorises (it runs over every frame that
/// is read: eval checks each ground-truth frame it scores and every predicted frame).
#include <bit>
#include <cstddef>
#include <cstdint>

#include "core/vertex_array.hpp"

namespace lipbench {

/// True when any of the n floats is NaN or ±Inf (all exponent bits set).
inline bool any_nonfinite(const float* p, size_t n) noexcept {
  int32_t bad = 0;
  for (size_t i = 0; i < n; ++i) {
    int32_t b = std::bit_cast<int32_t>(p[i]) & 0x7fffffff;
    bad |= b > 0x7f7fffff ? 1 : 0;
  }
  return bad != 0;
}

/// Index of the first frame of `v` holding a NaN/Inf, or -1.
inline int64_t first_nonfinite_frame(const VertexArray& v) noexcept {
  const size_t n = static_cast<size_t>(v.vertices) * 3;
  for (int64_t t = 0; t < v.frames; ++t)
    if (any_nonfinite(v.frame(t), n)) return t;
  return -1;
}

}  // namespace lipbench
