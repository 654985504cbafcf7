// The split of a job into shards (pipeline/shard.hpp): K/N and Slurm's job-array variables.
#include <catch2/catch.hpp>

#include <map>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "pipeline/shard.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::pipeline;

namespace {

EnvLookup env_of(std::map<std::string, std::string> m) {
  return [m](const std::string& name) -> std::optional<std::string> {
    auto it = m.find(name);
    if (it == m.end()) return std::nullopt;
    return it->second;
  };
}

std::string option_error(const std::function<void()>& f) {
  try {
    f();
  } catch (const OptionError& e) {
    return std::string(e.what());
  }
  return "no OptionError";
}

}  // namespace

TEST_CASE("parse_shard reads K/N and refuses what is not a shard", "[pipeline][shard]") {
  CHECK(parse_shard("2/4") == Shard{2, 4});
  CHECK(parse_shard("1/1").whole());
  CHECK(parse_shard("3/3").text() == "3/3");
  CHECK(option_error([] { parse_shard("2-4"); }) == "shard: expected K/N (e.g. 2/4) or auto, got '2-4'");
  CHECK(option_error([] { parse_shard("0/4"); }) == "shard: the shard K of '0/4' must be in [1, 4] (shards are numbered from 1)");
  CHECK(option_error([] { parse_shard("5/4"); }).find("must be in [1, 4]") != std::string::npos);
  CHECK(option_error([] { parse_shard("1/0"); }).find("the shard count N of '1/0' must be in [1, 1000000]") != std::string::npos);
  CHECK(option_error([] { parse_shard("a/b"); }).find("expected K/N") != std::string::npos);
  CHECK(option_error([] { parse_shard("1/ 2"); }).find("expected K/N") != std::string::npos);
  CHECK(option_error([] { parse_shard(""); }).find("expected K/N") != std::string::npos);
}

TEST_CASE("shard_range: contiguous shares of the sorted ids, sizes within one", "[pipeline][shard]") {
  // 10 ids in 4 shards: floor(k*10/4) for k = 0..4 is 0, 2, 5, 7, 10 (worked by hand).
  CHECK(shard_range(10, {1, 4}) == std::pair<size_t, size_t>{0, 2});
  CHECK(shard_range(10, {2, 4}) == std::pair<size_t, size_t>{2, 5});
  CHECK(shard_range(10, {3, 4}) == std::pair<size_t, size_t>{5, 7});
  CHECK(shard_range(10, {4, 4}) == std::pair<size_t, size_t>{7, 10});
  // More shards than ids: floor(k*2/3) = 0, 0, 1, 2; the first shard is empty.
  CHECK(shard_range(2, {1, 3}) == std::pair<size_t, size_t>{0, 0});
  CHECK(shard_range(2, {2, 3}) == std::pair<size_t, size_t>{0, 1});
  CHECK(shard_range(2, {3, 3}) == std::pair<size_t, size_t>{1, 2});
  // Every id in exactly one shard, for a range of sizes.
  for (size_t n : {0, 1, 7, 40, 41}) {
    for (int N : {1, 2, 3, 7, 50}) {
      size_t next = 0;
      for (int k = 1; k <= N; ++k) {
        const auto [b, e] = shard_range(n, {k, N});
        CHECK(b == next);
        CHECK(e - b <= n / static_cast<size_t>(N) + 1);
        next = e;
      }
      CHECK(next == n);
    }
  }
}

TEST_CASE("shard_select splits on the sorted ids, whatever order they are listed in", "[pipeline][shard]") {
  const std::vector<std::string> ids = {"s3", "s1", "s4", "s0", "s2"};  // sorted: s0 s1 s2 s3 s4
  // 5 ids in 2 shards: floor(5/2) = 2, so shard 1 is {s0, s1} and shard 2 is {s2, s3, s4}.
  CHECK(shard_select(ids, {1, 2}) == std::vector<size_t>{1, 3});      // s1 (position 1), s0 (3)
  CHECK(shard_select(ids, {2, 2}) == std::vector<size_t>{0, 2, 4});   // s3, s4, s2
  CHECK(shard_select(ids, {1, 1}) == std::vector<size_t>{0, 1, 2, 3, 4});
  // Byte order: "S" < "a" < "b", "a10" < "a9".
  CHECK(shard_select({"b", "a9", "a10", "S"}, {1, 2}) == std::vector<size_t>{2, 3});
  try {
    shard_select({"x", "y", "x"}, {1, 2}, "sequence ids");
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()) == "sequence ids: 'x' appears twice: the shards would not be well defined");
  }
}

TEST_CASE("shard auto reads the Slurm job array's task variables", "[pipeline][shard]") {
  // sbatch --array=0-3: ids 0..3, min 0, count 4.
  for (int id = 0; id < 4; ++id)
    CHECK(parse_shard("auto", "shard",
                      env_of({{"SLURM_ARRAY_TASK_ID", std::to_string(id)}, {"SLURM_ARRAY_TASK_MIN", "0"},
                              {"SLURM_ARRAY_TASK_COUNT", "4"}})) == Shard{id + 1, 4});
  // --array=1-4 and --array=0-6:2 give the same shards.
  CHECK(shard_from_slurm("shard", env_of({{"SLURM_ARRAY_TASK_ID", "4"}, {"SLURM_ARRAY_TASK_MIN", "1"},
                                          {"SLURM_ARRAY_TASK_COUNT", "4"}})) == Shard{4, 4});
  CHECK(shard_from_slurm("shard", env_of({{"SLURM_ARRAY_TASK_ID", "4"}, {"SLURM_ARRAY_TASK_MIN", "0"},
                                          {"SLURM_ARRAY_TASK_COUNT", "4"}, {"SLURM_ARRAY_TASK_STEP", "2"}})) ==
        Shard{3, 4});
  // Not in an array; a list of ids that is not a stepped range; a value that is not a number.
  CHECK(option_error([] { shard_from_slurm("shard", env_of({})); }) ==
        "shard: 'auto' reads SLURM_ARRAY_TASK_ID, which is not set: this is not a task of a Slurm job array "
        "(sbatch --array); give K/N");
  CHECK(option_error([] {
          shard_from_slurm("shard", env_of({{"SLURM_ARRAY_TASK_ID", "5"}, {"SLURM_ARRAY_TASK_MIN", "1"},
                                            {"SLURM_ARRAY_TASK_COUNT", "3"}}));  // --array=1,5,7
        }).find("not the evenly stepped range") != std::string::npos);
  CHECK(option_error([] {
          shard_from_slurm("shard", env_of({{"SLURM_ARRAY_TASK_ID", "x"}, {"SLURM_ARRAY_TASK_MIN", "1"},
                                            {"SLURM_ARRAY_TASK_COUNT", "3"}}));
        }) == "shard: 'auto': SLURM_ARRAY_TASK_ID is 'x', not a non-negative integer");
}

}  // namespace LIPBENCH_UNITY_ID
