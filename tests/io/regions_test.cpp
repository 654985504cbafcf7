#include <catch2/catch.hpp>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "io/regions.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;

static nlohmann::json expected() {
  std::ifstream in(test::fixture("regions/expected.json"));
  return nlohmann::json::parse(in);
}

TEST_CASE("FLAME_masks-like pickles at several protocols give sorted unique regions", "[io][regions]") {
  auto exp = expected();
  for (const char* f : {"regions/masks_p0.pkl", "regions/masks_p2.pkl", "regions/masks_p4.pkl"}) {
    io::RegionSet rs = io::read_regions(test::fixture(f), 20);
    REQUIRE(rs.regions.size() == 4);
    for (auto& [name, r] : rs.regions) CHECK(r.indices == exp[name].get<std::vector<int32_t>>());
    CHECK(rs.at("lips").original_size == 6);  // numpy array had 6 entries, 4 unique
    CHECK(rs.at("lips").deduplicated());
    CHECK_FALSE(rs.at("face").deduplicated());
    CHECK_FALSE(rs.lip_pair.has_value());
  }
}

TEST_CASE("regions.json carries the lip pair, flat form accepted", "[io][regions]") {
  io::RegionSet rs = io::read_regions(test::fixture("regions/regions.json"), 20);
  REQUIRE(rs.lip_pair);
  CHECK(rs.lip_pair->upper == 3);
  CHECK(rs.lip_pair->lower == 12);
  CHECK(rs.at("lips").indices == std::vector<int32_t>{3, 5, 9, 12});
  io::RegionSet flat = io::read_regions(test::fixture("regions/flat.json"));
  CHECK(flat.at("lips").indices == std::vector<int32_t>{1, 2});
  CHECK(flat.lip_pair->lower == 2);
}

TEST_CASE("index text files: comma separated and one per line", "[io][regions]") {
  CHECK(io::read_regions(test::fixture("regions/lve.txt")).at("lve").indices == std::vector<int32_t>{3, 7, 11});
  CHECK(io::read_regions(test::fixture("regions/mask_lines.txt")).at("mask_lines").indices ==
        std::vector<int32_t>{4, 8, 15});
}

TEST_CASE("bad region files are errors naming the file, region and index", "[io][regions]") {
  CHECK_THROWS_WITH(io::read_regions(test::fixture("regions/out_of_range.json"), 20),
                    Contains("out_of_range.json") && Contains("'lips'") && Contains("500"));
  CHECK_THROWS_WITH(io::read_regions(test::fixture("regions/regions.json"), 10), Contains("outside [0, 10)"));
  CHECK_THROWS_AS(io::read_regions(test::fixture("regions/negative.txt")), FormatError);
  CHECK_THROWS_WITH(io::read_regions(test::fixture("regions/garbage.txt")), Contains("non-numeric"));
  CHECK_THROWS_WITH(io::read_regions(test::fixture("regions/broken.json")), Contains("not valid JSON"));
  CHECK_THROWS_WITH(io::read_regions(test::fixture("regions/float_mask.pkl")), Contains("float_mask.pkl"));
  CHECK_THROWS_WITH(io::read_regions(test::fixture("regions/missing.json")), Contains("not found"));
}

TEST_CASE("region_union and regions.json round trip", "[io][regions]") {
  io::RegionSet rs = io::read_regions(test::fixture("regions/masks_p2.pkl"));
  Region u = io::region_union(rs, {"forehead", "eye_region"});
  CHECK(u.name == "forehead+eye_region");
  CHECK(u.indices == std::vector<int32_t>{0, 1, 2, 4, 6, 7});
  CHECK(u.original_size == 7);
  CHECK_THROWS_WITH(io::region_union(rs, {"nose"}), Contains("no region 'nose'"));
  test::ScratchDir dir("regions");
  rs.lip_pair = LipPair{3, 9};
  io::write_regions_json(dir / "r.json", rs);
  // Python reads what we wrote
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " -c \"import json;j=json.load(open('" + (dir / "r.json") +
                     "'));assert j['regions']['lips']==[3,5,9,12];assert j['lip_pair']=={'upper':3,'lower':9};print('ok')\"");
  CHECK(r.exit_code == 0);
  CHECK(r.out == "ok\n");
}

TEST_CASE("parse_region_files reads --region NAME=FILE values, repeated or as a comma list, and refuses malformed ones", "[io][regions]") {
  using P = std::vector<std::pair<std::string, std::string>>;
  CHECK(io::parse_region_files({"lips=lve.txt", "upper_face=fdd.txt"}) == P{{"lips", "lve.txt"}, {"upper_face", "fdd.txt"}});
  CHECK(io::parse_region_files({"lips=a/lve.txt,upper_face=b/fdd.txt"}) ==
        P{{"lips", "a/lve.txt"}, {"upper_face", "b/fdd.txt"}});
  CHECK(io::parse_region_files({}).empty());
  for (const char* bad : {"lve.txt", "=lve.txt", "lips=", "lips=a.txt,", ""})
    CHECK_THROWS_WITH(io::parse_region_files({bad}), Contains("region") && Contains("expected NAME=FILE"));
  CHECK_THROWS_WITH(io::parse_region_files({"lips=a.txt", "lips=b.txt"}), Contains("region 'lips' given twice"));
}

TEST_CASE("add_region_files takes each index file's indices under the given name", "[io][regions]") {
  test::ScratchDir dir("region_files");
  const std::string lve = dir / "lve.txt", fdd = dir / "upper.txt", js = dir / "two.json";
  std::ofstream(lve) << "7, 3, 5, 3";  // CodeTalker's ", " join, one duplicate
  std::ofstream(fdd) << "0\n1\n2\n";
  std::ofstream(js) << R"({"regions": {"a": [1], "b": [2, 4]}})";
  io::RegionSet rs = io::read_regions(test::fixture("regions/regions.json"), 20);  // has "lips" {3, 5, 9, 12}
  const std::string base = rs.source;
  io::add_region_files(rs, {{"lips", lve}, {"upper_face", fdd}, {"b", js}}, 20);
  CHECK(rs.at("lips").indices == std::vector<int32_t>{3, 5, 7});  // replaced, sorted, unique
  CHECK(rs.at("lips").original_size == 4);
  CHECK(rs.at("lips").name == "lips");
  CHECK(rs.at("lips").source == lve);
  CHECK(rs.at("upper_face").indices == std::vector<int32_t>{0, 1, 2});  // named by the flag, not the file stem
  CHECK(rs.at("b").indices == std::vector<int32_t>{2, 4});                // the one named so in a two-region file
  CHECK(!rs.regions.count("upper"));
  CHECK(rs.source == base + " + " + lve + " (lips), " + fdd + " (upper_face), " + js + " (b)");
  io::RegionSet empty;
  io::add_region_files(empty, {{"lips", lve}});
  CHECK(empty.source == lve + " (lips)");
  CHECK_THROWS_WITH(io::add_region_files(empty, {{"c", js}}), Contains(js) && Contains("several regions (a, b)") &&
                                                                  Contains("none is named 'c'"));
  CHECK_THROWS_WITH(io::add_region_files(empty, {{"lips", lve}}, 6), Contains(lve) && Contains("index 7"));
}

}  // namespace LIPBENCH_UNITY_ID
