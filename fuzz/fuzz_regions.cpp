// libFuzzer target: region files (io/regions.hpp). The same bytes are read as lipbench's
// regions.json, as a pickle (FLAME_masks.pkl) and as an index text file (CodeTalker's lve.txt),
// without and with a vertex count; whatever loads is checked, hashed and unioned.
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz_util.hpp"
#include "io/regions.hpp"

namespace {
void consume(const lipbench::io::RegionSet& rs) {
  using lipbench::fuzz::expect_lipbench_errors;
  std::vector<std::string> names;
  for (const auto& [name, r] : rs.regions) {
    (void)r.sha256();
    (void)r.deduplicated();
    names.push_back(name);
  }
  expect_lipbench_errors([&] { lipbench::io::check_regions(rs, 100); });
  expect_lipbench_errors([&] { (void)rs.at("lips"); });
  expect_lipbench_errors([&] { (void)lipbench::io::region_union(rs, names); });
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lipbench;
  for (const char* name : {"regions.json", "FLAME_masks.pkl", "lve.txt"}) {
    const std::string path = fuzz::write_file(name, data, size);
    fuzz::expect_errors_naming(path, [&] { consume(io::read_regions(path)); });
    fuzz::expect_errors_naming(path, [&] { (void)io::read_regions(path, 5023); });
  }
  return 0;
}
