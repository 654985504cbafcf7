// The weight binding every family shares (runner/weight_binder.hpp).
#include "runner/weight_binder.hpp"

#include <set>

#include "core/error.hpp"
#include "runner/kernels.hpp"

namespace lipbench::runner {

std::string shape_text(const std::vector<int64_t>& shape) {
  std::string r = "[";
  for (size_t i = 0; i < shape.size(); ++i) r += (i ? ", " : "") + std::to_string(shape[i]);
  return r + "]";
}

const float* WeightBinder::get(const TensorTable& t, const std::string& name) {
  auto it = t.tensors.find(name);
  if (it == t.tensors.end()) throw FormatError(t.path, "tensor '" + name + "' is missing");
  const io::TensorView& v = it->second;
  const float* p = v.f32();
  if (!p) {
    owned_.push_back(v.to_float());
    p = owned_.back().data();
  }
  spans_.emplace_back(p, static_cast<size_t>(v.numel()));
  names_.emplace_back(t.path, name);
  return p;
}

std::vector<float> WeightBinder::copy(const TensorTable& t, const std::string& name) {
  const float* p = get(t, name);
  return std::vector<float>(p, p + spans_.back().second);
}

void WeightBinder::check_finite() {
  const long long bad = first_nonfinite_span(spans_);
  if (bad >= 0) {
    const auto& [file, name] = names_[static_cast<size_t>(bad)];
    throw FormatError(file, "tensor '" + name + "' holds NaN or Inf");
  }
  spans_.clear();
  names_.clear();
}

void validate_weights(const TensorTable& t, const std::map<std::string, std::vector<int64_t>>& expected,
                      const std::function<bool(const std::string&)>& ignored, const UnknownTensorText& unknown) {
  std::set<std::string> names;
  for (const auto& [n, v] : t.tensors)
    if (!ignored || expected.count(n) || !ignored(n)) names.insert(n);
  for (const auto& [n, s] : expected) names.insert(n);
  for (const std::string& n : names) {
    auto have = t.tensors.find(n);
    auto want = expected.find(n);
    if (want == expected.end()) throw FormatError(t.path, "unknown tensor '" + n + "'" + unknown(n, have->second.shape));
    if (have == t.tensors.end())
      throw FormatError(t.path, "tensor '" + n + "' is missing (expected shape " + shape_text(want->second) + ")");
    if (have->second.shape != want->second)
      throw FormatError(t.path, "tensor '" + n + "' has wrong shape: got " + shape_text(have->second.shape) + ", expected " +
                                    shape_text(want->second));
  }
}

}  // namespace lipbench::runner
