#include "io/regions.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "io/pickle.hpp"

namespace lipbench::io {
namespace fs = std::filesystem;
namespace {

std::string lower_ext(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open region file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError(path, "read error");
  return ss.str();
}

std::vector<int64_t> json_indices(const nlohmann::json& j, const std::string& path, const std::string& name) {
  if (!j.is_array()) throw FormatError(path, "region '" + name + "' is not a list of indices");
  std::vector<int64_t> out;
  out.reserve(j.size());
  for (const auto& v : j) {
    if (!v.is_number_integer()) throw FormatError(path, "region '" + name + "' has a non-integer entry");
    out.push_back(v.get<int64_t>());
  }
  return out;
}

std::optional<LipPair> json_lip_pair(const nlohmann::json& j, const std::string& path) {
  auto as_i32 = [&](const nlohmann::json& v) {
    if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > INT32_MAX)
      throw FormatError(path, "lip_pair entries must be non-negative integers");
    return static_cast<int32_t>(v.get<int64_t>());
  };
  if (j.is_array() && j.size() == 2) return LipPair{as_i32(j[0]), as_i32(j[1])};
  if (j.is_object() && j.contains("upper") && j.contains("lower"))
    return LipPair{as_i32(j["upper"]), as_i32(j["lower"])};
  throw FormatError(path, "lip_pair must be [upper, lower] or {\"upper\": u, \"lower\": l}");
}

RegionSet read_json(const std::string& path) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(slurp(path));
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path, std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) throw FormatError(path, "regions JSON must be an object");
  RegionSet rs;
  rs.source = path;
  const nlohmann::json* regs = &j;
  if (j.contains("regions")) {
    regs = &j["regions"];
    if (!regs->is_object()) throw FormatError(path, "'regions' must be an object of name → indices");
  }
  for (auto it = regs->begin(); it != regs->end(); ++it) {
    if (it.key() == "lip_pair" || it.key() == "format" || it.key() == "version") continue;
    rs.regions.emplace(it.key(), Region::from_indices(it.key(), json_indices(it.value(), path, it.key()), path));
  }
  if (j.contains("lip_pair")) rs.lip_pair = json_lip_pair(j["lip_pair"], path);
  if (rs.regions.empty()) throw FormatError(path, "no regions in file");
  return rs;
}

RegionSet read_pickle_regions(const std::string& path) {
  PyValue v = read_pickle(path);
  if (!v.is_dict()) throw FormatError(path, "region pickle must hold a dict of name → index array, got " + v.kind_name());
  RegionSet rs;
  rs.source = path;
  for (const auto& [k, val] : v.as_dict()) {
    if (!k.is_str()) throw FormatError(path, "region pickle has a non-string key (" + k.kind_name() + ")");
    const std::string& name = k.as_str();
    if (name == "lip_pair") {
      std::vector<int64_t> lp;
      if (val.is_array()) lp = val.as_array().to_int64();
      else if (val.is_list() || val.is_tuple())
        for (const auto& e : val.is_list() ? val.as_list() : val.as_tuple()) {
          // as_int() throws without the file (found by fuzz_regions): name it and the entry.
          if (!e.is_int() && !e.is_bool())
            throw FormatError(path, "lip_pair must hold two vertex indices, got a " + e.kind_name() + " entry");
          lp.push_back(e.as_int());
        }
      if (lp.size() != 2 || lp[0] < 0 || lp[1] < 0 || lp[0] > INT32_MAX || lp[1] > INT32_MAX)
        throw FormatError(path, "lip_pair must hold two vertex indices");
      rs.lip_pair = LipPair{static_cast<int32_t>(lp[0]), static_cast<int32_t>(lp[1])};
      continue;
    }
    std::vector<int64_t> idx;
    if (val.is_array()) {
      try {
        idx = val.as_array().to_int64();
      } catch (const Error& e) {
        throw FormatError(path, "region '" + name + "': " + e.located_reason());
      }
    } else if (val.is_list()) {
      for (const auto& e : val.as_list()) {
        if (!e.is_int()) throw FormatError(path, "region '" + name + "' has a non-integer entry");
        idx.push_back(e.as_int());
      }
    } else {
      throw FormatError(path, "region '" + name + "' is a " + val.kind_name() + ", expected an index array");
    }
    rs.regions.emplace(name, Region::from_indices(name, std::move(idx), path));
  }
  if (rs.regions.empty()) throw FormatError(path, "no regions in file");
  return rs;
}

RegionSet read_index_text(const std::string& path) {
  std::string s = slurp(path);
  std::vector<int64_t> idx;
  size_t i = 0;
  while (i < s.size()) {
    unsigned char c = static_cast<unsigned char>(s[i]);
    if (std::isspace(c) || c == ',' || c == '[' || c == ']') {
      ++i;
      continue;
    }
    if (!std::isdigit(c) && c != '-')
      throw FormatError(path, "index file has a non-numeric entry at byte " + std::to_string(i));
    size_t j = i + 1;
    while (j < s.size() && std::isdigit(static_cast<unsigned char>(s[j]))) ++j;
    std::string tok = s.substr(i, j - i);
    if (tok == "-" || tok.size() > 12) throw FormatError(path, "bad index '" + tok + "' at byte " + std::to_string(i));
    idx.push_back(std::stoll(tok));
    if (j < s.size() && s[j] == '.') {  // "12.0" as numpy's savetxt writes; only integral values
      size_t k = j + 1;
      while (k < s.size() && s[k] == '0') ++k;
      if (k < s.size() && std::isdigit(static_cast<unsigned char>(s[k])))
        throw FormatError(path, "index " + s.substr(i, k + 1 - i) + " is not an integer");
      j = k;
    }
    i = j;
  }
  if (idx.empty()) throw FormatError(path, "index file holds no indices");
  RegionSet rs;
  rs.source = path;
  std::string name = fs::path(path).stem().string();
  rs.regions.emplace(name, Region::from_indices(name, std::move(idx), path));
  return rs;
}

}  // namespace

