// HDF5 store: read against h5py-written files (tools/fixtures/h5_fixtures.py), write and check the
// result with h5py in a subprocess, malformed inputs and failed writes.
#include "io/h5store.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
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

std::string h5(const std::string& name) { return test::fixture("h5/" + name); }

using test::Caught;
using test::catch_error;

std::vector<std::string> dir_entries(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  return out;
}

/// Vertex value of the synthetic dataset written by the tests (the Python checker uses the same rule).
float synth_value(int seq, int64_t t, int64_t v, int c) {
  return static_cast<float>(seq) + static_cast<float>(t * 100 + v * 10 + c) / 64.0f;
}

Sequence synth_sequence(int seq, const std::string& subject, const std::string& sentence, int64_t T, int64_t V) {
  Sequence s;
  s.subject = subject;
  s.sentence = sentence;
  s.id = subject + "_" + sentence;
  s.fps = 60;
  std::vector<float> buf(static_cast<size_t>(T * V * 3));
  for (int64_t t = 0; t < T; ++t)
    for (int64_t v = 0; v < V; ++v)
      for (int c = 0; c < 3; ++c) buf[static_cast<size_t>((t * V + v) * 3 + c)] = synth_value(seq, t, v, c);
  s.vertices = VertexArray::from_vector(std::move(buf), T, V);
  return s;
}

Dataset synth_dataset() {
  const int64_t V = 700;
  Dataset d;
  d.layout = "faceformer";
  d.fps = 60;
  for (auto s : {synth_sequence(0, "subjA", "s1", 50, V), synth_sequence(1, "subjA", "s2", 3, V),
                 synth_sequence(2, "subjB", "s1", 10, V)})
    d.sequences.emplace(s.id, std::move(s));
  Sequence& b = d.sequences.at("subjB_s1");
  b.fps = 30;
  b.sample_rate = 16000;
  for (int i = 0; i < 100000; ++i) b.audio.push_back(static_cast<float>(i % 200 - 100) / 128.0f);
  for (const char* subj : {"subjA", "subjB"}) {
    Template t;
    t.subject = subj;
    t.vertices = V;
    for (int64_t i = 0; i < V * 3; ++i) t.positions.push_back(static_cast<float>(i) / 8.0f);
    d.templates.emplace(subj, t);
  }
  d.regions.emplace("lips", Region::from_indices("lips", {10, 5, 5, 699, 3}, "masks.pkl"));
  d.regions.emplace("face", Region::from_indices("face", {0, 1, 2}, "masks.pkl"));
  d.lip_pair = LipPair{10, 5};
  d.regions_source = "masks.pkl";
  d.faces = {{0, 1, 2}, {2, 3, 699}};
  d.splits["train"] = {"subjA_s1", "subjA_s2"};
  d.splits["test"] = {"subjB_s1"};
  return d;
}

void require_same(const Dataset& a, const Dataset& b) {
  REQUIRE(a.fps == b.fps);
  REQUIRE(a.sequences.size() == b.sequences.size());
  for (const auto& [id, s] : a.sequences) {
    INFO(id);
    REQUIRE(b.sequences.count(id) == 1);
    const Sequence& t = b.sequences.at(id);
    CHECK(s.subject == t.subject);
    CHECK(s.sentence == t.sentence);
    CHECK(s.fps == t.fps);
    REQUIRE(s.vertices.frames == t.vertices.frames);
    REQUIRE(s.vertices.vertices == t.vertices.vertices);
    CHECK(s.vertices.to_vector() == t.vertices.to_vector());
    CHECK(s.audio == t.audio);
    CHECK(s.sample_rate == t.sample_rate);
  }
  REQUIRE(a.templates.size() == b.templates.size());
  for (const auto& [k, t] : a.templates) {
    CHECK(t.vertices == b.templates.at(k).vertices);
    CHECK(t.positions == b.templates.at(k).positions);
  }
  REQUIRE(a.regions.size() == b.regions.size());
  for (const auto& [k, r] : a.regions) {
    CHECK(r.indices == b.regions.at(k).indices);
    CHECK(r.original_size == b.regions.at(k).original_size);
  }
  CHECK(a.regions_source == b.regions_source);
  REQUIRE(a.lip_pair.has_value() == b.lip_pair.has_value());
  if (a.lip_pair) {
    CHECK(a.lip_pair->upper == b.lip_pair->upper);
    CHECK(a.lip_pair->lower == b.lip_pair->lower);
  }
  CHECK(a.faces == b.faces);
  CHECK(a.splits == b.splits);
}

