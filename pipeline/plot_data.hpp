#pragma once
/// \file plot_data.hpp
/// The data behind the plots (`lipbench plot`, `lipbench ablate`'s figures): lip distance curves,
/// per-vertex error maps and the frames of a side-by-side video, computed with the metrics library
/// from the same inputs and options as the evaluation (pipeline/evaluate.hpp). Nothing is drawn
/// here (reports/plot.hpp, heatmap.hpp and video.hpp draw).
///
///   pipeline::EvalRequest r;  r.data = "data/synth";
///   Dataset d = pipeline::load_for_plot(r);
///   reports::LipDistanceCurves c = pipeline::lip_distance_curves(r, d, {"pred/a", "pred/b"}, {}, "S_sentence01", false);
///   std::string csv = pipeline::curves_csv(c);
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"
#include "pipeline/evaluate.hpp"
#include "reports/heatmap.hpp"
#include "reports/plot.hpp"
#include "reports/video.hpp"

namespace lipbench::pipeline {

/// The ground truth for a plot: `r.data` with `r.data_fps` and `r.subject`, audio when asked.
/// Fills in what the layout implies where the flags leave it open (apply_layout_defaults: BIWI's
/// 25 fps predictions and upper face), as eval does, so every plot reads its data the same way.
Dataset load_for_plot(EvalRequest& r, bool audio = false);

/// The condition the plots read from prediction folder `pred`: r.plot_conditions' entry for it,
/// else r.condition.
const std::string& plot_condition(const EvalRequest& r, const std::string& pred);

/// Lip distance curves of `sequence` for every prediction in `preds` — a folder, a store, or one
/// .npy file (is_prediction_file: the prediction of `sequence` itself, e.g. what `lipbench run
/// --out p.npy` writes) — (aligned with
/// metrics::align_frames, distances from metrics::lip_distance_mm with the lip source of
/// resolve_lip_source). The ground truth curve is the longest aligned one; `dtw` adds the DTW
/// path between the ground truth and the first prediction (metrics::dtw_path).
/// @param names  legend names, one per prediction (empty = the folders' names)
/// \throw InputError naming the flag or file (unknown sequence, no prediction for it, ...)
reports::LipDistanceCurves lip_distance_curves(const EvalRequest& r, const Dataset& d, const std::vector<std::string>& preds,
                                               const std::vector<std::string>& names, const std::string& sequence,
                                               bool dtw);

/// Lip distance curves of single .npy predictions drawn without ground truth (`plot lip-distance
/// --pred p.npy` with neither --gt nor --data): each file's every frame at --pred-fps, in metres
/// after --pred-units, the lip source resolved as eval does (--lip-pair, --regions, --landmarks
/// with --mesh, FLAME's default for V = 5023). `c.gt` stays empty; `title` names the chart.
/// \throw InputError for a folder or store (they need --data and --sequence), --pred-offsets
///        (needs a template), no lip pair; FormatError from the reader
reports::LipDistanceCurves prediction_lip_curves(const EvalRequest& r, const std::vector<std::string>& preds,
                                                 const std::vector<std::string>& names, const std::string& title);

/// True when `pred` is one .npy file (not a folder or a store).
bool is_prediction_file(const std::string& pred);

/// A ground truth of one sequence from one .npy file (`plot lip-distance --gt g.npy`): the
/// sequence `id`, at `fps`, with no subject, template or regions.
/// \throw InputError when the file is missing or `fps` is not positive; FormatError from the reader
Dataset ground_truth_file(const std::string& npy, const std::string& id, double fps);

/// time_s,ground_truth,<method>... in mm with full double precision (no ground_truth column when
/// `c.gt` is empty); a curve shorter than the longest leaves its cells empty.
std::string curves_csv(const reports::LipDistanceCurves& c);

/// Per-vertex mean L2 error (mm) of `pred` against the ground truth over all frames of the
/// subject's predicted sequences (or of `sequence` only, and of those in `only` when not null),
/// on the subject's template mesh.
/// \throw InputError when the subject has no template, there are no faces, or no predictions
reports::Heatmap error_heatmap(const EvalRequest& r, const Dataset& d, const std::string& pred, const std::string& subject,
                               const std::string& sequence, const std::set<std::string>* only = nullptr);

/// What video_frames computed besides the frames: the title's metric values, each from the metrics
/// library as eval computes it (lip_max: metrics::vertex_errors over the lip region eval reads;
/// lip_sync: metrics::lip_sync_curves_mm of the lip distance curves), and why one is missing.
struct VideoExtras {
  std::optional<double> lip_max_mm, lip_sync_mm;
  std::vector<std::string> missing;  ///< e.g. "no lip_max (no region 'lips' ...)"
};

/// Ground truth and prediction of `sequence`, aligned, as the frames of a side-by-side video
/// (faces from the data or r.mesh), with the per-vertex error of every frame (mm, the heat-map
/// panel; colour scale up to the largest), both lip distance curves (the strip; none when the
/// mesh has no known lip pair) and the title "sequence  method  lip_max … mm  lip_sync … mm".
/// No audio, size or video frame rate set.
/// 	hrow InputError / FormatError naming the flag or file
reports::SideBySideVideo video_frames(const EvalRequest& r, const Dataset& d, const std::string& pred,
                                      const std::string& sequence, const std::string& label,
                                      VideoExtras* extras = nullptr);

/// The sequence `id` of `d`. \throw OptionError("sequence", ...) listing a few ids that exist
const Sequence& find_sequence(const Dataset& d, const std::string& id);

}  // namespace lipbench::pipeline
