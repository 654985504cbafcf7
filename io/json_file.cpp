#include "io/json_file.hpp"

#include <fstream>

#include "core/error.hpp"

namespace lipbench::io {

nlohmann::json read_json_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw FormatError(path, std::string("not valid JSON: ") + e.what());
  }
}

}  // namespace lipbench::io
