#pragma once
/// \file prediction_checks.hpp
/// Loading one prediction the way every scoring command does (eval, leaderboard, ablate, plot,
/// report's plots): the file's own frame rate when it has one (.h5 stores), the user's unit and
/// offset conventions (--pred-units, --pred-offsets), then sanity checks against the sequence's
/// ground truth and template before any number is computed. A prediction that cannot be what the
/// user meant — millimetres, offsets from the template, 60 fps scored as 30 — is refused with a
/// hint instead of being scored (docs/CLI.md "Sanity checks" gives the thresholds).
///
///   PredictionConventions c = prediction_conventions(flags);     // checks the units
///   CheckedPrediction p = load_checked_prediction(ps, file, seq, d.fps, &tmpl, c, V);
///   metrics::AlignedPair a = metrics::align_frames(p.vertices, p.fps, seq.vertices, d.fps);
#include <cstdint>
#include <mutex>
#include <set>
#include <nlohmann/json.hpp>
#include <string>

#include "core/dataset_model.hpp"
#include "core/vertex_array.hpp"
#include "io/predictions.hpp"
#include "pipeline/param_predictions.hpp"

namespace lipbench::pipeline {

/// The thresholds of the sanity checks (documented in docs/CLI.md).
/// The scale of a frame is the RMS distance of its vertices from their centroid.
inline constexpr double kScaleTolerance = 3.0;      ///< pred/gt scale outside [1/3, 3] is refused
inline constexpr double kMillimetreLow = 300.0;     ///< scale ratio in [300, 3000]: millimetres
inline constexpr double kMillimetreHigh = 3000.0;
inline constexpr double kCentimetreLow = 30.0;      ///< scale ratio in [30, 300): centimetres
/// Offsets: adding the template brings the prediction at least this much closer to the ground
/// truth (RMS over the first frame), and the prediction's scale is below half the ground truth's.
inline constexpr double kOffsetsGain = 2.0;
/// Frame rate: the prediction has the ground truth's frame count (within max(2, 5 %)) rather
/// than the count expected at --pred-fps.
inline constexpr double kFrameCountTolerance = 0.05;
/// Duration: when no common frame rate explains the frame count, a prediction whose duration
/// (frames / --pred-fps) and the ground truth's (frames / data fps) differ by this factor or more
/// cannot be the same utterance (a wrong --data-fps, another sentence, a cut-short file).
inline constexpr double kDurationRatio = 1.5;

/// How the predictions are stored, from --pred-units / --pred-offsets / --pred-fps.
struct PredictionConventions {
  std::string units = "m";  ///< "m", "cm" or "mm"
  double to_metres = 1.0;   ///< factor applied to the file's values
  bool offsets = false;     ///< the file holds offsets from the subject's template
  double fps = 30;          ///< --pred-fps
  bool fps_given = false;   ///< --pred-fps was given (a store's own fps must then agree)
  bool checks = true;       ///< false with --no-sanity-checks
  /// "linear" (--pred-resample linear): rates not in an integer ratio are interpolated to the ground
  /// truth's (preprocess::resample_fps); "" refuses them, naming the file.
  std::string resample;
  /// --pred-params: the files are FLAME parameters, turned into vertices on loading; null for
  /// vertex predictions (pipeline/param_predictions.hpp)
  std::shared_ptr<const ParamPredictions> params;
};

/// The prediction options of a request, as given (EvalRequest's pred_* fields; `lipbench eval`'s
/// --pred-units, --pred-offsets, --pred-fps, --no-sanity-checks, --pred-resample).
struct PredictionFlags {
  std::string units = "m";       ///< "m", "cm" or "mm" ("" = "m")
  bool offsets = false;          ///< the files hold offsets from the subject's template
  double fps = 30;               ///< the predictions' frame rate
  bool fps_given = false;        ///< `fps` was given (a store's own fps must then agree)
  bool sanity_checks = true;     ///< false: score what cannot be what the user meant
  std::string resample;          ///< "" or "linear"
  std::string params;            ///< --pred-params LAYOUT ("" = vertex files)
  std::string flame_model;       ///< --flame-model PATH (needed with a FLAME `params` layout)
  std::string basis;             ///< --basis PATH (needed with a blendshapes layout)
  std::string basis_channels;    ///< --basis-channels ORDER (the rows of an .npz basis; "" = emotalk)
};

/// \throw OptionError("pred_units", ...) for anything but m, cm, mm; ("pred_resample", ...) for
///        anything but "" and "linear"; ("pred_params", ...) for a layout param_predictions refuses,
///        or a layout with units other than m or with offsets (FLAME gives metres, not offsets);
///        errors of the FLAME model file as io::read_flame_model
PredictionConventions prediction_conventions(const PredictionFlags& flags);

struct CheckedPrediction {
  VertexArray vertices;     ///< T×V×3, meters (owned when converted, else as loaded)
  double fps = 30;          ///< its frame rate: the store's attribute, else --pred-fps; the ground
                            ///< truth's after resampling
  double resampled_from = 0;  ///< > 0: the file's rate before --pred-resample interpolated it to `fps`
  /// The .npy file's dtype, read with its header at load (kind 0: not a .npy file, e.g. a store).
  io::DType dtype{'|', 0, 0};
};

/// Whether a prediction at `pred_fps` against ground truth at `gt_fps` needs --pred-resample:
/// neither rate is an integer multiple of the other (30 and 25: yes; 30 and 60, 50 and 25: no).
bool needs_resampling(double pred_fps, double gt_fps) noexcept;

/// The rates --pred-resample interpolated predictions from, collected by the loaders of one run
/// (which may run on several threads).
class ResampleLog {
 public:
  void add(double from_fps);
  std::set<double> rates() const;

