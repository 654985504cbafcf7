// Tests of preprocess/references.hpp: the draw is checked against an independent Python
// implementation of the documented algorithm (xoshiro256** / splitmix64 / FNV-1a derive, partial
// Fisher–Yates), plus determinism, seed dependence, nesting, rough uniformity, the fallback rule
// and the errors.
#include <catch2/catch.hpp>

#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "core/error.hpp"
#include "io/dataset_loader.hpp"
#include "preprocess/references.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::preprocess;

namespace {

Dataset make_dataset(bool with_adapt = true) {
  Dataset d;
  d.path = "mem";
  for (const std::string subject : {"A_TA", "B_TA"})
    for (int i = 1; i <= 10; ++i) {
      Sequence s;
      s.subject = subject;
      s.sentence = "sentence" + std::string(i < 10 ? "0" : "") + std::to_string(i);
      s.id = s.subject + "_" + s.sentence;
      d.sequences[s.id] = s;
      if (with_adapt && subject == "A_TA" && i <= 6) d.splits["adapt"].insert(s.id);
      if (subject == "A_TA" && i >= 7) d.splits["test"].insert(s.id);
      if (subject == "B_TA") d.splits["test"].insert(s.id);
    }
  return d;
}

const char* kDrawScript = R"PY(
import sys
M = (1 << 64) - 1
def splitmix64(state):
    state = (state + 0x9E3779B97F4A7C15) & M
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M
    return state, z ^ (z >> 31)
def rotl(x, k):
    return ((x << k) | (x >> (64 - k))) & M
class Rng:
    def __init__(self, seed):
        x = seed
        self.s = []
        for _ in range(4):
            x, v = splitmix64(x)
            self.s.append(v)
    def next(self):
        s = self.s
        result = (rotl((s[1] * 5) & M, 7) * 9) & M
        t = (s[1] << 17) & M
        s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t
        s[3] = rotl(s[3], 45)
        return result
    def below(self, n):
        return 0 if n <= 1 else self.next() % n
def derive(seed, purpose):
    h = 1469598103934665603
    for c in purpose.encode():
        h ^= c
        h = (h * 1099511628211) & M
    _, v = splitmix64(seed ^ h)
    return Rng(v)
subject, n, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
cand = sorted(sys.argv[4:])
rng = derive(seed, "references:" + subject)
for i in range(n):
    j = i + rng.below(len(cand) - i)
    cand[i], cand[j] = cand[j], cand[i]
print(" ".join(cand[:n]))
)PY";

std::vector<std::string> python_draw(const std::string& subject, int n, uint64_t seed,
                                     const std::vector<std::string>& cand) {
  test::ScratchDir dir("refs");
  { std::ofstream(dir / "draw.py") << kDrawScript; }
  std::string cmd = std::string(LIPBENCH_PYTHON) + " " + (dir / "draw.py") + " " + subject + " " + std::to_string(n) + " " +
                    std::to_string(seed);
  for (const auto& c : cand) cmd += " " + c;
  auto r = test::run(cmd);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  std::istringstream in(r.out);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

}  // namespace

TEST_CASE("select_references follows the documented draw (independent Python implementation)", "[preprocess][references]") {
  const Dataset d = make_dataset();
  const std::vector<std::string> adapt(d.splits.at("adapt").begin(), d.splits.at("adapt").end());
  for (uint64_t seed : {0ULL, 1ULL, 7ULL, 123456789ULL, 0xFFFFFFFFFFFFFFFFULL})
    for (int n : {1, 3, 6}) {
      INFO("seed " << seed << " n " << n);
      CHECK(select_references(d, "A_TA", n, seed) == python_draw("A_TA", n, seed, adapt));
    }
}

