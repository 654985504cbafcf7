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
  // Provenance for the log (not used by adapt): the ground truth's frames at the motion rate and
  // the feature extractor's frames before any truncation (0 = unknown).
  int reference_frames = 0, feature_frames = 0;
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
  /// Which state a stage ends in: "last" (its last epoch) or "best-val" (the lowest validation
  /// loss among the stage's start and its validated epochs, or with official_callbacks among the
  /// validated epochs only; ties keep the earlier; needs validation sequences). The next stage
  /// starts from it.
  std::string select = "last";
  int val_every = 1;  ///< validate after every val_every-th epoch of a stage (and at its start), ≥ 1
  /// Early stopping: a stage ends after `patience` validations in a row without a new best
  /// (Lightning's EarlyStopping counting, min_delta 0); 0 = never. Only with validation sequences.
  int patience = 0;
  /// The callbacks of the official code (Lightning 1.0.8's ModelCheckpoint and EarlyStopping,
  /// docs/ADAPT.md "Which epoch a stage keeps"): the best starts at +inf, so the stage's start is
  /// validated for the log but is no candidate, and patience counts from the first validation; a
  /// stage without any validated epoch ends in its last state. false: lipbench's rule (the start
  /// is the first candidate). See SelectionTracker.
  bool official_callbacks = false;
  int threads = 1;              ///< OpenBLAS and the engine's own loops
  /// \throw OptionError("epochs", "2 stages (style,basis) but 3 epoch counts"), ("lr", ...), ("stages", ...)...
  void validate() const;
};

/// The adapted parameters: style (feature_dim), final weight (vertice_dim × feature_dim) and bias.
struct AdaptState {
  std::vector<float> style, final_weight, final_bias;
};

struct AdaptStage {
  std::string name;
  std::vector<double> losses;  ///< per epoch run: mean over its steps of the loss before each step
  /// Per epoch run: mean loss over the validation sequences after that epoch; NaN where the epoch
  /// was not validated (or there are no validation sequences).
  std::vector<double> val_losses;
  /// Validation loss at the stage's start (NaN without validation sequences); with
  /// official_callbacks for the log only, not a candidate.
  double val_start = 0;
  int epochs_run = 0;      ///< < the planned count when early stopping ended the stage
  int selected_epoch = 0;  ///< 1-based epoch whose state the stage ends in; 0 = its starting point (lipbench's rule)
  AdaptState state;        ///< the state the stage ends in (the next stage's start)
};

struct AdaptResult {
  std::vector<float> style;         ///< feature_dim
  std::vector<float> final_weight;  ///< vertice_dim × feature_dim
  std::vector<float> final_bias;    ///< vertice_dim
  std::vector<AdaptStage> stages;
};

/// What the callback sees after every epoch.
struct EpochReport {
  const std::string& stage;
  int epoch = 0, epochs = 0;  ///< 1-based epoch of the planned count
  double loss = 0;            ///< the epoch's mean training loss
  double val_loss = 0;        ///< NaN when the epoch was not validated
  bool last = false;          ///< the stage's last epoch (planned count reached or early stop)
};
/// Called after every epoch; may throw (e.g. check_interrupted()) to abort.
using AdaptCallback = std::function<void(const EpochReport&)>;

/// Called before stage `stage` (≥ 1) with the state the previous stage ended in. It may replace
/// the viseme features of the reference and validation sequences (same frame counts), e.g. for a
/// model whose decoder sees the style (the official code recomputes them for its stage 2).
using StageHook = std::function<void(size_t stage, const AdaptState& state, std::vector<AdaptSequence>& refs,
                                     std::vector<AdaptSequence>& val)>;

/// Features computed at a sequence's first visit in a stage, with the style of that moment (the
/// official code's feature cache, filled by style_forward in training_step / validation_step and
/// empty at the start of each stage's run): `validation` says which list `index` is in. Returns
/// frames × feature_dim values. The runner calls it for a reference just before its first step of
/// the stage; for the first kSanityBatches validation sequences at the stage's start (Lightning's
/// sanity check visits them before training) and for the others at the first validation.
using FirstVisitFeatures =
    std::function<std::vector<float>(size_t stage, bool validation, size_t index, const std::vector<float>& style)>;
/// Lightning's default num_sanity_val_steps (the official configs do not set it).
constexpr size_t kSanityBatches = 2;

/// Which validated state a stage keeps and when early stopping ends it, from the validation
/// losses in order. lipbench's rule (`official` false): the start's loss is the first candidate;
/// a loss is a new best when strictly lower than the best (or the best is NaN); the count of
/// validations since the best stops the stage when it reaches `patience` (0 = never).
/// The official rule, Lightning 1.0.8 as the official main.py configures it:
///   - ModelCheckpoint(monitor, mode "min", save_top_k 1): the first validation is always kept (it
///     holds fewer than save_top_k checkpoints; a NaN is scored +inf); a later one replaces it when
///     torch.lt(current, best), strictly lower. The start is no candidate.
///   - EarlyStopping(monitor, mode "min", patience, min_delta): its best starts at +inf; a
///     validation improves when current − (−min_delta) < best, i.e. current < best − min_delta
///     (never for NaN), which sets best = current and resets the count; otherwise the count grows
///     and the stage stops when it reaches `patience`. (`patience` 0 = never, lipbench's setting;
///     Lightning itself would stop at the first non-improvement.)
class SelectionTracker {
 public:
  SelectionTracker(bool official, int patience, double start_loss, double min_delta = 0);
  struct Verdict {
    bool kept = false;  ///< this validation's state becomes the kept one
    bool stop = false;  ///< early stopping ends the stage after this epoch
  };
  /// The validation loss after 1-based epoch `epoch`.
  Verdict observe(int epoch, double loss);
  /// The kept epoch so far: 0 = the start (lipbench), −1 = none yet (official, no validation).
  int kept_epoch() const noexcept { return kept_epoch_; }
  double best() const noexcept { return best_; }  ///< the kept state's loss
  int wait() const noexcept { return wait_; }      ///< validations since the last improvement

 private:
  bool official_;
  int patience_;
  double min_delta_;
  double best_, es_best_;
  int kept_epoch_, wait_ = 0;
};

/// Runs the stages from `start` and `style0` (feature_dim). `lip_vertices`: vertex indices of the
/// lip region (needed when lambda_lip > 0, indices in [0, vertice_dim/3)). `val`: validation
/// sequences (the loss is evaluated, never trained on), needed by select "best-val".
/// `first_visit`: when given, the sequences' features are replaced per stage at their first visit
/// (FirstVisitFeatures), after `before_stage`.
/// \throw InputError for inconsistent inputs (sizes, T < 2, no sequences, bad lip indices) or settings.
AdaptResult adapt(const MotionDecoder& start, const std::vector<float>& style0, const std::vector<AdaptSequence>& refs,
                  const std::vector<int32_t>& lip_vertices, const AdaptSettings& settings,
                  const AdaptCallback& callback = {}, const std::vector<AdaptSequence>& val = {},
                  const StageHook& before_stage = {}, const FirstVisitFeatures& first_visit = {});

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
