#pragma once
/// \file weight_binder.hpp
/// The weight binding every model family shares (docs/RUNNER.md "Binding the weights"): a tensor
/// of a weights file is looked up by its state_dict name and bound as float32 - in place in the
/// file's memory map when it is stored as aligned float32, else converted once and kept by the
/// binder - and every tensor bound is checked for NaN/Inf in one parallel pass. The whisper-style
/// check of a file against its family's tensor table is here too.
///
///   WeightBinder b;
///   validate_weights(t, expected, ignored, [](auto& n, auto& s) { return " " + shape_text(s); });
///   const float* w = b.get(t, "audio_feature_map.weight");   // T × ... row-major, float32
///   ...                                                       // every weight of the family
///   b.check_finite();   // FormatError(file, "tensor 'x' holds NaN or Inf"): the first one bound
///
/// The binder must outlive the pointers it returns (a family keeps it as a member).
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "runner/model.hpp"  // TensorTable

namespace lipbench::runner {

/// "[2, 3]": a shape as the error messages print it.
std::string shape_text(const std::vector<int64_t>& shape);

class WeightBinder {
 public:
  /// The float32 data of tensor `name` of `t` (numel floats, row-major), remembered for
  /// check_finite. \throw FormatError(t.path, "tensor 'x' is missing")
  const float* get(const TensorTable& t, const std::string& name);
  /// A copy of the data of `name` (bound as by get, so it is checked by check_finite too).
  std::vector<float> copy(const TensorTable& t, const std::string& name);
  /// Checks every tensor bound since the last call for NaN/Inf (runner/kernels.hpp
  /// first_nonfinite_span: one parallel pass). \throw FormatError(the tensor's file,
  /// "tensor 'x' holds NaN or Inf") naming the first such tensor in binding order
  void check_finite();

 private:
  std::vector<std::vector<float>> owned_;  // converted weights (the pointers handed out stay valid)
  std::vector<std::pair<const float*, size_t>> spans_;
  std::vector<std::pair<std::string, std::string>> names_;  // (file, tensor) of each span
};

/// The suffix of "unknown tensor 'x'" for a tensor the table does not list: the family says
/// what it is checking (" [3] for a FaceFormer vocaset checkpoint").
using UnknownTensorText = std::function<std::string(const std::string& name, const std::vector<int64_t>& shape)>;

/// Checks the tensors of `t` against `expected` (name → shape), whisper-style: the first problem
/// in name order, as "unknown tensor 'x'" + unknown(x, shape), "tensor 'x' is missing (expected
/// shape [..])" or "tensor 'x' has wrong shape: got [..], expected [..]". A tensor for which
/// `ignored` is true (when given) is neither unknown nor checked unless `expected` lists it.
/// \throw FormatError(t.path, ...)
void validate_weights(const TensorTable& t, const std::map<std::string, std::vector<int64_t>>& expected,
                      const std::function<bool(const std::string&)>& ignored, const UnknownTensorText& unknown);

}  // namespace lipbench::runner