 private:
  mutable std::mutex mutex_;
  std::set<double> from_;
};

/// The result JSON's `pred.resample`: {"method": "linear", "from_fps", "to_fps", "sample_times",
/// "length"} when `log` holds a rate (from_fps is "per_sequence" when it holds
/// several), else null.
nlohmann::json resample_record(const ResampleLog& log, double gt_fps);

/// Loads `f` and converts it to metres (and adds the template for offsets), then checks scale,
/// offsets and frame rate against `gt` at `gt_fps` and `tmpl` (may be null). When its rate and
/// `gt_fps` are not in an integer ratio, it is interpolated to `gt_fps` with `c.resample` "linear"
/// (preprocess::resample_fps: frame i at time i / fps, L = floor((T − 1) · gt_fps / fps) + 1
/// frames, nothing extrapolated), and refused otherwise.
/// \throw InputError naming the file with the hint (--pred-units mm, --pred-offsets,
///        --pred-fps 60, --pred-resample linear, ...); FormatError from the reader
CheckedPrediction load_checked_prediction(const io::PredictionSet& ps, const io::PredictionFile& f, const Sequence& gt,
                                          double gt_fps, const Template* tmpl, const PredictionConventions& c,
                                          int64_t vertices, bool scan_finite = true);

/// `v` in metres and absolute: each value × `c.to_metres`, plus the template's position when
/// `c.offsets` (in double, rounded to float32). `v` itself when neither applies (no copy).
/// @param v  T×V×3 in the prediction's unit; @param tmpl  the subject's template (needed with offsets)
/// \pre `tmpl` holds V vertices when `c.offsets` (the callers check it and name their argument)
VertexArray converted_to_metres(const VertexArray& v, const PredictionConventions& c, const Template* tmpl);

/// The sanity checks alone, on an already converted prediction (tests, other callers).
/// @param pred  T_p×V×3 meters at `pred_fps`; @param gt  T_g×V×3 meters at `gt_fps`
/// \throw InputError(file, hint) when the prediction cannot be what the user meant
void check_prediction(const VertexArray& pred, double pred_fps, const VertexArray& gt, double gt_fps,
                      const Template* tmpl, const PredictionConventions& c, const std::string& file);

}  // namespace lipbench::pipeline
