#pragma once
/// \file adapt.hpp
/// Style adaptation of Imitator's motion decoder (docs/MODEL.md "Style adaptation", "Cost
/// of adaptation"): stage "style" optimises the style vector only, stage "basis" the style vector and
/// final_out_layer (weight and bias), each with a fresh Adam state, one step per reference
/// sequence per epoch. Gradients are derived by hand (docs/ADAPT.md).
///
///   std::vector<AdaptSequence> refs = ...;          // cached viseme features + aligned offsets
///   AdaptSettings s;                                // 300+300 epochs, lr 1e-4, λ 1/10/0
///   s.validate();
///   AdaptResult r = adapt(model.motion(), model.motion().style_for_condition(2), refs, {}, s);
///   // r.style (fd), r.final_weight (D × fd), r.final_bias (D), r.stages[k].losses (one per epoch)
///
/// \note Per-sequence loss, meters, means over all elements as PyTorch's MSELoss:
///   λ_mse·mean((ŷ−y)²) + λ_vel·mean((Δŷ−Δy)²) + λ_lip·mean over the lip vertices' coordinates
///   of (ŷ−y)², with Δ the frame difference (T−1 frames). Sequences need T ≥ 2.
/// \note Cost: stage "style" keeps W, b fixed, so WᵀW, Wᵀy_t, Wᵀb (and ‖b − y_t‖², ‖Δy_t‖²) are
///   precomputed in double once per sequence and a step costs O(T·fd²); stage "basis" pays the
///   product W·H once per step (sgemm) plus the two gradient products.
/// \note Determinism: results are bit-identical for every thread count (fixed work partition,
///   reductions in a fixed order).
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "runner/motion_decoder.hpp"

namespace lipbench::runner {

/// One reference sequence, frames already aligned (ground truth at the motion rate, both
/// truncated to the shorter).
struct AdaptSequence {
  std::string id;
  int frames = 0;                ///< T ≥ 2
  std::vector<float> features;   ///< T × feature_dim viseme features (before the style is added)
  std::vector<float> offsets;    ///< T × vertice_dim ground-truth offsets (vertices − template), meters
};

struct AdaptSettings {
  std::vector<std::string> stages{"style", "basis"};  ///< each "style" | "basis", no repeats
  std::vector<int> epochs{300, 300};                  ///< one per stage, ≥ 0
  double lr = 1e-4;
  double basis_lr = 0;  ///< learning rate of stage "basis" (style, W and b); 0 = `lr`
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  double lambda_mse = 1, lambda_vel = 10, lambda_lip = 0;
  std::string order = "given";  ///< "given" | "shuffle"
  uint64_t seed = 0;            ///< of the shuffle
  int threads = 1;              ///< OpenBLAS and the engine's own loops
  /// \throw InputError("--epochs", "2 stages (style,basis) but 3 epoch counts"), "--lr", "--stages"...
  void validate() const;
};

struct AdaptStage {
  std::string name;
  std::vector<double> losses;  ///< per epoch: mean over its steps of the loss before each step
};

struct AdaptResult {
  std::vector<float> style;         ///< feature_dim
  std::vector<float> final_weight;  ///< vertice_dim × feature_dim
  std::vector<float> final_bias;    ///< vertice_dim
  std::vector<AdaptStage> stages;
};

/// Called after every epoch (1-based `epoch` of `epochs`) with that epoch's mean loss; may throw
/// (e.g. check_interrupted()) to abort.
using AdaptCallback = std::function<void(const std::string& stage, int epoch, int epochs, double loss)>;

/// Runs the stages from `start` and `style0` (feature_dim). `lip_vertices`: vertex indices of the
/// lip region (needed when lambda_lip > 0, indices in [0, vertice_dim/3)).
/// \throw InputError for inconsistent inputs (sizes, T < 2, no sequences, bad lip indices) or settings.
AdaptResult adapt(const MotionDecoder& start, const std::vector<float>& style0, const std::vector<AdaptSequence>& refs,
                  const std::vector<int32_t>& lip_vertices, const AdaptSettings& settings,
                  const AdaptCallback& callback = {});

/// The reference order of every epoch: `order` "given" → 0..n−1; "shuffle" → Fisher–Yates with
/// splitmix64 (docs/ADAPT.md): one generator seeded with `seed` for the whole run, stages in
/// order, epochs in order, for i = n−1 … 1: j = next() mod (i+1), swap(i, j).
std::vector<std::vector<int>> epoch_orders(const AdaptSettings& s, int n);

// ---- Building blocks, exposed for tests (double precision unless said otherwise) ----

struct AdaptLoss {
  double mse = 0, vel = 0, lip = 0;  ///< the unweighted means
  double total = 0;                  ///< λ_mse·mse + λ_vel·vel + λ_lip·lip
};

struct AdaptGradient {
  std::vector<double> style;   ///< feature_dim
  std::vector<double> weight;  ///< vertice_dim × feature_dim
  std::vector<double> bias;    ///< vertice_dim
};

/// The plain path in double: full forward, loss, and (when `grad`) the gradient with respect to
/// the style, the final weight and bias. `weight`/`bias` override m.final_weight / final_bias.
AdaptLoss adapt_loss_reference(const MotionDecoder& m, const double* style, const double* weight, const double* bias,
                               const AdaptSequence& seq, const std::vector<int32_t>& lip_vertices,
                               const AdaptSettings& s, AdaptGradient* grad);

/// The fast stage-"style" path (precomputed WᵀW, Wᵀy, Wᵀb in double): loss and d loss / d style.
AdaptLoss adapt_loss_style_fast(const MotionDecoder& m, const double* style, const AdaptSequence& seq,
                                const std::vector<int32_t>& lip_vertices, const AdaptSettings& s,
                                std::vector<double>* grad_style);

/// The stage-"basis" path (float sgemm for the final layer, double for the rest): loss and the
/// gradient with respect to style, final weight and bias, at m's final weight and bias.
AdaptLoss adapt_loss_basis(const MotionDecoder& m, const double* style, const AdaptSequence& seq,
                           const std::vector<int32_t>& lip_vertices, const AdaptSettings& s, AdaptGradient* grad);

}  // namespace lipbench::runner
