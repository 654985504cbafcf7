#pragma once
/// \file run_inputs.hpp
/// What `lipbench run` takes besides audio: the speaking style (`--condition`: an index or a
/// training subject's name) and the target subject's template (`--template`: .npy, a mesh file, or
/// a templates.pkl dict with `--subject`). docs/RUNNER.md "Usage".
///
///   StyleCondition c = resolve_condition("SynthTalk_000003_TA", model.config());  // c.index == 2
///   std::vector<float> t = read_run_template("templates.pkl", "FaceTalk_170809_00138_TA", 15069);
#include <string>
#include <vector>

#include "runner/config.hpp"

namespace lipbench::pipeline {

/// A one-hot condition and where its index came from.
struct StyleCondition {
  int index = 0;
  std::string name;    ///< the subject's name when given by name, else ""
  std::string source;  ///< "index", "model config (train_subjects)" or the known split used
};

/// A training split a model's one-hot may follow when its config names no subjects.
struct KnownTrainingSplit {
  std::string dataset;                ///< e.g. "VOCASET's training split"
  std::vector<std::string> subjects;  ///< in one-hot order
};

/// VOCASET's 8 training subjects (docs/FORMATS.md order, the released Imitator's one-hot), BIWI's 6
/// (CodeTalker's and FaceFormer's train_subjects order) and the training subjects of the
/// `lipbench synth` presets tiny (2), mini (4) and full (8) (splits.json order).
const std::vector<KnownTrainingSplit>& known_training_splits();

/// `--condition` for a model with `c.num_identity_classes` classes: a decimal index, or a training
/// subject's name. Names come from the config's `train_subjects` when it has them (only those);
/// otherwise from the known training split (known_training_splits) that has the model's number of
/// classes and holds the name.
/// \throw OptionError("condition", ...) for an index outside the classes, or a name that is none
///        of those, saying which subjects the model knows (or that it names none)
StyleCondition resolve_condition(const std::string& condition, const runner::ImitatorConfig& c);
/// The same for a model of any family: `classes` conditions, `train_subjects` its names in one-hot
/// order when the file says (runner::Model::train_subjects), else empty.
StyleCondition resolve_condition(const std::string& condition, int classes, const std::vector<std::string>& train_subjects);

/// The training subjects in one-hot order of a model with `classes` conditions: `train_subjects`
/// when the model names them, else the known training split (known_training_splits) of that size
/// whose subjects are all among `data_subjects` (a dataset's), else the only known split of that
/// size. `source` says which. \throw OptionError("condition", ...) when none or several fit.
std::vector<std::string> condition_subjects(int classes, const std::vector<std::string>& train_subjects,
                                            const std::vector<std::string>& data_subjects, std::string& source);

/// The neutral mesh of `lipbench run --template`: `.npy` (V, 3) or (V·3,), a mesh file
/// (.ply/.obj/...), or a pickle of subject → (V, 3) array (VOCASET's templates.pkl, `.pkl` or
/// `.pickle`) from which `subject` is taken (a pickle of one template needs no subject).
/// @return V·3 floats, meters; V·3 must equal `vertice_dim`
/// \throw InputError naming the file (wrong vertex count, subject not in the pickle, listing its
///        subjects, NaN) or OptionError("subject") (given with a template that is not a pickle);
///        FormatError from the readers
std::vector<float> read_run_template(const std::string& path, const std::string& subject, int vertice_dim);

/// Whether `path` names a pickled template dict (.pkl / .pickle).
bool is_template_pickle(const std::string& path);

}  // namespace lipbench::pipeline
