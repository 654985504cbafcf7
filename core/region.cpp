#include <algorithm>
#include <cstdint>

#include "core/dataset_model.hpp"
#include "core/error.hpp"
#include "core/sha256.hpp"

namespace lipbench {

std::string Region::sha256() const {
  std::vector<uint8_t> bytes;
  bytes.reserve(indices.size() * 4);
  for (int32_t i : indices) {
    auto u = static_cast<uint32_t>(i);
    for (int k = 0; k < 4; ++k) bytes.push_back(static_cast<uint8_t>(u >> (8 * k)));
  }
  return sha256_hex(bytes.data(), bytes.size());
}

Region Region::from_indices(std::string name, std::vector<int64_t> raw, std::string source) {
  Region r;
  r.name = std::move(name);
  r.source = std::move(source);
  r.original_size = static_cast<int64_t>(raw.size());
  std::sort(raw.begin(), raw.end());
  raw.erase(std::unique(raw.begin(), raw.end()), raw.end());
  r.indices.reserve(raw.size());
  if (!raw.empty() && raw.front() < 0)
    throw FormatError(r.source, "region '" + r.name + "': negative index " + std::to_string(raw.front()));
  if (!raw.empty() && raw.back() > INT32_MAX)
    throw FormatError(r.source, "region '" + r.name + "': index " + std::to_string(raw.back()) +
                                    " is out of range");
  for (int64_t i : raw) r.indices.push_back(static_cast<int32_t>(i));
  return r;
}

}  // namespace lipbench