// Checks a store written by write_store(synth_dataset()) with h5py: layout, dtypes, chunking,
// filters, attributes and values (recomputed here from the same rule as synth_value).
const char* kCheckScript = R"PY(
import sys
import h5py
import numpy as np

def check(cond, msg):
    if not cond:
        print("FAIL:", msg, file=sys.stderr)
        sys.exit(1)

def s(x):
    return x.decode() if isinstance(x, bytes) else x

f = h5py.File(sys.argv[1], "r")
check(s(f.attrs["format"]) == "lipbench-store", "format")
check(int(f.attrs["format_version"]) == 1, "format_version")
check(s(f.attrs["source"]) == "unit-test source", "source")
check(s(f.attrs["creator"]).startswith("lipbench "), "creator")
check(s(f.attrs["layout"]) == "faceformer", "layout")
check(float(f.attrs["fps"]) == 60.0, "root fps")
V = 700
for seq, (subj, sen, T, fps) in enumerate([("subjA", "s1", 50, 60.0), ("subjA", "s2", 3, 60.0),
                                           ("subjB", "s1", 10, 30.0)]):
    g = f[f"sequences/{subj}/{sen}"]
    ds = g["vertices"]
    name = ds.name
    check(ds.dtype == np.float32, name + " dtype " + str(ds.dtype))
    check(ds.shape == (T, V, 3), name + " shape " + str(ds.shape))
    check(ds.chunks is not None and ds.chunks[1:] == (V, 3), name + " chunks " + str(ds.chunks))
    k = ds.chunks[0]
    check(k * V * 12 <= 256 * 1024 and (k == T or (k + 1) * V * 12 > 256 * 1024), name + " chunk frames " + str(k))
    check(ds.compression == "gzip", name + " compression " + str(ds.compression))
    check(ds.shuffle, name + " shuffle")
    t, v, c = np.meshgrid(np.arange(T), np.arange(V), np.arange(3), indexing="ij")
    want = (seq + (t * 100 + v * 10 + c) / 64.0).astype(np.float32)
    check(np.array_equal(ds[()], want), name + " values")
    check(float(g.attrs["fps"]) == fps, name + " fps")
    if subj == "subjB":
        a = g["audio"]
        check(a.dtype == np.float32 and a.shape == (100000,), "audio dtype/shape")
        check(a.compression == "gzip", "audio compression")
        want_a = ((np.arange(100000) % 200 - 100) / 128.0).astype(np.float32)
        check(np.array_equal(a[()], want_a), "audio values")
        check(int(g.attrs["sample_rate"]) == 16000, "sample_rate")
    else:
        check("audio" not in g and "sample_rate" not in g.attrs, "no audio on " + name)
for subj in ["subjA", "subjB"]:
    t = f["templates/" + subj]
    check(t.dtype == np.float32 and t.shape == (V, 3), "template shape")
    check(np.array_equal(t[()].ravel(), (np.arange(V * 3) / 8.0).astype(np.float32)), "template values")
