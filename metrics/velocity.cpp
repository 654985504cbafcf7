#include "metrics/velocity.hpp"

#include <cmath>
#include <string>

#include "core/error.hpp"
#include "metrics/frame_kernels.hpp"
#include "metrics/input_checks.hpp"

namespace lipbench::metrics {

VelocityErrorAccumulator::VelocityErrorAccumulator(int64_t vertices)
    : vertices_(vertices), prev_(static_cast<size_t>(3 * vertices), 0.0), vsq_(static_cast<size_t>(vertices), 0.0) {}

void VelocityErrorAccumulator::add_frame(const float* p, const float* g) noexcept {
  velocity_squared(p, g, vertices_, prev_.data(), vsq_.data());  // frame 0 only fills prev_
  if (frames_ > 0) sum_ += sum_sqrt(vsq_.data(), vertices_);
  ++frames_;
}

double VelocityErrorAccumulator::result_mm() const {
  if (frames_ < 2)
    throw InputError(InputName("sequence"), "velocity_error needs at least 2 frames, got " + std::to_string(frames_));
  return sum_ * 1000.0 / (static_cast<double>(frames_ - 1) * static_cast<double>(vertices_));
}

double velocity_error_mm(const VertexArray& pred, const VertexArray& gt) {
  check_same_shape(pred, gt);
  VelocityErrorAccumulator acc(pred.vertices);
  for (int64_t t = 0; t < pred.frames; ++t) acc.add_frame(pred.frame(t), gt.frame(t));
  return acc.result_mm();
}

}  // namespace lipbench::metrics
