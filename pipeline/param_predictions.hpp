#pragma once
/// \file param_predictions.hpp
/// Predictions stored as FLAME parameters (`--pred-params LAYOUT --flame-model PATH`,
/// docs/FORMATS.md "FLAME parameter predictions"): each file is read, laid out into the FLAME
/// layer's blocks and turned into vertices (preprocess/flame.hpp) when the scorer loads it, one
/// sequence at a time, so a parameter prediction is scored like the vertex file it stands for.
///
///   ParamPredictions pp = param_predictions("3dmead", "generic_model.pkl");
///   std::vector<float> v = pp.vertices("pred/M003_001_angry_1.npy");   // T × 5023 × 3, metres
///   result["pred"]["params"] = pp.record();                              // layout, model, hash
///
/// Layouts: `3dmead` (ProbTalk3D's (1, T, 403) = shape 300, expression 100, jaw 3),
/// `flame:BLOCKS` (a .npy (T, W) or (1, T, W) whose columns are the comma-separated blocks in
/// order: shapeN, expN, jaw3, neck3, global3, eyes6, trans3, skipN), and the .npz files of
/// DiffPoseTalk (`diffposetalk`) and BEAT2 (`beat2`). Blendshape weights: `blendshapes:ORDER`, a
/// .npy (T, C) or (1, T, C) whose C columns are the channels ORDER names (`emotalk`, `@FILE` or a
/// comma list), with a user basis (`--basis`, io/blendshape_basis.hpp) instead of FLAME.
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/blendshape_basis.hpp"
#include "io/flame_model.hpp"
#include "preprocess/flame.hpp"

namespace lipbench::pipeline {

/// One block of a .npy layout: `width` columns starting at `offset`.
struct ParamBlock {
  std::string name;    ///< shape, exp, jaw, neck, global, eyes, trans or skip
  int64_t width = 0;
  int64_t offset = 0;
};

struct ParamLayout {
  std::string spec;        ///< as given: "3dmead", "flame:shape300,exp100,jaw3", "diffposetalk", "beat2", "blendshapes:emotalk"
  std::string name;        ///< "3dmead", "flame", "diffposetalk", "beat2" or "blendshapes"
  std::vector<std::string> channels;  ///< blendshapes: the columns' channel names, in order
  std::string container;   ///< "npy" (columns) or "npz" (named arrays)
  std::vector<ParamBlock> blocks;  ///< npy layouts: the columns, in order
  int64_t width = 0;       ///< npy layouts: the row width the blocks add up to
  std::string source;      ///< where the layout is defined (repository @ commit: file)
};

/// The layouts `--pred-params` names, with their sources, for --help and errors.
std::vector<ParamLayout> param_layout_presets();

/// \throw OptionError("pred_params", ...) for an unknown preset, a block name that is not one of
///        the list, a block given twice, a width that is missing, not a whole number, or not the
///        block's (jaw, neck, global and trans are 3 wide, eyes 6; shape at most 300)
ParamLayout parse_param_layout(const std::string& spec);

/// The FLAME parameters of one file in `layout` (a .npy for the npy layouts, a .npz for the others).
/// \throw InputError(file, ...) when the array's width does not fit the layout, a needed .npz key
///        is missing or mis-shaped, the expression block is wider than the model's, or a value is
///        not finite (naming the block and the frame); FormatError for a file that is not npy/npz
preprocess::FlameParams read_param_file(const std::string& file, const ParamLayout& layout, const io::FlameModel& model);

/// A FLAME model read once per process (the same path and file identity are not read again):
/// `inspect`, `eval`, `plot` and `report` share it. \throw as io::read_flame_model
std::shared_ptr<const io::FlameModel> shared_flame_model(const std::string& path);

/// A layout and the model its files are turned into vertices with.
class ParamPredictions {
 public:
  ParamPredictions(ParamLayout layout, std::string model_path, std::shared_ptr<const io::FlameModel> model);
  /// Blendshape weights through `basis`. \throw InputError(basis.source, ...) when the layout's
  ///        channels and the basis's differ (naming the missing and the extra ones)
  ParamPredictions(ParamLayout layout, std::shared_ptr<const io::BlendshapeBasis> basis);
  const ParamLayout& layout() const noexcept { return layout_; }
  /// The vertex count of what the files turn into, and the model or basis that says so (errors).
  int64_t vertex_count() const noexcept { return basis_ ? basis_->vertices : model_->vertices; }
  const std::string& model_source() const noexcept { return basis_ ? basis_->source : model_->source; }
  /// ".npy" or ".npz": the files a prediction folder is scanned for.
  std::string extension() const { return layout_.container == "npz" ? ".npz" : ".npy"; }
  /// T × V × 3 vertices (float32, metres) of `file`, computed on `threads` threads.
  std::vector<float> vertices(const std::string& file, int64_t* frames, int threads = 1) const;
  /// The order the files will be asked for in (eval's scoring order), so that vertices() can
  /// compute the identities of the next few files' shapes together with the one it needs: one
  /// pass through the model's 300 identity directions (18 MB for FLAME) for up to
  /// kIdentityBatch sequences instead of one each. Only the speed changes, never a value.
  /// Without a plan, each file's identity is computed alone. A file the look-ahead reads is kept
  /// for its own turn (it is read once).
  void plan(const std::vector<std::string>& files) const;
  static constexpr size_t kIdentityBatch = 8;
  /// The JSON record: {"layout", "container", "blocks" | "keys", "source", "flame_model":
  /// {"path", "sha256", "vertices", "shape_directions", "j_regressor"}}. Hashes the model file
  /// (core/file_hash.hpp's cache) on the first call.
  nlohmann::json record() const;

 private:
  ParamLayout layout_;
  std::string model_path_;
  std::shared_ptr<const io::FlameModel> model_;
  std::shared_ptr<const io::BlendshapeBasis> basis_;
  std::vector<int64_t> column_of_row_;  ///< blendshapes: the weight column of each basis row
  struct IdentityCache;                  ///< plan() and the identities computed ahead (param_predictions.cpp)
  std::shared_ptr<IdentityCache> identities_;
  std::shared_ptr<const preprocess::FlameIdentity> identity_of(const std::string& file, const std::vector<float>& key) const;
  /// `file`'s parameters: those a look-ahead already read, else read now.
  preprocess::FlameParams params_of(const std::string& file) const;
  std::vector<float> blend_vertices(const std::string& file, int64_t* frames) const;
};

/// When `pred_params` is empty and `result` (an eval result JSON) scored FLAME parameters
/// (pred.params): its layout, and its model file unless `flame_model` is given (the path as
/// recorded, else its absolute path when the recorded one is not there from here).
/// A blendshapes layout's basis (and an .npz basis's channel names) the same way.
void result_params(const nlohmann::json& result, std::string& pred_params, std::string& flame_model, std::string& basis,
                   std::string& basis_channels);

/// `--pred-params`, `--flame-model`, `--basis` and `--basis-channels` as given. No layout: nullptr
/// (vertex predictions). A blendshapes layout reads `basis` (its .npz rows named by
/// `basis_channels`, default emotalk); the others read `flame_model`.
/// \throw OptionError("flame_model", ...) when a FLAME layout is given without a model,
///        OptionError("basis", ...) a blendshapes layout without a basis;
///        OptionError("pred_params", ...) as parse_param_layout; errors of the model file as
///        io::read_flame_model
std::shared_ptr<const ParamPredictions> param_predictions(const std::string& spec, const std::string& flame_model,
                                                          const std::string& basis = "", const std::string& basis_channels = "");

}  // namespace lipbench::pipeline