lips = f["regions/lips"]
check(lips.dtype == np.int32 and list(lips[()]) == [3, 5, 10, 699], "lips " + str(lips[()]))
check(int(lips.attrs["original_size"]) == 5, "lips original_size")
check(list(f["regions/face"][()]) == [0, 1, 2] and int(f["regions/face"].attrs["original_size"]) == 3, "face")
check(list(f["regions"].attrs["lip_pair"]) == [10, 5] and f["regions"].attrs["lip_pair"].dtype == np.int32, "lip_pair")
check(s(f["regions"].attrs["source"]) == "masks.pkl", "regions source")
faces = f["mesh/faces"]
check(faces.dtype == np.int32 and faces[()].tolist() == [[0, 1, 2], [2, 3, 699]], "faces")
check(h5py.check_string_dtype(f["splits/train"].dtype) is not None, "splits are strings")
check(h5py.check_string_dtype(f["splits/train"].dtype).encoding == "utf-8", "splits are utf-8")
check(sorted(s(x) for x in f["splits/train"][()]) == ["subjA_s1", "subjA_s2"], "train split")
check([s(x) for x in f["splits/test"][()]] == ["subjB_s1"], "test split")
print("ok")
)PY";

}  // namespace

TEST_CASE("read_store reads an h5py-written store", "[io][h5]") {
  const nlohmann::json e = read_json(h5("store.json"));
  Dataset d = read_store(h5("store.h5"));
  CHECK(d.path == h5("store.h5"));
  CHECK(d.layout == "h5");
  CHECK(d.fps == e["fps"].get<double>());
  // The loops below check what store.json lists; an empty list would check nothing.
  REQUIRE(!e["sequences"].empty());
  REQUIRE(!e["templates"].empty());
  REQUIRE(!e["regions"].empty());
  REQUIRE(!e["splits"].empty());
  REQUIRE(d.sequences.size() == e["sequences"].size());
  for (const auto& [id, es] : e["sequences"].items()) {
    INFO(id);
    REQUIRE(d.sequences.count(id) == 1);
    const Sequence& s = d.sequences.at(id);
    CHECK(s.id == id);
    CHECK(s.subject == es["subject"].get<std::string>());
    CHECK(s.sentence == es["sentence"].get<std::string>());
    CHECK(s.fps == es["fps"].get<double>());
    CHECK(s.source == h5("store.h5"));
    auto shape = es["shape"].get<std::vector<int64_t>>();
    REQUIRE(s.vertices.frames == shape[0]);
    REQUIRE(s.vertices.vertices == shape[1]);
    CHECK(s.vertices.frame_stride == 3 * shape[1]);
    CHECK(s.vertices.owner != nullptr);
    std::vector<float> want;
    for (double x : es["vertices"]) want.push_back(static_cast<float>(x));
    CHECK(s.vertices.to_vector() == want);
    if (es.contains("audio")) {
      std::vector<float> wa;
      for (double x : es["audio"]) wa.push_back(static_cast<float>(x));
      CHECK(s.audio == wa);
      CHECK(s.sample_rate == es["sample_rate"].get<int>());
    } else {
      CHECK(s.audio.empty());
      CHECK(s.sample_rate == 0);
    }
  }
  REQUIRE(d.templates.size() == e["templates"].size());
  for (const auto& [subj, et] : e["templates"].items()) {
    const Template& t = d.templates.at(subj);
    CHECK(t.subject == subj);
    CHECK(t.vertices * 3 == static_cast<int64_t>(et.size()));
    std::vector<float> want;
    for (double x : et) want.push_back(static_cast<float>(x));
    CHECK(t.positions == want);
  }
  REQUIRE(d.regions.size() == e["regions"].size());
  for (const auto& [name, er] : e["regions"].items()) {
    const Region& r = d.regions.at(name);
    CHECK(r.name == name);
    CHECK(r.indices == er["indices"].get<std::vector<int32_t>>());
    CHECK(r.original_size == er["original_size"].get<int64_t>());
    CHECK(r.source == "FLAME_masks.pkl");
  }
  CHECK(d.regions.at("lips").deduplicated());
  CHECK(d.regions_source == e["regions_source"].get<std::string>());
  REQUIRE(d.lip_pair.has_value());
  CHECK(d.lip_pair->upper == e["lip_pair"][0].get<int>());
  CHECK(d.lip_pair->lower == e["lip_pair"][1].get<int>());
  REQUIRE(d.faces.size() == e["faces"].size());
  for (size_t i = 0; i < d.faces.size(); ++i)
    for (int k = 0; k < 3; ++k) CHECK(d.faces[i][static_cast<size_t>(k)] == e["faces"][i][static_cast<size_t>(k)].get<int>());
  REQUIRE(d.splits.size() == e["splits"].size());  // includes a fixed-length ('S') string split
  for (const auto& [name, ids] : e["splits"].items()) {
    auto v = ids.get<std::vector<std::string>>();
    CHECK(d.splits.at(name) == std::set<std::string>(v.begin(), v.end()));
  }
}

