#pragma once
/// \file baselines.hpp
/// Non-neural reference methods (docs/BASELINES.md): fit on a dataset split, predict any split.
/// Predictions are 30 fps T×V×3 vertex arrays in meters (template + offsets), the layout `eval`
/// reads once written as `<id>.npy` (T, V·3) float32.
///
///   FitOptions fo; fo.name = "ridge";
///   Model m = fit(dataset, fo);                 // dataset loaded with load_audio = true
///   save_model("ridge.safetensors", m);
///   Model back = load_model("ridge.safetensors");   // validates the tensor table
///   predict(back, dataset, io::split_ids(dataset, "test"), {},
///           [](const std::string& id, const std::vector<float>& v, int64_t T) { ... });
///
/// | name        | prediction |
/// |-------------|------------|
/// | `static`    | the subject's template in every frame (the floor) |
/// | `mean`      | template + the mean training offset |
/// | `ridge`     | template + PCA⁻¹(ridge(standardised stacked log-mel)) |
/// | `retrieval` | template + the DTW-nearest training sequence's offsets, warped onto the audio |
///
/// \note Frame counts: a prediction has round(audio duration · 30) frames; `static` and `mean`
///       fall back to ceil(T_gt / 2) (the length of G[::2]) when a sequence has no audio. Training
///       targets are G[::2] − template (60 → 30 fps as the metrics align them).
/// \note Data whose frame rate is not a whole multiple of 30 (BIWI, 25 fps) is modelled at its
///       own rate: targets G − template, predictions at 25 fps with round(duration · 25) frames,
///       metadata "fps" = "25" (eval reads BIWI's predictions at 25 fps).
/// \note Everything is single-threaded and seeded: identical inputs give bit-identical models and
///       predictions whatever the machine's thread count.
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "baselines/features.hpp"
#include "core/dataset_model.hpp"

namespace lipbench::baselines {

/// Names accepted by fit(): static, mean, ridge, retrieval.
const std::vector<std::string>& baseline_names();
bool is_baseline_name(const std::string& name);

/// Motion frame rate of every prediction and training target.
inline constexpr double kMotionFps = 30.0;

struct FitOptions {
  std::string name;                ///< one of baseline_names()
  std::string split = "train";     ///< fitted on this split
  std::string val_split = "val";   ///< ridge: λ chosen on it
  uint64_t seed = 1;               ///< randomized PCA
  FeatureConfig features;          ///< ridge, retrieval
  int context = 5;                 ///< ridge: ± frames (at 30 fps) stacked
  double explained = 0.99;         ///< ridge: PCA variance fraction kept
  int max_components = 64;         ///< ridge: upper bound on K
  std::vector<double> lambdas = {0.1, 1, 10, 100, 1e3, 1e4, 1e5};  ///< ridge: λ grid
  bool progress = true;            ///< progress bars on stderr (when a terminal)
  std::string data_path;           ///< recorded in the model metadata
};

/// A fitted baseline: F32 tensors plus string metadata (the safetensors file's content).
struct Tensor {
  std::vector<int64_t> shape;
  std::vector<float> data;  ///< row-major
};
struct Model {
  std::string name;
  int64_t vertices = 0;                          ///< V of the training data
  std::map<std::string, std::string> metadata;   ///< safetensors __metadata__ (values are JSON text or plain strings)
  std::map<std::string, Tensor> tensors;
  std::string path;                              ///< file it was loaded from (errors), empty if fitted
};

/// Fits `opt.name` on `d`'s `opt.split`. Sequences need audio for ridge/retrieval.
/// \throw InputError for an unknown name, a missing or empty split, missing templates or audio
Model fit(const Dataset& d, const FitOptions& opt);

struct PredictOptions {
  bool progress = true;
};
using PredictionSink = std::function<void(const std::string& id, const std::vector<float>& vertices, int64_t frames)>;
/// Predicts each id of `ids` (T×V×3 floats, meters, 30 fps) and hands it to `sink` in id order.
/// \throw InputError(model.path, ...) when the model's V differs from the data's; InputError for a
///        missing template or audio
void predict(const Model& m, const Dataset& d, const std::vector<std::string>& ids, const PredictOptions& opt,
             const PredictionSink& sink);

/// Writes the model as safetensors (docs/BASELINES.md), atomically. \throw IOError
void save_model(const std::string& path, const Model& m);
/// Reads and validates a model file: the metadata must say format "lipbench-baseline" and a known
/// name, and the tensor table must be exactly the one the metadata implies (names and shapes).
/// \throw InputError(path, "not a lipbench baseline model ...") / FormatError(path, ...)
Model load_model(const std::string& path);

/// V of a dataset (from its first sequence, else its first template); 0 when empty.
int64_t dataset_vertices(const Dataset& d);

}  // namespace lipbench::baselines