TEST_CASE("select_references is deterministic, seed-dependent and nested", "[preprocess][references]") {
  const Dataset d = make_dataset();
  const auto a = select_references(d, "A_TA", 3, 42);
  CHECK(a == select_references(d, "A_TA", 3, 42));
  REQUIRE(a.size() == 3);
  CHECK(std::set<std::string>(a.begin(), a.end()).size() == 3);
  for (const auto& id : a) CHECK(d.splits.at("adapt").count(id) == 1);

  std::set<std::vector<std::string>> draws;
  for (uint64_t s = 0; s < 10; ++s) draws.insert(select_references(d, "A_TA", 3, s));
  CHECK(draws.size() >= 5);  // 120 possible ordered draws

  const auto all = select_references(d, "A_TA", 6, 42);
  for (int n = 1; n <= 6; ++n) {
    auto part = select_references(d, "A_TA", n, 42);
    CHECK(part == std::vector<std::string>(all.begin(), all.begin() + n));
  }
  // every candidate is drawn first about equally often over many seeds
  std::map<std::string, int> first;
  for (uint64_t s = 0; s < 3000; ++s) ++first[select_references(d, "A_TA", 1, s)[0]];
  REQUIRE(first.size() == 6);
  for (const auto& [id, k] : first) {
    INFO(id);
    CHECK(k > 400);  // expected 500, sd ≈ 20
    CHECK(k < 600);
  }
}

TEST_CASE("select_reference_set records the selection", "[preprocess][references]") {
  const Dataset d = make_dataset();
  ReferenceSelection r = select_reference_set(d, "A_TA", 2, 9);
  nlohmann::json j = r.to_json();
  CHECK(j["subject"] == "A_TA");
  CHECK(j["n"] == 2);
  CHECK(j["seed"] == 9);
  CHECK(j["split"] == "adapt");
  CHECK(j["source"] == "split 'adapt'");
  CHECK(j["available"] == 6);
  CHECK(j["ids"] == nlohmann::json(r.ids));
}

TEST_CASE("select_references falls back to the subject's sequences outside the test split", "[preprocess][references]") {
  const Dataset d = make_dataset(/*with_adapt=*/false);
  ReferenceSelection r = select_reference_set(d, "A_TA", 6, 3);
  CHECK(r.available == 6);  // sentence01..06: 07..10 are in test
  REQUIRE(r.ids.size() == 6);
  CHECK(r.source.find("not in split 'test'") != std::string::npos);
  for (const auto& id : r.ids) CHECK(d.splits.at("test").count(id) == 0);
  // a named split that does not exist falls back the same way
  CHECK(select_references(d, "A_TA", 6, 3, "style") == r.ids);
  // no splits at all: every sequence of the subject
  Dataset bare = d;
  bare.splits.clear();
  CHECK(select_reference_set(bare, "A_TA", 10, 3).available == 10);
}

TEST_CASE("select_references errors", "[preprocess][references]") {
  const Dataset d = make_dataset();
  CHECK_THROWS_WITH(select_references(d, "A_TA", 7, 1),
                    Catch::Contains("only 6") && Catch::Contains("A_TA") && Catch::Contains("adapt"));
  CHECK_THROWS_AS(select_references(d, "A_TA", 7, 1), InputError);
  CHECK_THROWS_AS(select_references(d, "A_TA", 0, 1), InputError);
  CHECK_THROWS_WITH(select_references(d, "C_TA", 1, 1), Catch::Contains("no sequences"));
  // B_TA: everything in test and no adapt sequences
  CHECK_THROWS_WITH(select_references(d, "B_TA", 1, 1), Catch::Contains("all of its sequences are in split 'test'"));
}

TEST_CASE("select_references on a generated dataset's adapt split", "[preprocess][references]") {
  test::ScratchDir dir("refs-synth");
  auto g = test::lipbench("synth --preset tiny --out " + (dir / "raw") + " -q");
  INFO(g.err);
  REQUIRE(g.exit_code == 0);
  Dataset d = io::load_dataset(dir / "raw");
  REQUIRE(d.splits.count("adapt"));
  REQUIRE(d.splits.count("test"));
  const std::string subject = d.sequences.at(*d.splits.at("test").begin()).subject;
  std::vector<std::string> cand;
  for (const auto& id : d.splits.at("adapt"))
    if (d.sequences.at(id).subject == subject) cand.push_back(id);
  REQUIRE(!cand.empty());
  const int n = static_cast<int>(cand.size());
  CHECK(select_references(d, subject, n, 5) == python_draw(subject, n, 5, cand));
  CHECK_THROWS_WITH(select_references(d, subject, n + 1, 5), Catch::Contains("only " + std::to_string(n)));
}

}  // namespace LIPBENCH_UNITY_ID