const Region& RegionSet::at(const std::string& name) const {
  auto it = regions.find(name);
  if (it != regions.end()) return it->second;
  std::string has;
  for (const auto& [k, v] : regions) has += (has.empty() ? "" : ", ") + k;
  throw InputError(source, "no region '" + name + "' (has: " + has + ")");
}

void check_regions(const RegionSet& rs, int64_t num_vertices) {
  if (num_vertices <= 0) return;
  for (const auto& [name, r] : rs.regions) {
    if (!r.indices.empty() && r.indices.back() >= num_vertices) {
      auto bad = std::find_if(r.indices.begin(), r.indices.end(), [&](int32_t i) { return i >= num_vertices; });
      throw InputError(rs.source, "region '" + name + "' has index " + std::to_string(*bad) +
                                      " outside [0, " + std::to_string(num_vertices) + ")");
    }
  }
  if (rs.lip_pair && (rs.lip_pair->upper >= num_vertices || rs.lip_pair->lower >= num_vertices))
    throw InputError(rs.source, "lip_pair " + std::to_string(rs.lip_pair->upper) + "," +
                                    std::to_string(rs.lip_pair->lower) + " outside [0, " +
                                    std::to_string(num_vertices) + ")");
}

RegionSet read_regions(const std::string& path, int64_t num_vertices) {
  if (!fs::exists(path)) throw NotFoundError(path, "region file not found");
  std::string ext = lower_ext(path);
  RegionSet rs;
  if (ext == ".pkl" || ext == ".pickle") rs = read_pickle_regions(path);
  else if (ext == ".json") rs = read_json(path);
  else rs = read_index_text(path);
  check_regions(rs, num_vertices);
  return rs;
}

void write_regions_json(const std::string& path, const RegionSet& rs) {
  nlohmann::json j;
  j["format"] = "lipbench-regions";
  j["version"] = 1;
  nlohmann::json regs = nlohmann::json::object();
  for (const auto& [name, r] : rs.regions) regs[name] = r.indices;
  j["regions"] = regs;
  if (rs.lip_pair) j["lip_pair"] = {{"upper", rs.lip_pair->upper}, {"lower", rs.lip_pair->lower}};
  write_file_atomic(path, j.dump(1) + "\n");
}

std::vector<std::pair<std::string, std::string>> parse_region_files(const std::vector<std::string>& specs) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& spec : specs) {
    size_t start = 0;
    while (start <= spec.size()) {
      size_t end = spec.find(',', start);
      if (end == std::string::npos) end = spec.size();
      const std::string part = spec.substr(start, end - start);
      const size_t eq = part.find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == part.size())
        throw OptionError("region", "expected NAME=FILE (e.g. lips=lve.txt), got '" + part + "'");
      const std::string name = part.substr(0, eq);
      for (const auto& [n, f] : out)
        if (n == name) throw OptionError("region", "region '" + name + "' given twice (" + f + ", " + part.substr(eq + 1) + ")");
      out.emplace_back(name, part.substr(eq + 1));
      start = end + 1;
    }
  }
  return out;
}

void add_region_files(RegionSet& rs, const std::vector<std::pair<std::string, std::string>>& files, int64_t num_vertices) {
  if (files.empty()) return;  // nothing given: the set and its source stay as they are
  std::string named;
  for (const auto& [name, path] : files) {
    RegionSet one = read_regions(path, num_vertices);
    auto it = one.regions.size() == 1 ? one.regions.begin() : one.regions.find(name);
    if (it == one.regions.end()) {
      std::string has;
      for (const auto& [k, v] : one.regions) has += (has.empty() ? "" : ", ") + k;
      throw InputError(path, "holds several regions (" + has + ") and none is named '" + name + "' (" + option_ref("region") + " " + name + "=" +
                                 path + ")");
    }
    Region r = std::move(it->second);
    r.name = name;
    rs.regions[name] = std::move(r);
    named += (named.empty() ? "" : ", ") + path + " (" + name + ")";
  }
  rs.source = rs.source.empty() ? named : rs.source + " + " + named;
}

Region region_union(const RegionSet& rs, const std::vector<std::string>& names) {
  std::vector<int64_t> all;
  std::string joined;
  int64_t original = 0;
  for (const auto& n : names) {
    const Region& r = rs.at(n);
    all.insert(all.end(), r.indices.begin(), r.indices.end());
    original += r.original_size;
    joined += (joined.empty() ? "" : "+") + n;
  }
  Region u = Region::from_indices(joined, std::move(all), rs.source);
  u.original_size = original;
  return u;
}

}  // namespace lipbench::io
