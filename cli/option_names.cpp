#include "cli/option_names.hpp"

#include <map>

namespace lipbench::cli {
namespace {

/// option name -> flag, e.g. "pred_units" -> "--pred-units".
std::map<std::string, std::string, std::less<>>& flags() {
  static std::map<std::string, std::string, std::less<>> table;
  return table;
}

void learn(const CLI::App& app) {
  for (const CLI::Option* o : app.get_options()) {
    for (const std::string& lname : o->get_lnames()) {
      std::string option = lname;
      for (char& c : option)
        if (c == '-') c = '_';
      flags().emplace(option, "--" + lname);
    }
  }
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) learn(*sub);
}

}  // namespace

void learn_flags(const CLI::App& app) { learn(app); }

std::string flag_of(std::string_view option) {
  const auto it = flags().find(option);
  return it == flags().end() ? std::string(option) : it->second;
}

std::string error_line(const Error& e) { return e.text(flag_of); }

}  // namespace lipbench::cli
