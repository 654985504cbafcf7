#include "pipeline/run_inputs.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "io/dataset_loader.hpp"
#include "io/mesh.hpp"
#include "io/npy.hpp"
#include "preprocess/synth.hpp"

namespace lipbench::pipeline {
namespace {

std::string list_names(const std::vector<std::string>& names, size_t max = 8) {
  std::string s;
  for (size_t i = 0; i < names.size() && i < max; ++i) s += (i ? ", " : "") + names[i];
  if (names.size() > max) s += ", ... (" + std::to_string(names.size()) + " in all)";
  return s;
}

int find_index(const std::vector<std::string>& v, const std::string& name) {
  auto it = std::find(v.begin(), v.end(), name);
  return it == v.end() ? -1 : static_cast<int>(it - v.begin());
}

}  // namespace

const std::vector<KnownTrainingSplit>& known_training_splits() {
  static const std::vector<KnownTrainingSplit> splits = [] {
    std::vector<KnownTrainingSplit> v;
    v.push_back({"VOCASET's training split", io::vocaset_standard_split().at("train").subjects});
    v.push_back({"BIWI's training split", io::biwi_standard_split().at("train").subjects});
    for (const char* preset : {"tiny", "mini", "full"})
      v.push_back({std::string("lipbench synth --preset ") + preset + "'s training split",
                   preprocess::synth_train_subjects(preprocess::synth_preset(preset))});
    return v;
  }();
  return splits;
}

StyleCondition resolve_condition(const std::string& condition, const runner::ImitatorConfig& c) {
  return resolve_condition(condition, c.num_identity_classes, c.train_subjects);
}

std::vector<std::string> condition_subjects(int classes, const std::vector<std::string>& train_subjects,
                                            const std::vector<std::string>& data_subjects, std::string& source) {
  if (!train_subjects.empty()) {
    source = "model config (train_subjects)";
    return train_subjects;
  }
  std::vector<const KnownTrainingSplit*> sized, in_data;
  for (const KnownTrainingSplit& k : known_training_splits()) {
    if (static_cast<int>(k.subjects.size()) != classes) continue;
    sized.push_back(&k);
    if (std::all_of(k.subjects.begin(), k.subjects.end(),
                    [&](const std::string& n) { return find_index(data_subjects, n) >= 0; }))
      in_data.push_back(&k);
  }
  const KnownTrainingSplit* k = in_data.size() == 1 ? in_data[0] : sized.size() == 1 ? sized[0] : nullptr;
  if (!k) {
    std::string names;
    for (const KnownTrainingSplit* s : sized) names += (names.empty() ? "" : ", ") + s->dataset;
    throw OptionError("condition", "the model names no training subjects, and " +
                                        (sized.empty() ? "no known training split has its " + std::to_string(classes) +
                                                             " subjects"
                                                       : "several known training splits have its " +
                                                             std::to_string(classes) + " subjects (" + names + ")") +
                                        ": give " + option_ref("condition") + " (an index) to condition every sequence on one subject");
  }
  source = k->dataset + " (the model's config names no train_subjects)";
  return k->subjects;
}

StyleCondition resolve_condition(const std::string& condition, int classes, const std::vector<std::string>& train_subjects) {
  struct {
    int num_identity_classes;
    const std::vector<std::string>& train_subjects;
  } c{classes, train_subjects};
  const std::string range = "0.." + std::to_string(classes - 1);
  StyleCondition out;
  if (!condition.empty() && condition.find_first_not_of("0123456789") == std::string::npos && condition.size() < 6) {
    out.index = std::stoi(condition);
    out.source = "index";
    if (out.index >= classes)
      throw OptionError("condition", std::to_string(out.index) + " is outside the model's " + std::to_string(classes) +
                                          " identity classes (" + range + ")");
    return out;
  }
  out.name = condition;
  if (!c.train_subjects.empty()) {
    out.index = find_index(c.train_subjects, condition);
    if (out.index < 0)
      throw OptionError("condition", "'" + condition + "' is not one of the model's training subjects (its config's "
                                      "train_subjects: " + list_names(c.train_subjects) + "); or give an index " + range);
    out.source = "model config (train_subjects)";
    return out;
  }
  std::string other;  // a known split that holds the name but has another number of classes
  for (const KnownTrainingSplit& k : known_training_splits()) {
    const int i = find_index(k.subjects, condition);
    if (i < 0) continue;
    if (static_cast<int>(k.subjects.size()) == classes) {
      out.index = i;
      out.source = k.dataset + " (the model's config names no train_subjects)";
      return out;
    }
    other = k.dataset + " has " + std::to_string(k.subjects.size()) + " subjects";
  }
  std::string fits;
  for (const KnownTrainingSplit& k : known_training_splits())
    if (static_cast<int>(k.subjects.size()) == classes)
      fits += (fits.empty() ? "" : "; ") + k.dataset + ": " + list_names(k.subjects, 3);
  throw OptionError("condition",
                   "'" + condition + "' is not a training subject the model is known to have: its config names no "
                   "train_subjects, and " +
                       (other.empty() ? std::string("no known training split with ") + std::to_string(classes) +
                                            " subjects holds it" + (fits.empty() ? "" : " (" + fits + ")")
                                      : "the model has " + std::to_string(classes) + " identity classes, but " + other) +
                       "; give an index " + range);
}

bool is_template_pickle(const std::string& path) {
  const std::string ext = lower_extension(path);
  return ext == ".pkl" || ext == ".pickle";
}

std::vector<float> read_run_template(const std::string& path, const std::string& subject, int vertice_dim) {
  std::vector<float> t;
  if (is_template_pickle(path)) {
    const std::map<std::string, Template> all = io::read_templates_pkl(path);
    std::vector<std::string> names;
    for (const auto& [name, tmpl] : all) names.push_back(name);
    std::string pick = subject;
    if (pick.empty()) {
      if (all.size() != 1)
        throw InputError(path, "holds the templates of " + std::to_string(all.size()) + " subjects (" + list_names(names) +
                                   "): choose one with " + option_ref("subject"));
      pick = all.begin()->first;
    }
    auto it = all.find(pick);
    if (it == all.end())
      throw InputError(path, "has no template of subject '" + pick + "' (it has " + list_names(names) + ")");
    t = it->second.positions;
  } else {
    if (!subject.empty())
      throw OptionError("subject", "picks a subject's template out of a templates.pkl; " + path +
                                        " holds a single template (drop " + option_ref("subject") + ")");
    if (io::is_mesh_file(path)) {
      t = io::read_mesh_positions(path);
    } else {
      io::NdArray a = io::read_npy(path);
      if (!(a.shape.size() == 2 && a.shape[1] == 3) && a.shape.size() != 1) {
        std::string shape;
        for (int64_t s : a.shape) shape += (shape.empty() ? "" : ", ") + std::to_string(s);
        throw FormatError(path, "template must be (V, 3) or (V*3,), got (" + shape + ")");
      }
      t = a.to_float();
    }
  }
  if (static_cast<int64_t>(t.size()) != vertice_dim)
    throw InputError(path, "template has " + std::to_string(t.size() / 3) + " vertices but the model predicts " +
                               std::to_string(vertice_dim / 3));
  for (float v : t)
    if (!std::isfinite(v)) throw FormatError(path, "template holds NaN or Inf");
  return t;
}

}  // namespace lipbench::pipeline