TEST_CASE("store is read per sequence", "[io][h5]") {
  const nlohmann::json e = read_json(h5("store.json"));
  std::vector<std::string> want;
  for (const auto& [id, es] : e["sequences"].items()) want.push_back(id);
  std::sort(want.begin(), want.end());
  REQUIRE(!want.empty());
  CHECK(store_sequence_ids(h5("store.h5")) == want);
  const Dataset all = read_store(h5("store.h5"));
  for (const std::string& id : want) {
    Sequence s = read_store_sequence(h5("store.h5"), id);
    CHECK(s.id == id);
    CHECK(s.fps == all.sequences.at(id).fps);
    CHECK(s.vertices.to_vector() == all.sequences.at(id).vertices.to_vector());
    CHECK(s.audio == all.sequences.at(id).audio);
  }
  Caught c = catch_error([] { read_store_sequence(h5("store.h5"), "subjB_sentence99"); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains(h5("store.h5")) && Catch::Contains("subjB_sentence99"));
  // checks apply per sequence too
  c = catch_error([] { read_store_sequence(h5("nan_frame.h5"), "FaceTalk_170731_00024_TA_sentence02"); });
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains("frame 3"));
  c = catch_error([] { read_store_sequence(h5("v_mismatch.h5"), "subjB_sentence02"); });
  CHECK(c.kind == "FormatError");
  CHECK_THAT(c.what, Catch::Contains("/sequences/subjB/sentence02/vertices"));
}

TEST_CASE("is_store tells lipbench stores from other files", "[io][h5]") {
  CHECK(is_store(h5("store.h5")));
  CHECK(is_store(h5("nan_frame.h5")));  // a store, even if a malformed one
  CHECK_FALSE(is_store(h5("not_store.h5")));
  CHECK_FALSE(is_store(h5("wrong_format.h5")));
  CHECK_FALSE(is_store(h5("garbage.h5")));
  CHECK_FALSE(is_store(h5("truncated.h5")));
  CHECK_FALSE(is_store(h5("store.json")));
  CHECK_FALSE(is_store(h5("does_not_exist.h5")));
  CHECK_FALSE(is_store(test::fixture("h5")));  // a folder
}

