#include "metrics/lip_sync.hpp"

#include "core/error.hpp"
#include "metrics/dtw.hpp"
#include "metrics/input_checks.hpp"

namespace lipbench::metrics {

double lip_sync_curves_mm(const std::vector<double>& d_gt, const std::vector<double>& d_pred) {
  if (d_gt.empty() || d_pred.empty()) throw InputError(InputName("lip distance curves"), "lip_sync needs non-empty curves");
  return dtw_cost(d_gt.data(), d_gt.size(), d_pred.data(), d_pred.size()) / static_cast<double>(d_gt.size());
}

double lip_sync_mm(const VertexArray& pred, const VertexArray& gt, LipPair pair) {
  check_same_shape(pred, gt);
  return lip_sync_curves_mm(lip_distance_mm(gt, pair), lip_distance_mm(pred, pair));
}

double lip_sync_mm(const VertexArray& pred, const VertexArray& gt, const Landmark& upper, const Landmark& lower) {
  check_same_shape(pred, gt);
  return lip_sync_curves_mm(lip_distance_mm(gt, upper, lower), lip_distance_mm(pred, upper, lower));
}

}  // namespace lipbench::metrics
