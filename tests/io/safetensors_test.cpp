// safetensors: files written per the published spec by tools/fixtures/safetensors_fixtures.py
// (struct + json, values from numpy), malformed headers, validation and the writer.
#include "io/safetensors.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "test_errors.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::io;
namespace fs = std::filesystem;

using test::read_json;
using test::slurp;

namespace {

std::string st_file(const std::string& name) { return test::fixture("safetensors/" + name); }

using test::Caught;
using test::catch_error;

}  // namespace

TEST_CASE("safetensors written per the spec are read with numpy's values", "[io][safetensors]") {
  const nlohmann::json e = read_json(st_file("good.json"));
  SafeTensors st = SafeTensors::open(st_file("good.safetensors"));
  CHECK(st.path() == st_file("good.safetensors"));
  CHECK(st.metadata() == e["metadata"].get<std::map<std::string, std::string>>());
  REQUIRE(e["tensors"].size() >= 10);  // one tensor per dtype at least (safetensors_fixtures.py)
  REQUIRE(st.tensors().size() == e["tensors"].size());
  for (const auto& [name, et] : e["tensors"].items()) {
    INFO(name);
    REQUIRE(st.contains(name));  // PyTorch-style dotted names
    const TensorView& t = st.at(name);
    CHECK(t.name == name);
    CHECK(t.dtype == et["dtype"].get<std::string>());
    CHECK(t.shape == et["shape"].get<std::vector<int64_t>>());
    std::vector<float> want;
    for (double x : et["values"]) want.push_back(static_cast<float>(x));
    CHECK(t.numel() == static_cast<int64_t>(want.size()));
    CHECK(t.nbytes == want.size() * TensorView::itemsize(t.dtype));
    std::vector<float> got = t.to_float();
    REQUIRE(got.size() == want.size());
    for (size_t i = 0; i < got.size(); ++i) {
      INFO("element " << i);
      CHECK(std::memcmp(&got[i], &want[i], sizeof(float)) == 0);  // bit-exact (incl. -0 and subnormals)
    }
  }
  // Zero-copy F32 (the header is padded to 8 bytes, so the data is aligned in the map).
  const TensorView& w = st.at("encoder.layers.0.weight");
  REQUIRE(w.f32() != nullptr);
  CHECK(w.f32()[4] == 123.456f);
  CHECK(st.at("encoder.layers.0.bias").f32() == nullptr);  // F16: no zero-copy view
  CHECK(st.at("scale").shape.empty());
  CHECK(st.at("scale").numel() == 1);
  CHECK(st.at("empty").numel() == 0);
}

TEST_CASE("F16 and BF16 infinities and NaN convert", "[io][safetensors]") {
  SafeTensors st = SafeTensors::open(st_file("specials.safetensors"));
  for (const char* n : {"h", "b"}) {
    INFO(n);
    auto v = st.at(n).to_float();
    REQUIRE(v.size() == 3);
    CHECK((std::isinf(v[0]) && v[0] > 0));
    CHECK((std::isinf(v[1]) && v[1] < 0));
    CHECK(std::isnan(v[2]));
  }
}

TEST_CASE("unaligned F32 data is copied, not viewed", "[io][safetensors]") {
  SafeTensors st = SafeTensors::open(st_file("unaligned.safetensors"));
  const TensorView& w = st.at("w");
  CHECK(reinterpret_cast<uintptr_t>(w.data) % 4 != 0);
  CHECK(w.f32() == nullptr);
  CHECK(w.to_float() == std::vector<float>{1.5f, -2.0f, 0.25f});
}

TEST_CASE("malformed safetensors files give FormatError naming the problem", "[io][safetensors]") {
  const nlohmann::json cases = read_json(st_file("bad.json"));
  REQUIRE(cases.size() >= 15);
  for (const auto& [name, msg] : cases.items()) {
    const std::string path = st_file("bad_" + name + ".safetensors");
    INFO(path);
    Caught c = catch_error([&] { SafeTensors::open(path); });
    CHECK(c.kind == "FormatError");
    CHECK_THAT(c.what, Catch::StartsWith(path + ": ") && Catch::Contains(msg.get<std::string>()));
  }
  Caught c = catch_error([] { SafeTensors::open(st_file("missing.safetensors")); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains("missing.safetensors"));
}

TEST_CASE("parse() rejects a header length beyond the buffer without reading it", "[io][safetensors]") {
  // 8-byte length claiming 2^63: must fail on the bound, not by reading or allocating.
  uint8_t buf[16] = {0, 0, 0, 0, 0, 0, 0, 0x80, '{', '}'};
  Caught c = catch_error([&] { SafeTensors::parse(nullptr, buf, sizeof buf, "mem"); });
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::StartsWith("mem: ") && Catch::Contains("exceeds the limit"));
}