TEST_CASE("malformed and foreign files give specific errors", "[io][h5]") {
  struct Case {
    const char* file;
    const char* kind;
    std::vector<std::string> contains;
  };
  const std::vector<Case> cases = {
      {"not_store.h5", "InputError", {"not a lipbench store", "format"}},
      {"wrong_format.h5", "InputError", {"not a lipbench store", "something-else"}},
      {"future_version.h5", "FormatError", {"format_version 2"}},
      {"wrong_rank.h5", "FormatError", {"/sequences/FaceTalk_170731_00024_TA/sentence01/vertices", "3-D", "(5, 18)"}},
      {"int_vertices.h5", "FormatError", {"/sequences/FaceTalk_170731_00024_TA/sentence01/vertices", "float"}},
      {"v_mismatch.h5", "FormatError", {"/sequences/subjB/sentence02/vertices", "7 vertices", "/templates/subjB has 6"}},
      {"nan_frame.h5", "FormatError", {"/sequences/FaceTalk_170731_00024_TA/sentence02/vertices", "NaN", "frame 3", "vertex 2"}},
      {"inf_template.h5", "FormatError", {"/templates/subjB", "Inf at vertex 4"}},
      {"lying_shape.h5", "FormatError", {"/sequences/FaceTalk_170731_00024_TA/sentence01/vertices", "(100000000, 6, 3)", "stores only"}},
      {"garbage.h5", "InputError", {"not an HDF5 file"}},
      {"truncated.h5", "FormatError", {"cannot open HDF5 file", "truncated"}},
  };
  for (const Case& k : cases) {
    INFO(k.file);
    Caught c = catch_error([&] { read_store(h5(k.file)); });
    CHECK(c.kind == k.kind);
    CHECK_THAT(c.what, Catch::StartsWith(h5(k.file) + ": "));
    for (const auto& s : k.contains) CHECK_THAT(c.what, Catch::Contains(s));
  }
  Caught c = catch_error([] { read_store(h5("missing.h5")); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains("missing.h5") && Catch::Contains("no such file"));
  c = catch_error([] { store_sequence_ids(h5("not_store.h5")); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains("not a lipbench store"));
}

TEST_CASE("write_store output is the documented layout, checked by h5py", "[io][h5]") {
  test::ScratchDir dir("h5store");
  const Dataset d = synth_dataset();
  StoreWriteOptions opt;
  opt.source = "unit-test source";
  write_store(dir / "out.h5", d, opt);
  REQUIRE(dir_entries(dir.path.string()) == std::vector<std::string>{"out.h5"});  // no temp left
  {
    std::ofstream py(dir / "check.py");
    py << kCheckScript;
  }
  test::RunResult r = test::run(std::string(LIPBENCH_PYTHON) + " " + (dir / "check.py") + " " + (dir / "out.h5"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("ok"));

  SECTION("and read back unchanged") {
    CHECK(is_store(dir / "out.h5"));
    Dataset back = read_store(dir / "out.h5");
    CHECK(back.layout == "h5");
    require_same(d, back);
    CHECK(back.regions.at("lips").original_size == 5);
    CHECK(back.regions.at("lips").source == "masks.pkl");
  }
  SECTION("h5_summary describes it") {
    nlohmann::json s = h5_summary(dir / "out.h5");
    CHECK(s["type"] == "group");
    CHECK(s["attributes"]["format"] == "lipbench-store");
    CHECK(s["attributes"]["format_version"] == 1);
    const auto& v = s["members"]["sequences"]["members"]["subjA"]["members"]["s2"]["members"]["vertices"];
    CHECK(v["type"] == "dataset");
    CHECK(v["dtype"] == "float32");
    CHECK(v["shape"] == nlohmann::json::array({3, 700, 3}));
    CHECK(v["chunks"] == nlohmann::json::array({3, 700, 3}));
    CHECK(v["filters"] == nlohmann::json::array({"shuffle", "gzip"}));
    CHECK(s["members"]["sequences"]["members"]["subjB"]["members"]["s1"]["attributes"]["sample_rate"] == 16000);
    CHECK(s["members"]["regions"]["attributes"]["lip_pair"] == nlohmann::json::array({10, 5}));
    CHECK(s["members"]["splits"]["members"]["train"]["dtype"] == "string");
  }
}

TEST_CASE("an h5py store survives read_store → write_store → read_store", "[io][h5]") {
  test::ScratchDir dir("h5store");
  Dataset a = read_store(h5("store.h5"));
  StoreWriteOptions copy_opt;
  copy_opt.source = "copy";
  copy_opt.compression = 0;
  write_store(dir / "copy.h5", a, copy_opt);
  Dataset b = read_store(dir / "copy.h5");
  require_same(a, b);
  nlohmann::json s = h5_summary(dir / "copy.h5");
  CHECK(s["members"]["sequences"]["members"]["subjB"]["members"]["sentence01"]["members"]["vertices"]["filters"] ==
        nlohmann::json::array());
}

TEST_CASE("write_store writes a strided view frame by frame", "[io][h5]") {
  test::ScratchDir dir("h5store");
  Sequence full = synth_sequence(0, "subj", "sen", 9, 4);
  Dataset d;
  d.fps = 30;
  Sequence half = full;
  half.vertices = full.vertices.every(2);  // frames 0, 2, 4, 6, 8
  half.fps = 30;
  d.sequences.emplace(half.id, half);
  write_store(dir / "half.h5", d);
  Dataset back = read_store(dir / "half.h5");
  const VertexArray& v = back.sequences.at("subj_sen").vertices;
  REQUIRE(v.frames == 5);
  for (int64_t t = 0; t < 5; ++t)
    for (int64_t k = 0; k < 4; ++k)
      for (int c = 0; c < 3; ++c) CHECK(v.frame(t)[k * 3 + c] == synth_value(0, 2 * t, k, c));
}

TEST_CASE("a failed write leaves nothing behind", "[io][h5]") {
  test::ScratchDir dir("h5store");
  const Dataset d = synth_dataset();

  Caught c = catch_error([&] { write_store(dir / "no/such/folder/out.h5", d); });
  CHECK(c.kind == "IOError");
  CHECK_THAT(c.what, Catch::Contains("no/such/folder/out.h5") && Catch::Contains("cannot create"));

  { std::ofstream(dir / "plain_file") << "x"; }
  c = catch_error([&] { write_store(dir / "plain_file/out.h5", d); });
  CHECK(c.kind == "IOError");
  CHECK(dir_entries(dir.path.string()) == std::vector<std::string>{"plain_file"});

  if (::geteuid() != 0) {  // root may write into read-only folders
    fs::create_directory(dir / "ro");
    ::chmod((dir / "ro").c_str(), 0555);
    c = catch_error([&] { write_store(dir / "ro/out.h5", d); });
    CHECK(c.kind == "IOError");
    CHECK(dir_entries(dir / "ro").empty());
    ::chmod((dir / "ro").c_str(), 0755);
  }

  // A dataset that cannot be stored fails before anything is created, and an existing file stays.
  write_store(dir / "keep.h5", d);
  const auto size = fs::file_size(dir / "keep.h5");
  Dataset bad = d;
  bad.sequences.at("subjA_s1").subject = "";
  c = catch_error([&] { write_store(dir / "keep.h5", bad); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains("subjA_s1"));
  Dataset bad_v = d;
  bad_v.templates.at("subjB").vertices = 5;
  bad_v.templates.at("subjB").positions.resize(15);
  c = catch_error([&] { write_store(dir / "keep.h5", bad_v); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains("template"));
  CHECK(fs::file_size(dir / "keep.h5") == size);
  CHECK(read_store(dir / "keep.h5").sequences.size() == 3);
  std::vector<std::string> left = dir_entries(dir.path.string());
  std::sort(left.begin(), left.end());
  CHECK(left == std::vector<std::string>{"keep.h5", "plain_file"});
}

TEST_CASE("h5_summary works on any HDF5 file", "[io][h5]") {
  nlohmann::json s = h5_summary(h5("not_store.h5"));
  CHECK(s["attributes"]["creator"] == "someone else");
  CHECK(s["members"]["data"]["shape"] == nlohmann::json::array({10}));
  CHECK(s["members"]["data"]["dtype"] == "float32");
  CHECK_FALSE(s["members"]["data"].contains("chunks"));
  nlohmann::json st = h5_summary(h5("store.h5"));
  CHECK(st["members"]["splits"]["members"]["val"]["dtype"] == "string16");
  CHECK(st["members"]["sequences"]["members"]["subjB"]["members"]["sentence01"]["attributes"]["fps"] == 30.0);
  Caught c = catch_error([] { h5_summary(h5("garbage.h5")); });
  CHECK(c.kind == "InputError");
  CHECK_THAT(c.what, Catch::Contains("not an HDF5 file"));
}

}  // namespace LIPBENCH_UNITY_ID
