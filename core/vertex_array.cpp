#include "core/vertex_array.hpp"

#include <algorithm>
#include <cassert>
#include <stdexcept>

namespace lipbench {

VertexArray VertexArray::every(int64_t step) const {
  if (step < 1) throw std::invalid_argument("VertexArray::every: step must be >= 1");
  VertexArray v = *this;
  v.frames = frames == 0 ? 0 : (frames + step - 1) / step;
  v.frame_stride = frame_stride * step;
  return v;
}

VertexArray VertexArray::first(int64_t n) const {
  VertexArray v = *this;
  v.frames = std::clamp<int64_t>(n, 0, frames);
  return v;
}

std::vector<float> VertexArray::to_vector() const {
  std::vector<float> out(static_cast<size_t>(frames * vertices * 3));
  for (int64_t t = 0; t < frames; ++t)
    std::copy_n(frame(t), vertices * 3, out.data() + t * vertices * 3);
  return out;
}

void VertexArray::release_pages() const noexcept {
  if (!pages || frames == 0) return;
  size_t n = static_cast<size_t>(((frames - 1) * frame_stride + vertices * 3)) * sizeof(float);
  pages->release_range(data, n);
}

void VertexArray::prefetch_pages() const noexcept {
  if (!pages || frames == 0) return;
  size_t n = static_cast<size_t>(((frames - 1) * frame_stride + vertices * 3)) * sizeof(float);
  pages->populate_range(data, n);
}

void VertexArray::copy_frames_to(float* out) const {
  const size_t frame_bytes = static_cast<size_t>(vertices) * 3 * sizeof(float);
  if (pages && frame_stride == vertices * 3) {  // contiguous: one read
    if (pages->read_range(data, frame_bytes * static_cast<size_t>(frames), out)) return;
  }
  for (int64_t t = 0; t < frames; ++t) {
    float* dst = out + t * vertices * 3;
    if (!pages || !pages->read_range(frame(t), frame_bytes, dst)) std::copy_n(frame(t), vertices * 3, dst);
  }
}

VertexArray VertexArray::from_vector(std::vector<float> buf, int64_t T, int64_t V) {
  if (static_cast<int64_t>(buf.size()) != T * V * 3)
    throw std::invalid_argument("VertexArray::from_vector: buffer size != T*V*3");
  auto holder = std::make_shared<std::vector<float>>(std::move(buf));
  VertexArray v;
  v.data = holder->data();
  v.owner = holder;
  v.frames = T;
  v.vertices = V;
  v.frame_stride = V * 3;
  return v;
}

}  // namespace lipbench
