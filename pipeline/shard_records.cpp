#include "pipeline/shard_records.hpp"

#include <algorithm>
#include <filesystem>
#include <set>

#include "core/error.hpp"

namespace lipbench::pipeline {
namespace {

using nlohmann::json;

/// `j` without the fields at `pointers` (those it has).
json without(const json& j, const std::vector<std::string>& pointers) {
  json out = j;
  for (const std::string& p : pointers) {
    const json::json_pointer ptr(p);
    if (!out.contains(ptr)) continue;
    json& parent = out[ptr.parent_pointer()];
    if (parent.is_object()) parent.erase(ptr.back());
  }
  return out;
}

/// The first field (JSON pointer) in which a and b differ; both are objects that differ.
std::string first_difference(const json& a, const json& b) {
  const json fa = a.flatten(), fb = b.flatten();
  std::set<std::string> keys;
  for (const auto& [k, v] : fa.items()) keys.insert(k);
  for (const auto& [k, v] : fb.items()) keys.insert(k);
  for (const std::string& k : keys)
    if (!fa.contains(k) || !fb.contains(k) || fa[k] != fb[k]) {
      // Name the object member, not an array element inside it (settings.epochs, not settings.epochs/1).
      json::json_pointer up(k);
      while (!up.empty() && !up.parent_pointer().empty()) {
        const json& parent = a.contains(up.parent_pointer()) ? a[up.parent_pointer()] : b[up.parent_pointer()];
        if (!parent.is_array()) break;
        up = up.parent_pointer();
      }
      return up.to_string();
    }
  for (const auto& [k, v] : a.items())
    if (!b.contains(k) || b[k] != v) return "/" + k;
  for (const auto& [k, v] : b.items())
    if (!a.contains(k)) return "/" + k;
  return "";
}

}  // namespace

std::string dotted(const std::string& pointer) {
  std::string s = pointer.empty() ? "(the whole record)" : pointer.substr(1);
  std::replace(s.begin(), s.end(), '/', '.');
  return s;
}

Shard shard_of(const std::string& file, const json& j, const std::string& kind) {
  if (!j.is_object() || !j.contains("shard") || !j["shard"].is_object())
    throw FormatError(file, "shard: not the output of a shard (no \"shard\" block); only the outputs of " + option_ref("shard") + " K/N merge");
  const json& s = j["shard"];
  if (!s.contains("kind") || s["kind"] != kind)
    throw FormatError(file, "shard.kind: is " + (s.contains("kind") ? s["kind"].dump() : std::string("missing")) +
                                ", expected \"" + kind + "\" (shards of different commands do not merge)");
  for (const char* key : {"index", "count"})
    if (!s.contains(key) || !s[key].is_number_integer())
      throw FormatError(file, std::string("shard.") + key + ": missing or not an integer");
  const long long k = s["index"].get<long long>(), n = s["count"].get<long long>();
  if (n < 1 || n > 1000000 || k < 1 || k > n)
    throw FormatError(file, "shard.index/count: " + std::to_string(k) + "/" + std::to_string(n) + " is not a shard K/N with 1 ≤ K ≤ N");
  return {static_cast<int>(k), static_cast<int>(n)};
}

std::vector<ShardInput> checked_shards(const std::vector<std::pair<std::string, json>>& inputs, const std::string& kind,
                                       const std::function<std::string(const Shard&)>& name_of) {
  if (inputs.empty()) throw InputError(InputName("shards"), "no shard outputs to merge");
  std::vector<ShardInput> out;
  for (const auto& [file, j] : inputs) out.push_back({file, &j, shard_of(file, j, kind)});
  std::stable_sort(out.begin(), out.end(), [](const ShardInput& a, const ShardInput& b) { return a.shard.index < b.shard.index; });
  const int n = out.front().shard.count;
  for (const ShardInput& s : out)
    if (s.shard.count != n)
      throw FormatError(s.file, "shard.count: " + std::to_string(s.shard.count) + ", but " + out.front().file + " is of " +
                                    std::to_string(n) + " shards (shards of different splits do not merge)");
  for (size_t i = 1; i < out.size(); ++i)
    if (out[i].shard.index == out[i - 1].shard.index)
      throw FormatError(out[i].file, "shard.index: shard " + out[i].shard.text() + " is also " + out[i - 1].file +
                                         " (the shards overlap)");
  int want = 1;
  for (const ShardInput& s : out) {
    if (s.shard.index != want) break;
    ++want;
  }
  if (want <= n) {
    const std::filesystem::path dir = std::filesystem::path(out.front().file).parent_path();
    throw InputError((dir / name_of(Shard{want, n})).string(),
                     "shard " + Shard{want, n}.text() + " is missing: " + std::to_string(out.size()) + " of the " +
                         std::to_string(n) + " shards were given");
  }
  return out;
}

void require_same_settings(const std::vector<ShardInput>& shards, const std::vector<std::string>& own) {
  if (shards.empty()) return;
  const json first = without(*shards.front().json, own);
  for (size_t i = 1; i < shards.size(); ++i) {
    const json other = without(*shards[i].json, own);
    if (other == first) continue;
    const std::string field = first_difference(first, other);
    throw FormatError(shards[i].file, dotted(field) + ": differs from " + shards.front().file +
                                          "'s (shards of different models, data or settings do not merge)");
  }
}

}  // namespace lipbench::pipeline
