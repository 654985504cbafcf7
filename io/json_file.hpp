#pragma once
/// \file json_file.hpp
/// Reading a whole JSON file (result files, leaderboards, published tables).
///
///   nlohmann::json j = io::read_json_file("r.json");
#include <nlohmann/json.hpp>
#include <string>

namespace lipbench::io {

/// \throw InputError(path, "cannot open") / FormatError(path, "not valid JSON: ...")
nlohmann::json read_json_file(const std::string& path);

}  // namespace lipbench::io
