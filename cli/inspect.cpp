// `lipbench inspect FILE|FOLDER [--json] [--full]`: what is in an npy/npz/pkl/json/h5/safetensors/PyTorch/audio/mesh
// file, or what lipbench sees in a dataset or prediction folder (pipeline/inspect.hpp).
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/inspect.hpp"
#include "pipeline/inspect_file.hpp"

namespace lipbench::cli {
namespace {
using nlohmann::json;

std::string scalar_text(const json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); }

void print_tree(const json& j, const std::string& indent);

/// One pickle node: a header line after `label`, then its entries indented, then "… N more".
void print_pickle(const std::string& label, const json& node, const std::string& indent) {
  const std::string type = node.value("type", "");
  if (type == "dict" || type == "list" || type == "tuple") {
    std::printf("%s%s%s (%s entries)\n", indent.c_str(), label.c_str(), type.c_str(), node["len"].dump().c_str());
    if (node.contains("items")) {
      const json& items = node["items"];
      if (items.is_object())
        for (const auto& [k, v] : items.items()) print_pickle(k + ": ", v, indent + "  ");
      else
        for (size_t i = 0; i < items.size(); ++i) print_pickle("[" + std::to_string(i) + "]: ", items[i], indent + "  ");
    }
    if (node.contains("more")) std::printf("%s  … %s more\n", indent.c_str(), node["more"].dump().c_str());
    return;
  }
  if (type == "ndarray") {
    std::printf("%s%sndarray %s shape %s", indent.c_str(), label.c_str(), node["dtype"].get<std::string>().c_str(),
                node["shape"].dump().c_str());
    for (const char* k : {"min", "max", "mean", "nan_or_inf"})
      if (node.contains(k)) std::printf(" %s %s", k, node[k].dump().c_str());
    std::printf("\n");
    return;
  }
  if (type == "tensor") {
    std::printf("%s%stensor %s %s\n", indent.c_str(), label.c_str(), node["dtype"].get<std::string>().c_str(),
                node["shape"].dump().c_str());
    return;
  }
  if (type == "object" || type == "global") {
    std::printf("%s%s%s %s\n", indent.c_str(), label.c_str(), type.c_str(), node["class"].get<std::string>().c_str());
    for (const char* part : {"state", "items", "list"})
      if (node.contains(part)) print_pickle(std::string(part) + ": ", node[part], indent + "  ");
    return;
  }
  std::printf("%s%s%s", indent.c_str(), label.c_str(), type.c_str());
  if (node.contains("value")) std::printf(" %s", node["value"].dump().c_str());
  if (type == "bytes" || (type == "str" && node.contains("len"))) std::printf(" (%s bytes)", node["len"].dump().c_str());
  std::printf("\n");
}

void print_tree(const json& j, const std::string& indent) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const json& v = it.value();
    const std::string key = j.is_array() ? "[" + std::to_string(std::distance(j.begin(), it)) + "]" : it.key();
    if (!j.is_array() && key == "content" && v.is_object() && v.contains("type")) {
      print_pickle("content: ", v, indent);
    } else if (!j.is_array() && key == "more" && v.is_number()) {
      std::printf("%s… %s more\n", indent.c_str(), v.dump().c_str());
    } else if (v.is_object() && v.size() == 2 && v.contains("value") && v.contains("unit")) {
      std::printf("%s%s: %s %s\n", indent.c_str(), key.c_str(), v["value"].dump().c_str(), scalar_text(v["unit"]).c_str());
    } else if (v.is_object() && v.contains("type") && (v.contains("size") || v.contains("value")) && v.size() == 2) {
      std::printf("%s%s: %s %s\n", indent.c_str(), key.c_str(), scalar_text(v["type"]).c_str(),
                  v.contains("size") ? ("(" + v["size"].dump() + ")").c_str() : v["value"].dump().c_str());
    } else if ((v.is_object() && !v.empty()) || (v.is_array() && !v.empty() && v.front().is_object())) {
      std::printf("%s%s:\n", indent.c_str(), key.c_str());
      print_tree(v, indent + "  ");
    } else {
      std::printf("%s%s: %s\n", indent.c_str(), key.c_str(), v.dump().c_str());
    }
  }
}

/// A PyTorch checkpoint: where the state dict is, one line per tensor, then the other entries.
void print_checkpoint(const json& j) {
  std::printf("file: %s\n", j["file"].get<std::string>().c_str());
  std::printf("type: pytorch (archive '%s', version %s, %s bytes)\n", j["archive"].get<std::string>().c_str(),
              j["version"].dump().c_str(), j["bytes"].dump().c_str());
  if (j.contains("architecture")) std::printf("architecture: %s\n", j["architecture"].get<std::string>().c_str());
  std::printf("state_dict: %s\n", j["state_dict"].is_null() ? "the root" : ("'" + j["state_dict"].get<std::string>() + "'").c_str());
  std::printf("tensors: %s, %s elements, %s bytes (%s read in place)\n", j["tensor_count"].dump().c_str(),
              j["parameters"].dump().c_str(), j["tensor_bytes"].dump().c_str(), j["zero_copy"].dump().c_str());
  size_t width = 0;
  for (const auto& [name, t] : j["tensors"].items()) width = std::max(width, name.size());
  for (const auto& [name, t] : j["tensors"].items())
    std::printf("  %-*s  %-4s  %s\n", static_cast<int>(width), name.c_str(), t["dtype"].get<std::string>().c_str(),
                t["shape"].dump().c_str());
  if (!j["entries"].empty()) {
    std::printf("entries:\n");
    for (const auto& [k, v] : j["entries"].items()) print_pickle(k + ": ", v, "  ");
  }
}

}  // namespace

void add_inspect(CLI::App& app) {
  auto file = std::make_shared<std::string>();
  auto as_json = std::make_shared<bool>(false);
  auto full = std::make_shared<bool>(false);
  auto* c = app.add_subcommand("inspect",
                               "Show what is in an npy/npz/pkl/json/h5/safetensors/pth/pt/ckpt/wav/mesh file, or what lipbench sees "
                               "in a dataset or prediction folder");
  c->add_option("FILE", *file, "The file or folder")->required();
  c->add_flag("--json", *as_json, "Print JSON instead of an indented summary");
  c->add_flag("--full", *full, "Show every entry of long pickles and JSON files (default: the first 10 of each)");
  auto naming = std::make_shared<std::string>("sample");
  c->add_option("--sample-naming", *naming,
                "Prediction folders: sample (<id>[_condition_<name>]_sample_<k>.npy) or facediffuser (also "
                "<id>_condition_<name>_<k>.npy), as in eval")
      ->capture_default_str();
  c->callback([file, as_json, full, naming] {
    std::error_code ec;
    pipeline::InspectFolderOptions fo;
    fo.scan = pipeline::scan_options(*naming);
    json j = std::filesystem::is_directory(*file, ec) ? pipeline::inspect_folder(*file, fo) : pipeline::inspect_file(*file, *full);
    if (*as_json) std::printf("%s\n", j.dump(2).c_str());
    else if (j.value("type", "") == "pytorch") print_checkpoint(j);
    else print_tree(j, "");
  });
}

}  // namespace lipbench::cli
