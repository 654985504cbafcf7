#pragma once
/// \file input_checks.hpp
/// Validation shared by the metrics: region index lists and prediction/ground-truth shapes.
/// Public so that callers can check early; every metric entry point calls these itself.
#include <cstdint>
#include <vector>

#include "core/vertex_array.hpp"

namespace lipbench::metrics {

/// Checks that `indices` is non-empty, strictly increasing (sorted, unique) and inside [0, V).
/// @param what  the region's role in messages, e.g. "lip region"
/// \throw InputError naming the region and the first bad index
void check_region(const std::vector<int32_t>& indices, int64_t vertices, const char* what);

/// Checks that two vertex arrays have the same frame and vertex counts and at least one frame.
/// \throw InputError "prediction has T_p frames x V_p vertices but ground truth has ... (align the frames first ...)"
void check_same_shape(const VertexArray& pred, const VertexArray& gt);

/// Checks that a template (V×3 doubles, meters) was given. \throw InputError if `positions` is null
void check_template(const double* positions, const char* what);

}  // namespace lipbench::metrics
