#pragma once
/// \file report_viewer.hpp
/// The interactive viewer of `lipbench report --data` (docs/REPORTS.md, "Viewer"): which sequences
/// it shows, their aligned ground truth and predictions (video_frames, plot_data.hpp), the
/// lip-distance curves (lip_distance_curves, the report's own curves), the audio, packed and fitted
/// into the size limit (reports/viewer.hpp).
///
///   pipeline::ViewerOptions o;               // default: worst and best sequence of the first method
///   pipeline::ViewerBlock b = pipeline::build_viewer(e, d, preds, names, first_result, "", o);
///   opt.viewer_html = b.html;                // reports::ReportOptions
#include <cstddef>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"
#include "pipeline/eval_request.hpp"

namespace lipbench::pipeline {

struct ViewerOptions {
  bool on = true;         ///< false: no viewer (`report --no-viewer`)
  std::string sequences;  ///< comma-separated ids; "" = the worst and the best of the first result (viewer_ranking)
  double limit_mb = 3;    ///< the viewer's data in the page at most this many MB (10^6 bytes)
  std::string three_dir = "/usr/share/javascript/three";  ///< Debian's libjs-three
};

struct ViewerBlock {
  std::string html;                 ///< report.html's Viewer section ("" when the viewer is off)
  std::vector<std::string> notes;   ///< for stderr: what was left out and why, the data size
  std::vector<std::string> shown;   ///< the sequences in the page
  size_t bytes = 0;                 ///< the viewer's data in the page (base64 text and descriptions; not three.js)
};

/// The metric the default choice ranks by: "lip_max" (the lip vertex error) when the result's
/// sequences have it, else the first lower-is-better metric they have; "" when none.
std::string viewer_ranking(const nlohmann::json& result);

/// The default sequences: the first result's worst and best sequence by viewer_ranking (one when
/// they are the same), among those the dataset holds.
/// With `only`, among those in it too (the sequences every result scored).
std::vector<std::string> default_viewer_sequences(const nlohmann::json& first_result, const Dataset& d,
                                                  const std::set<std::string>* only = nullptr);

/// The viewer of `d`'s sequences for the predictions `preds` (legend `names`).
/// @param no_curve  why the mesh has no lip-distance curve ("" when it has one)
/// @param only      for the default choice: the sequences every result scored (nullptr = any)
/// \throw OptionError("viewer"/"viewer_limit") for an unknown sequence or a bad limit; InputError /
///        FormatError naming the file as video_frames and lip_distance_curves do
ViewerBlock build_viewer(const EvalRequest& e, const Dataset& d, const std::vector<std::string>& preds,
                         const std::vector<std::string>& names, const nlohmann::json& first_result,
                         const std::string& no_curve, const ViewerOptions& o, const std::set<std::string>* only = nullptr);

}  // namespace lipbench::pipeline
