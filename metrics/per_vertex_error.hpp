#pragma once
/// \file per_vertex_error.hpp
/// Per-vertex mean error for heat maps.
///
///   std::vector<double> e = metrics::mean_vertex_error_mm(a.pred, a.gt);   // V values, mm
#include <vector>

#include "core/vertex_array.hpp"

namespace lipbench::metrics {

/// @param pred, gt  T×V×3 aligned vertices, meters, same frame rate
/// @return V values: mean over t of ‖P_tv − G_tv‖ · 1000, millimeters
/// \note Their mean over v is `l2_face` (up to rounding).
/// \throw InputError on shape mismatch or zero frames
std::vector<double> mean_vertex_error_mm(const VertexArray& pred, const VertexArray& gt);

}  // namespace lipbench::metrics
