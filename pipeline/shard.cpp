#include "pipeline/shard.hpp"

#include <algorithm>
#include <charconv>
#include <cstdlib>

#include "core/error.hpp"

namespace lipbench::pipeline {
namespace {

constexpr long long kMaxShards = 1000000;

std::optional<long long> to_int(const std::string& s) {
  long long v = 0;
  const char* end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, v);
  if (ec != std::errc() || p != end || s.empty()) return std::nullopt;
  return v;
}

std::optional<std::string> getenv_lookup(const std::string& name) {
  const char* v = std::getenv(name.c_str());
  if (v == nullptr) return std::nullopt;
  return std::string(v);
}

}  // namespace

std::string Shard::text() const { return std::to_string(index) + "/" + std::to_string(count); }

Shard parse_shard(const std::string& text, const std::string& option, const EnvLookup& env) {
  if (text == "auto") return shard_from_slurm(option, env);
  const size_t slash = text.find('/');
  const auto k = slash == std::string::npos ? std::nullopt : to_int(text.substr(0, slash));
  const auto n = slash == std::string::npos ? std::nullopt : to_int(text.substr(slash + 1));
  if (!k || !n) throw OptionError(option, "expected K/N (e.g. 2/4) or auto, got '" + text + "'");
  if (*n < 1 || *n > kMaxShards)
    throw OptionError(option, "the shard count N of '" + text + "' must be in [1, " + std::to_string(kMaxShards) + "]");
  if (*k < 1 || *k > *n)
    throw OptionError(option, "the shard K of '" + text + "' must be in [1, " + std::to_string(*n) +
                                  "] (shards are numbered from 1)");
  return {static_cast<int>(*k), static_cast<int>(*n)};
}

Shard shard_from_slurm(const std::string& option, const EnvLookup& env_in) {
  const EnvLookup env = env_in ? env_in : EnvLookup(getenv_lookup);
  const auto read = [&](const std::string& name, bool required) -> std::optional<long long> {
    const auto v = env(name);
    if (!v) {
      if (required)
        throw OptionError(option, "'auto' reads " + name + ", which is not set: this is not a task of a Slurm job "
                                  "array (sbatch --array); give K/N");
      return std::nullopt;
    }
    const auto i = to_int(*v);
    if (!i || *i < 0) throw OptionError(option, "'auto': " + name + " is '" + *v + "', not a non-negative integer");
    return i;
  };
  const long long id = *read("SLURM_ARRAY_TASK_ID", true);
  const long long count = *read("SLURM_ARRAY_TASK_COUNT", true);
  const long long min = *read("SLURM_ARRAY_TASK_MIN", true);
  const long long step = read("SLURM_ARRAY_TASK_STEP", false).value_or(1);
  if (count < 1 || count > kMaxShards || step < 1)
    throw OptionError(option, "'auto': SLURM_ARRAY_TASK_COUNT " + std::to_string(count) + " or _STEP " +
                                  std::to_string(step) + " is out of range");
  if (id < min || (id - min) % step != 0 || (id - min) / step >= count)
    throw OptionError(option, "'auto': the array's task ids are not the evenly stepped range MIN, MIN+STEP, … (task " +
                                  std::to_string(id) + ", min " + std::to_string(min) + ", step " +
                                  std::to_string(step) + ", count " + std::to_string(count) +
                                  "); give K/N with your own index");
  return {static_cast<int>((id - min) / step + 1), static_cast<int>(count)};
}

std::pair<size_t, size_t> shard_range(size_t n, const Shard& s) {
  const auto N = static_cast<unsigned long long>(s.count);
  const auto K = static_cast<unsigned long long>(s.index);
  const auto m = static_cast<unsigned long long>(n);
  return {static_cast<size_t>((K - 1) * m / N), static_cast<size_t>(K * m / N)};
}

std::vector<size_t> shard_select(const std::vector<std::string>& ids, const Shard& s, const std::string& what) {
  std::vector<size_t> order(ids.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return ids[a] < ids[b]; });
  for (size_t i = 1; i < order.size(); ++i)
    if (ids[order[i]] == ids[order[i - 1]])
      throw InputError(InputName(what), "'" + ids[order[i]] + "' appears twice: the shards would not be well defined");
  const auto [b, e] = shard_range(ids.size(), s);
  std::vector<size_t> out(order.begin() + static_cast<std::ptrdiff_t>(b), order.begin() + static_cast<std::ptrdiff_t>(e));
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace lipbench::pipeline