TEST_CASE("validate() reports unknown, missing and mis-shaped tensors whisper-style", "[io][safetensors]") {
  SafeTensors st = SafeTensors::open(st_file("good.safetensors"));
  std::map<std::string, std::vector<int64_t>> expected;
  for (const auto& [n, t] : st.tensors()) expected[n] = t.shape;
  CHECK_NOTHROW(st.validate(expected));

  auto wrong = expected;
  wrong["encoder.layers.0.weight"] = {3, 2};
  Caught c = catch_error([&] { st.validate(wrong); });
  CHECK(c.kind == "FormatError");
  CHECK(c.what == st_file("good.safetensors") +
                      ": tensor 'encoder.layers.0.weight' has wrong shape: got [2, 3], expected [3, 2]");

  auto missing = expected;
  missing["encoder.layers.1.weight"] = {2, 3};
  c = catch_error([&] { st.validate(missing); });
  CHECK(c.kind == "FormatError");
  CHECK(c.what == st_file("good.safetensors") + ": tensor 'encoder.layers.1.weight' is missing");

  auto fewer = expected;
  fewer.erase("misc.u8");
  c = catch_error([&] { st.validate(fewer); });
  CHECK(c.kind == "FormatError");
  CHECK(c.what == st_file("good.safetensors") + ": unknown tensor 'misc.u8'");

  // First problem in name order: "decoder..." (missing) comes before "misc.u8" (unknown).
  auto both = fewer;
  both["decoder.extra"] = {1};
  c = catch_error([&] { st.validate(both); });
  CHECK_THAT(c.what, Catch::Contains("tensor 'decoder.extra' is missing"));

  c = catch_error([&] { st.at("nope"); });
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains("tensor 'nope' is missing"));
}

TEST_CASE("write_safetensors writes the spec's layout, read back and checked by bytes", "[io][safetensors]") {
  test::ScratchDir dir("safetensors");
  const std::string path = dir / "w.safetensors";
  std::vector<TensorToWrite> ts = {
      {"layer.1.weight", {2, 2}, {1.0f, -2.0f, 3.5f, 1e-20f}},
      {"layer.0.bias", {3}, {0.25f, 0.5f, -0.75f}},
      {"scalar", {}, {42.0f}},
      {"empty", {0, 4}, {}},
  };
  write_safetensors(path, ts, {{"format", "pt"}});
  const std::string bytes = slurp(path);
  REQUIRE(bytes.size() >= 8);
  uint64_t hlen = 0;
  for (int i = 7; i >= 0; --i) hlen = (hlen << 8) | static_cast<uint8_t>(bytes[static_cast<size_t>(i)]);
  CHECK(hlen % 8 == 0);  // data 8-byte aligned
  REQUIRE(8 + hlen <= bytes.size());
  const std::string header = bytes.substr(8, hlen);
  CHECK(header.front() == '{');
  CHECK(header.find("{\"__metadata__\":{\"format\":\"pt\"}") == 0);
  const auto h = nlohmann::json::parse(header);  // trailing spaces are valid JSON whitespace
  // sorted by name: empty(0) layer.0.bias(12) layer.1.weight(16) scalar(4)
  CHECK(h["empty"]["data_offsets"] == nlohmann::json::array({0, 0}));
  CHECK(h["layer.0.bias"]["data_offsets"] == nlohmann::json::array({0, 12}));
  CHECK(h["layer.1.weight"]["data_offsets"] == nlohmann::json::array({12, 28}));
  CHECK(h["scalar"]["data_offsets"] == nlohmann::json::array({28, 32}));
  CHECK(h["scalar"]["shape"] == nlohmann::json::array());
  CHECK(h["layer.1.weight"]["dtype"] == "F32");
  CHECK(bytes.size() == 8 + hlen + 32);
  float f;
  std::memcpy(&f, bytes.data() + 8 + hlen + 12 + 12, 4);
  CHECK(f == 1e-20f);

  SafeTensors st = SafeTensors::open(path);
  CHECK(st.metadata().at("format") == "pt");
  for (const auto& t : ts) {
    INFO(t.name);
    CHECK(st.at(t.name).shape == t.shape);
    CHECK(st.at(t.name).to_float() == t.data);
  }
  CHECK(st.at("layer.1.weight").f32() != nullptr);
  CHECK(fs::exists(path));
  CHECK(std::distance(fs::directory_iterator(dir.path), fs::directory_iterator{}) == 1);  // no temp left
}

TEST_CASE("write_safetensors rejects bad tensors and failed writes leave nothing", "[io][safetensors]") {
  test::ScratchDir dir("safetensors");
  Caught c = catch_error([&] { write_safetensors(dir / "a.safetensors", {{"w", {2, 3}, {1, 2, 3}}}); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains("tensor 'w' has 3 values but shape [2, 3]"));
  c = catch_error([&] { write_safetensors(dir / "a.safetensors", {{"w", {1}, {1}}, {"w", {1}, {2}}}); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains("twice"));
  c = catch_error([&] { write_safetensors(dir / "a.safetensors", {{"__metadata__", {1}, {1}}}); });
  CHECK(c.kind == "InputError");
  c = catch_error([&] { write_safetensors(dir / "no/such/dir/a.safetensors", {{"w", {1}, {1}}}); });
  CHECK(c.kind == "IOError");
  CHECK_THAT(c.what, Catch::Contains("no/such/dir/a.safetensors"));
  CHECK(fs::is_empty(dir.path));
}

}  // namespace LIPBENCH_UNITY_ID
