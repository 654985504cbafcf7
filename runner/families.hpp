#pragma once
/// \file families.hpp
/// The registry of model families (docs/RUNNER.md "Model families"): how a weights file is
/// recognised (tensor names and shapes), which dataset set-up it was trained for, and which loader
/// binds it. `load_model` (runner/model.hpp) and `lipbench inspect` go through it.
///
///   runner::TensorTable t = runner::read_tensor_table("biwi.pth");
///   runner::Recognition r = runner::recognise(t);   // r.arch "faceformer", r.dataset "biwi", r.reason
///   if (r.arch.empty()) ...                         // r.reason: nearest family, tensors that do not fit
///
/// Adding a family is one entry of `families()` (runner/families.cpp): its name, the tensors only it
/// has (from its official code), and its functions
///   TensorShapes <family>_expected_tensors(const TensorTable&, const std::string& dataset);
///   std::unique_ptr<Model> load_<family>(const TensorTable&, const LoadOptions&);
/// or, for a family whose weights are two files (CodeTalker: stage 2 + the stage-1 VQ-VAE),
///   std::unique_ptr<Model> load_<family>(const TensorTable& model, const TensorTable& vqvae, const LoadOptions&);
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "runner/config.hpp"
#include "runner/model.hpp"

namespace lipbench::runner {

class ImitatorModel;

/// name → shape, as a family's hyper-parameters imply it.
using TensorShapes = std::map<std::string, std::vector<int64_t>>;

struct Family {
  std::string arch;      ///< "imitator", "faceformer", "codetalker"
  std::string official;  ///< the code its tensor names come from (repository, file, commit)
  /// Tensors only this family's state_dict has; all present = this family.
  std::vector<std::string> markers;
  /// Its top-level modules (name prefixes), to find the nearest family of an unknown file.
  std::vector<std::string> modules;
  /// The tensor table the file must have for `dataset` (sizes not fixed by the dataset taken from
  /// the file's shapes). Empty function: the family has no loader in this build.
  std::function<TensorShapes(const TensorTable&, const std::string& dataset)> expected;
  /// Its loader (one file) ...
  std::function<std::unique_ptr<Model>(const TensorTable&, const LoadOptions&)> load;
  /// ... or, for two files, the model and the second file (LoadOptions::vqvae, else found beside the model).
  std::function<std::unique_ptr<Model>(const TensorTable&, const TensorTable&, const LoadOptions&)> load_two;
};

/// Every family, in recognition order.
const std::vector<Family>& families();
/// The family `arch`, or nullptr.
const Family* find_family(const std::string& arch);

/// What a weights file is.
struct Recognition {
  std::string arch;     ///< "" when no family fits
  std::string dataset;  ///< "vocaset" or "biwi" ("" when the shapes do not say)
  std::string reason;   ///< one line: the tensors and shapes that decided, or why none fits
};

/// Recognises the family (markers) and the dataset: vertice_dim (15069 VOCASET, 70110 BIWI), else
/// the periodic positional encoding's period (PPE.pe, 30 / 25), else the number of training subjects
/// (8 / 6), else feature_dim (FaceFormer's 64 / 128). `o.arch` and `o.dataset` are taken as given
/// (an unknown name is an InputError naming --arch / --dataset). Never throws for an unknown
/// architecture: arch is "" and the reason names the nearest family and the tensors that do not fit.
Recognition recognise(const TensorTable& t, const LoadOptions& o = {});

/// recognise(read_tensor_table(path), o): what `lipbench inspect` shows for a weights file.
/// \throw what read_tensor_table throws (a file that is no weights file)
Recognition recognise_file(const std::string& path, const LoadOptions& o = {});

/// The Imitator network of a runner::Model loaded from an Imitator file (style weights for
/// `--subject-onehot`, the viseme features); nullptr for another family.
const ImitatorModel* as_imitator(const Model& m);

/// Whether `m` is an Imitator model whose config was inferred from the tensors (a released
/// checkpoint), not read from a lipbench model file's metadata.
bool imitator_config_inferred(const Model& m);

/// An Imitator model of `t`: a lipbench model file (config from its metadata), or a released
/// Lightning checkpoint (config inferred from the shapes as tools/export_imitator.py infers it,
/// with `o.config`'s yaml for the keys it names). Bit-identical to ImitatorModel::load(path).
std::unique_ptr<Model> load_imitator(const TensorTable& t, const LoadOptions& o);

/// The Imitator configuration of `t` (see load_imitator) and the table under MODEL.md's names.
/// \throw FormatError naming the file / the yaml
ImitatorConfig imitator_config(TensorTable& t, const LoadOptions& o);

/// The values under model.params.nn_model_cfg.params of an Imitator run's yaml (the keys
/// tools/export_imitator.py reads), parsed by lipbench's own reader of that subset of YAML: block
/// mappings by indentation, `key: value` scalars (plain, 'single' or "double" quoted), `#` comments,
/// flow lists `[a, b]` and block lists `- a`. Lists are joined with spaces. \throw FormatError(path)
std::map<std::string, std::string> read_imitator_yaml(const std::string& path);

}  // namespace lipbench::runner
