// .npy reading, mapping, vertex loading and writing, against files written by numpy
// (tools/fixtures/npy_fixtures.py) and numpy's own view of them (npy/expected.json).
#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "core/error.hpp"
#include "io/mapped_file.hpp"
#include "io/npy.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::io;
using Catch::Contains;

namespace {

std::string fx(const std::string& name) { return test::fixture("npy/" + name); }

const nlohmann::json& expected() {
  static const nlohmann::json j = [] {
    std::ifstream f(fx("expected.json"));
    REQUIRE(f.good());
    return nlohmann::json::parse(f);
  }();
  return j;
}

/// True when `p` lies inside a memory mapping of `file` (read from /proc/self/maps).
bool inside_mapping_of(const void* p, const std::string& file) {
  const std::string want = std::filesystem::canonical(file).string();
  std::ifstream maps("/proc/self/maps");
  std::string line;
  const auto addr = reinterpret_cast<uintptr_t>(p);
  while (std::getline(maps, line)) {
    std::istringstream ls(line);
    std::string range, perms, off, dev, inode;
    ls >> range >> perms >> off >> dev >> inode;
    std::string path;
    std::getline(ls, path);
    path.erase(0, path.find_first_not_of(' '));
    const size_t dash = range.find('-');
    const uintptr_t lo = std::stoull(range.substr(0, dash), nullptr, 16);
    const uintptr_t hi = std::stoull(range.substr(dash + 1), nullptr, 16);
    if (addr >= lo && addr < hi && path == want) return true;
  }
  return false;
}

/// Compares an array element by element with numpy's view recorded under `key`.
void check_against_numpy(const NdArray& a, const std::string& key) {
  INFO("fixture " << key);
  REQUIRE(expected().contains(key));
  const auto& e = expected()[key];
  CHECK(a.shape == e["shape"].get<std::vector<int64_t>>());
  CHECK(a.dtype.descr() == e["descr"].get<std::string>());
  if (e.contains("fortran")) CHECK(a.fortran_order == e["fortran"].get<bool>());
  const auto values = e["values"].get<std::vector<double>>();
  const auto values32 = e["values_f32"].get<std::vector<double>>();
  REQUIRE(static_cast<size_t>(a.size()) == values.size());
  const std::vector<double> d = a.to_double();
  const std::vector<float> f = a.to_float();
  REQUIRE(d.size() == values.size());
  REQUIRE(f.size() == values.size());
  for (size_t i = 0; i < values.size(); ++i) {
    INFO("element " << i);
    CHECK(d[i] == values[i]);
    CHECK(std::signbit(d[i]) == std::signbit(values[i]));  // -0.0 survives
    CHECK(f[i] == static_cast<float>(values32[i]));
  }
  if (e.contains("ints")) {
    if (e["int64_ok"].get<bool>()) {
      const auto ints = e["ints"].get<std::vector<int64_t>>();
      CHECK(a.to_int64() == ints);
    } else {
      CHECK_THROWS_WITH(a.to_int64(), Contains("does not fit in int64"));
    }
  } else {
    CHECK_THROWS_AS(a.to_int64(), FormatError);
  }
}

std::vector<std::string> valid_npy_fixtures() {
  std::vector<std::string> names;
  for (auto it = expected().begin(); it != expected().end(); ++it)
    if (it.key().find(':') == std::string::npos) names.push_back(it.key());
  return names;
}

std::string header_file(const std::string& dict, const std::string& data, int major = 1) {
  std::string s = "\x93NUMPY";
  s += static_cast<char>(major);
  s += '\0';
  const size_t n = dict.size();
  s += static_cast<char>(n & 0xff);
  s += static_cast<char>((n >> 8) & 0xff);
  if (major > 1) s += std::string("\0\0", 2);
  return s + dict + data;
}

NpyHeader parse_mem(const std::string& bytes) {
  return parse_npy_header(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), "mem.npy");
}

long status_kb(const char* field) {
  std::ifstream f("/proc/self/status");
  std::string line;
  const std::string key = std::string(field) + ":";
  while (std::getline(f, line))
    if (line.rfind(key, 0) == 0) return std::stol(line.substr(key.size()));
  return -1;
}

}  // namespace

TEST_CASE("read_npy and map_npy agree with numpy on every fixture", "[npy]") {
  const auto names = valid_npy_fixtures();
  // 21 dtype/endianness combinations × C/Fortran, plus shapes, versions, spellings and vertices.
  size_t dtype_files = 0;
  for (const auto& n : names) dtype_files += n.rfind("d_", 0) == 0 ? 1 : 0;
  CHECK(dtype_files == 42);
  REQUIRE(names.size() > 60);
  for (const auto& name : names) {
    check_against_numpy(read_npy(fx(name)), name);
    const NdArray m = map_npy(fx(name));
    check_against_numpy(m, name);
    if (m.nbytes > 0) {
      INFO(name);
      CHECK(inside_mapping_of(m.bytes, fx(name)));
      CHECK(inside_mapping_of(m.bytes + m.nbytes - 1, fx(name)));
    }
  }
}

TEST_CASE("npy versions 1.0, 2.0 and 3.0 as numpy writes them", "[npy]") {
  for (int v = 1; v <= 3; ++v) {
    const std::string p = fx("version_" + std::to_string(v) + ".npy");
    auto m = MappedFile::open(p);
    NpyHeader h = parse_npy_header(m->data(), m->size(), p);
    CHECK(h.version_major == v);
    CHECK(h.data_offset % 64 == 0);  // numpy aligns the data to 64 bytes
    CHECK(h.shape == std::vector<int64_t>{2, 3});
    CHECK(h.dtype.descr() == "<f4");
    CHECK_FALSE(h.fortran_order);
  }
}

TEST_CASE("is_c_float32 only for little-endian float32 in C order", "[npy]") {
  CHECK(map_npy(fx("d_f4_le_c.npy")).is_c_float32());
  CHECK(map_npy(fx("shape_3d_c.npy")).is_c_float32());
  CHECK_FALSE(map_npy(fx("d_f4_le_f.npy")).is_c_float32());  // Fortran 3×4
  CHECK_FALSE(map_npy(fx("d_f4_be_c.npy")).is_c_float32());
  CHECK_FALSE(map_npy(fx("d_f8_le_c.npy")).is_c_float32());
  CHECK_FALSE(map_npy(fx("d_i4_le_c.npy")).is_c_float32());
  CHECK_FALSE(map_npy(fx("hdr_unaligned.npy")).is_c_float32());  // data offset 71
  // A zero-copy view reads the right numbers.
  const NdArray a = map_npy(fx("d_f4_le_c.npy"));
  const auto& v = expected()["d_f4_le_c.npy"]["values_f32"];
  const float* f = reinterpret_cast<const float*>(a.bytes);
  for (size_t i = 0; i < 12; ++i) CHECK(f[i] == static_cast<float>(v[i].get<double>()));
}

TEST_CASE("the map_npy overload over a caller's MappedFile", "[npy]") {
  auto m = MappedFile::open(fx("shape_3d_c.npy"));
  const NdArray a = map_npy(m);
  CHECK(a.bytes >= m->data());
  CHECK(a.bytes + a.nbytes == m->data() + m->size());
  check_against_numpy(a, "shape_3d_c.npy");
}

TEST_CASE("malformed npy files are FormatErrors naming the file and the problem", "[npy]") {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"trunc_data.npy", "npy data is truncated: shape (10, 4) of <f4 needs 160 bytes, the file has 155"},
      {"trunc_header.npy", "npy header is truncated"},
      {"bad_magic.npy", "bad magic"},
      {"bad_version.npy", "unsupported npy format version 4.0"},
      {"extra_bytes.npy", "3 unexpected bytes after the data"},
      {"empty.npy", "empty file"},
      {"hlen_beyond.npy", "header length 60000 extends beyond the end of the file (200 bytes)"},
      {"hlen_huge.npy", "exceeds the limit of 65536 bytes"},
      {"lying_shape.npy", "needs 8000000000000000000 bytes, the file has 64"},
      {"petabyte.npy", "needs 1000000000000000 bytes, the file has 64"},
      {"overflow_shape.npy", "too large (size overflows)"},
      {"object.npy", "object arrays (pickled Python objects) are not supported"},
      {"structured.npy", "structured dtype"},
      {"structured_v3.npy", "structured dtype"},
      {"unicode_str.npy", "string arrays are not supported"},
      {"bytes_str.npy", "string arrays are not supported"},
      {"complex.npy", "complex arrays are not supported"},
      {"datetime.npy", "datetime arrays are not supported"},
      {"garbage.npy", "bad magic"},
      {"hdr_extra_key.npy", "unexpected key 'extra'"},
      {"hdr_missing_key.npy", "missing key 'fortran_order'"},
      {"hdr_shape_int.npy", "'shape' must be a tuple of integers"},
      {"hdr_shape_list.npy", "'shape' must be a tuple of integers"},
      {"hdr_fortran_int.npy", "'fortran_order' must be True or False"},
      {"hdr_unterminated.npy", "malformed npy header"},
      {"hdr_float_dim.npy", "a float where an integer is expected"},
      {"hdr_after_dict.npy", "unexpected text after the dict"},
      {"hdr_two_values.npy", "expected ',' or '}'"},
      {"hdr_not_dict.npy", "not a dict"},
      {"hdr_call.npy", "unknown name 'eval'"},
      {"hdr_bad_descr.npy", "dtype '<q9'"},
      {"hdr_empty.npy", "unexpected end of header"},
      {"hdr_nul.npy", "unexpected byte 0x00"},
      {"hdr_nul_after.npy", "unexpected text after the dict"},
      {"hdr_negative.npy", "negative dimension -6"},
  };
  for (const auto& [name, problem] : cases) {
    const std::string p = fx(name);
    INFO(name);
    CHECK_THROWS_AS(read_npy(p), FormatError);
    CHECK_THROWS_WITH(read_npy(p), Contains(p + ": ") && Contains(problem));
    CHECK_THROWS_WITH(map_npy(p), Contains(p + ": ") && Contains(problem));
    CHECK_THROWS_WITH(load_vertices_npy(p), Contains(p + ": ") && Contains(problem));
  }
}

TEST_CASE("missing npy file is an InputError naming it", "[npy]") {
  const std::string p = fx("does_not_exist.npy");
  CHECK_THROWS_AS(read_npy(p), InputError);
  CHECK_THROWS_WITH(read_npy(p), Contains(p) && Contains("cannot open"));
  CHECK_THROWS_WITH(map_npy(p), Contains(p));
  CHECK_THROWS_WITH(load_vertices_npy(p), Contains(p));
}

TEST_CASE("header dict parsing: legal spellings (hand-worked)", "[npy]") {
  const std::string f4x3(12, '\0');
  SECTION("scalar ()") {
    auto h = parse_mem(header_file("{'descr': '<f8', 'fortran_order': False, 'shape': ()}", std::string(8, '\0')));
    CHECK(h.shape.empty());
    CHECK(h.dtype.descr() == "<f8");
  }
  SECTION("1-tuple with spaces before the comma") {
    auto h = parse_mem(header_file("{'descr':'<f4','fortran_order':True,'shape':( 3 , )}", f4x3));
    CHECK(h.shape == std::vector<int64_t>{3});
    CHECK(h.fortran_order);
  }
  SECTION("byte order omitted, mixed quotes, keys reordered, trailing comma") {
    auto h = parse_mem(header_file("{\"descr\": \"f4\", 'shape': (3,), \"fortran_order\": False,}", f4x3));
    CHECK(h.dtype.descr() == "<f4");
  }
  SECTION("a zero dimension makes an empty array whatever the others are") {
    auto h = parse_mem(
        header_file("{'descr': '<f8', 'fortran_order': False, 'shape': (4611686018427387904, 0, 99), }", ""));
    CHECK(h.shape == std::vector<int64_t>{4611686018427387904LL, 0, 99});
  }
  SECTION("Python 2 longs only in versions 1 and 2") {
    CHECK(parse_mem(header_file("{'descr': '<f4', 'fortran_order': False, 'shape': (3L,)}", f4x3)).shape[0] == 3);
    CHECK_THROWS_WITH(parse_mem(header_file("{'descr': '<f4', 'fortran_order': False, 'shape': (3L,)}", f4x3, 3)),
                      Contains("malformed number"));
  }
}

TEST_CASE("header dict parsing: garbage is refused (hand-worked)", "[npy]") {
  const std::string d(12, '\0');
  auto bad = [&](const std::string& dict, const std::string& problem) {
    INFO(dict);
    CHECK_THROWS_AS(parse_mem(header_file(dict, d)), FormatError);
    CHECK_THROWS_WITH(parse_mem(header_file(dict, d)), Contains("mem.npy: ") && Contains(problem));
  };
  bad("{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (3,)}", "key 'descr' appears twice");
  bad("{'descr': '<f4', 'fortran_order': False, 'shape': (3,,)}", "unexpected character ','");
  bad("{'descr': '<f4', 'fortran_order': False, 'shape': (,)}", "unexpected character ','");
  bad("{'descr': '<f4' 'fortran_order': False, 'shape': (3,)}", "expected ',' or '}'");
  bad("{'descr' '<f4', 'fortran_order': False, 'shape': (3,)}", "expected ':'");
  bad("{'descr': '<f4', 'fortran_order': False, 'shape': (03,)}", "leading zeros");
  bad("{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999,)}", "integer too large");
  bad("{'descr': '<f4', 'fortran_order': false, 'shape': (3,)}", "unknown name 'false'");
  bad("{'descr': '<f4', 'fortran_order': None, 'shape': (3,)}", "'fortran_order' must be True or False");
  bad("{'descr': ('<f4', (2,)), 'fortran_order': False, 'shape': (3,)}", "'descr' is not a dtype string");
  bad("{1: '<f4', 'fortran_order': False, 'shape': (3,)}", "a key is not a string");
  bad("{'descr': '<f4', 'fortran_order': False, 'shape': (3,)", "expected ',' or '}'");
  bad("{'descr': '<f4', 'fortran_order': False, 'shape': (True,)}", "'shape' must be a tuple of integers");
  bad("{'descr': '<f4', 'fortran_order': False, 'shape': " + std::string(40, '(') + std::string(40, ')') + "}",
      "nesting too deep");
  bad("{'descr': '<f4', 'fortran_order': False, 'shape': (3,)}}", "unexpected text after the dict");
  bad("{'descr': '<f4\n', 'fortran_order': False, 'shape': (3,)}", "newline inside a string");
  // Regular expressions would find a plausible shape in this one; a parser sees a bad key.
  bad("{'descr': '<f4', 'fortran_order': False, 'shape': (3,), \"'shape': (1,)\": 0}", "unexpected key");
}

TEST_CASE("every prefix of a valid npy file and random corruptions fail cleanly", "[npy]") {
  std::ifstream in(fx("d_f8_be_f.npy"), std::ios::binary);
  const std::string good((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  REQUIRE(good.size() > 96 + 64);
  const size_t header = good.size() - 96;  // 3×4 float64 after it
  for (size_t n = 0; n < good.size(); ++n) {
    INFO("prefix " << n);
    CHECK_THROWS_AS(parse_mem(good.substr(0, n)), FormatError);
  }
  std::mt19937 rng(12345);
  int ok = 0, refused = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string b = good;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < flips; ++k) b[rng() % header] = static_cast<char>(rng() % 256);  // header bytes only
    try {
      NpyHeader h = parse_mem(b);
      auto nb = shape_nbytes(h.shape, h.dtype.itemsize);
      REQUIRE(nb.has_value());
      CHECK(*nb + h.data_offset == b.size());  // accepted only when consistent
      ++ok;
    } catch (const FormatError&) {
      ++refused;
    }
  }
  CHECK(refused > 1000);
  CHECK(ok + refused == 3000);
}

TEST_CASE("DType::parse accepts numeric descrs and names what it refuses", "[npy]") {
  CHECK(DType::parse("<f4", "x").descr() == "<f4");
  CHECK(DType::parse(">f8", "x").descr() == ">f8");
  CHECK(DType::parse("=i2", "x").descr() == "<i2");
  CHECK(DType::parse("u1", "x").descr() == "|u1");
  CHECK(DType::parse("<b1", "x").descr() == "|b1");
  CHECK(DType::parse(">f2", "x").needs_swap());
  CHECK_FALSE(DType::parse(">u1", "x").needs_swap());
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"|O", "object"}, {"<U5", "string"}, {"|S3", "string"}, {"|V8", "structured"}, {"<c8", "complex"},
      {"<M8[D]", "datetime"}, {"<f3", "unsupported item size 3"}, {"<i16", "unsupported item size 16"},
      {"", "empty"}, {"<", "no type code"}, {"<f", "bad item size"}, {"<f4x", "bad item size"}, {"<q8", "unknown type code"},
  };
  for (const auto& [d, why] : bad) {
    INFO(d);
    CHECK_THROWS_AS(DType::parse(d, "file.npy"), FormatError);
    CHECK_THROWS_WITH(DType::parse(d, "file.npy"), Contains("file.npy: ") && Contains(why));
  }
}

TEST_CASE("NdArray conversions check that bytes match the shape", "[npy]") {
  const float v[3] = {1, 2, 3};
  NdArray a = NdArray::from_bytes(DType{'<', 'f', 4}, {3}, false, v, sizeof v, "arr");
  CHECK(a.to_float() == std::vector<float>{1, 2, 3});
  a.shape = {4};
  CHECK_THROWS_WITH(a.to_float(), Contains("arr: ") && Contains("needs 16 bytes, has 12"));
  a.shape = {-1};
  CHECK_THROWS_AS(a.to_double(), FormatError);
  CHECK(format_shape({}) == "()");
  CHECK(format_shape({3}) == "(3,)");
  CHECK(format_shape({2, 3}) == "(2, 3)");
  CHECK_FALSE(shape_nbytes({int64_t{1} << 62, 4}, 8).has_value());
  CHECK(shape_nbytes({int64_t{1} << 62, 0}, 8) == size_t{0});
  CHECK(shape_nbytes({}, 8) == size_t{8});
}

// ---- load_vertices_npy ----

namespace {
void check_vertices(const VertexArray& v, const std::string& key) {
  INFO(key);
  const auto& e = expected()[key];
  const auto vals = e["values_f32"].get<std::vector<double>>();
  REQUIRE(v.frames == 5);
  REQUIRE(v.vertices == 4);
  REQUIRE(v.frame_stride == 12);
  REQUIRE(v.owner != nullptr);
  for (int64_t t = 0; t < 5; ++t)
    for (int64_t k = 0; k < 12; ++k) CHECK(v.frame(t)[k] == static_cast<float>(vals[static_cast<size_t>(t * 12 + k)]));
  // Independent of numpy's dump: the fixture formula t + 0.1 i + 0.01 c - 0.5.
  if (key != "verts_i2.npy" && key != "verts_f2.npy")
    CHECK(v.frame(3)[2 * 3 + 1] == Approx(3 + 0.2 + 0.01 - 0.5).epsilon(1e-6));
}
}  // namespace

TEST_CASE("load_vertices_npy: (T,V*3) and (T,V,3) <f4 C-order are zero-copy views of the map", "[npy]") {
  for (const std::string name : {"verts_tk.npy", "verts_tv3.npy"}) {
    VertexArray v = load_vertices_npy(fx(name), 4);
    check_vertices(v, name);
    CHECK(inside_mapping_of(v.data, fx(name)));
    CHECK(v.pages != nullptr);
    CHECK(load_vertices_npy(fx(name)).vertices == 4);  // inferred
  }
}

TEST_CASE("load_vertices_npy converts other dtypes, orders and unaligned data", "[npy]") {
  for (const std::string name :
       {"verts_be_f8_f.npy", "verts_tk_f4_f.npy", "verts_i2.npy", "verts_f2.npy", "verts_unaligned.npy"}) {
    VertexArray v = load_vertices_npy(fx(name), 4);
    check_vertices(v, name);
    CHECK_FALSE(inside_mapping_of(v.data, fx(name)));
    CHECK(v.pages == nullptr);
    CHECK(reinterpret_cast<uintptr_t>(v.data) % alignof(float) == 0);
  }
}

TEST_CASE("load_vertices_npy: NaN/Inf name the file and the frame", "[npy]") {
  const std::vector<std::pair<std::string, int>> cases = {
      {"verts_nan_frame12.npy", 12}, {"verts_nan_last.npy", 6}, {"verts_inf_frame3.npy", 3},
      {"verts_f8_overflow_frame2.npy", 2}};
  for (const auto& [name, frame] : cases) {
    const std::string p = fx(name);
    INFO(name);
    CHECK_THROWS_AS(load_vertices_npy(p), FormatError);
    CHECK_THROWS_WITH(load_vertices_npy(p), Catch::Equals(p + ": NaN/Inf in vertex data at frame " + std::to_string(frame)));
  }
  // read_npy is not a vertex reader: it returns the NaN as numpy does.
  CHECK(std::isnan(read_npy(fx("verts_nan_frame12.npy")).to_float()[12 * 12 + 2 * 3 + 1]));
}

TEST_CASE("load_vertices_npy: shape and vertex-count errors explain themselves", "[npy]") {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"verts_last_dim4.npy", "shape (5, 4, 4): the last axis must have length 3"},
      {"verts_k13.npy", "shape (5, 13): 13 columns is not a multiple of 3"},
      {"verts_1d.npy", "must have shape (T, V*3) or (T, V, 3), got (12,)"},
      {"verts_4d.npy", "must have shape (T, V*3) or (T, V, 3), got (2, 2, 2, 3)"},
      {"verts_no_frames.npy", "no frames"},
      {"verts_no_vertices.npy", "no vertices"},
      {"verts_bool.npy", "dtype |b1"},
  };
  for (const auto& [name, problem] : cases) {
    const std::string p = fx(name);
    INFO(name);
    CHECK_THROWS_AS(load_vertices_npy(p), FormatError);
    CHECK_THROWS_WITH(load_vertices_npy(p), Contains(p + ": ") && Contains(problem));
  }
  const std::string p = fx("verts_tv3.npy");
  CHECK_THROWS_AS(load_vertices_npy(p, 5023), FormatError);
  CHECK_THROWS_WITH(load_vertices_npy(p, 5023),
                    Contains(p + ": ") && Contains("has 4 vertices per frame") && Contains("expected 5023"));
  CHECK_THROWS_WITH(load_vertices_npy(fx("verts_tk.npy"), 3), Contains("has 4 vertices") && Contains("expected 3"));
}

TEST_CASE("check_finite_vertices on a strided view", "[npy]") {
  std::vector<float> buf(4 * 6, 1.0f);  // 4 frames, 2 vertices
  buf[3 * 6 + 4] = std::numeric_limits<float>::infinity();
  VertexArray v = VertexArray::from_vector(buf, 4, 2);
  CHECK_THROWS_WITH(check_finite_vertices(v, "s.npy"), Catch::Equals("s.npy: NaN/Inf in vertex data at frame 3"));
  CHECK_NOTHROW(check_finite_vertices(v.every(2), "s.npy"));  // frames 0 and 2 only
  CHECK_NOTHROW(check_finite_vertices(v.first(3), "s.npy"));
}

// ---- writing ----

namespace {
/// Runs numpy once over several files; each check is a Python expression over `a` (the array
/// np.load returned) and np. Every failing check is printed.
void numpy_asserts(const std::vector<std::pair<std::string, std::string>>& checks) {
  std::string code = "import sys, numpy as np\nbad = 0\n";
  for (size_t i = 0; i < checks.size(); ++i) {
    code += "a = np.load(sys.argv[" + std::to_string(i + 1) + "])\n";
    code += "if not (" + checks[i].second + "):\n    bad += 1; print(\"FAILED\", sys.argv[" +
            std::to_string(i + 1) + "], a.dtype.str, a.shape, a)\n";
  }
  code += "sys.exit(3 if bad else 0)\n";
  test::ScratchDir tmp("npy-py");
  std::ofstream(tmp / "check.py") << code;
  std::string cmd = std::string(LIPBENCH_PYTHON) + " " + (tmp / "check.py");
  for (const auto& c : checks) cmd += " " + c.first;
  auto r = test::run(cmd);
  INFO("python: " << r.out << r.err);
  CHECK(r.exit_code == 0);
}
}  // namespace

TEST_CASE("write_npy round trip through numpy", "[npy]") {
  test::ScratchDir d("npy-write");
  std::vector<std::pair<std::string, std::string>> checks;
  std::vector<float> xf(6);
  for (size_t i = 0; i < 6; ++i) xf[i] = static_cast<float>(i) * 0.5f - 1.0f;
  write_npy(d / "f4.npy", xf.data(), {2, 3});
  checks.emplace_back(d / "f4.npy",
                      "a.dtype.str == \"<f4\" and a.shape == (2, 3) and a.flags.c_contiguous and "
                      "np.array_equal(a, (np.arange(6).reshape(2, 3) * 0.5 - 1).astype(np.float32))");
  CHECK(read_npy(d / "f4.npy").to_float() == xf);

  std::vector<double> xd(24);
  for (size_t i = 0; i < 24; ++i) xd[i] = 1.0 / static_cast<double>(i + 1);
  write_npy(d / "f8.npy", xd.data(), {2, 3, 4});
  checks.emplace_back(d / "f8.npy",
                      "a.dtype.str == \"<f8\" and a.shape == (2, 3, 4) and "
                      "np.array_equal(a.ravel(), 1.0 / np.arange(1, 25))");

  const std::vector<int64_t> x8 = {INT64_MIN, -1, 0, 1, INT64_MAX};
  write_npy(d / "i8.npy", x8.data(), {5});
  checks.emplace_back(d / "i8.npy",
                      "a.dtype.str == \"<i8\" and a.shape == (5,) and a.tolist() == [-2**63, -1, 0, 1, 2**63 - 1]");

  const std::vector<int32_t> x4 = {7, -8, 9, -10};
  write_npy(d / "i4.npy", x4.data(), {2, 2});
  checks.emplace_back(d / "i4.npy", "a.dtype.str == \"<i4\" and a.tolist() == [[7, -8], [9, -10]]");

  const int16_t x2 = -12345;
  write_npy(d / "i2.npy", &x2, {});
  checks.emplace_back(d / "i2.npy", "a.dtype.str == \"<i2\" and a.shape == () and int(a) == -12345");

  write_npy(d / "empty.npy", static_cast<const float*>(nullptr), {0, 3});
  checks.emplace_back(d / "empty.npy", "a.dtype.str == \"<f4\" and a.shape == (0, 3)");

  const uint16_t be[3] = {0x0100, 0x0200, 0xff7f};  // big-endian 1, 2, 32767 as seen on x86
  const std::string bytes = npy_bytes(DType::parse(">i2", ""), {3}, be);
  std::ofstream(d / "be.npy", std::ios::binary) << bytes;
  checks.emplace_back(d / "be.npy", "a.dtype.str == \">i2\" and a.tolist() == [1, 2, 32767]");
  CHECK(parse_npy(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), nullptr, "b").to_int64() ==
        std::vector<int64_t>{1, 2, 32767});

  numpy_asserts(checks);
  // Data is 64-byte aligned like numpy's own files, so it maps zero-copy.
  auto m = MappedFile::open(d / "f4.npy");
  CHECK(parse_npy_header(m->data(), m->size(), "f4.npy").data_offset % 64 == 0);
  // No temporary files left behind.
  size_t files = 0;
  for (const auto& ent : std::filesystem::directory_iterator(d.path)) {
    INFO(ent.path());
    CHECK(ent.path().extension() == ".npy");
    ++files;
  }
  CHECK(files == 7);
}

TEST_CASE("write_npy failures are IOErrors and leave nothing behind", "[npy]") {
  test::ScratchDir d("npy-fail");
  const float x[2] = {1, 2};
  const std::string missing = d / "no/such/dir/x.npy";
  CHECK_THROWS_AS(write_npy(missing, x, {2}), IOError);
  CHECK_THROWS_WITH(write_npy(missing, x, {2}), Contains(missing));
  // The destination is a directory: the rename fails after the data was written.
  std::filesystem::create_directory(d / "taken.npy");
  CHECK_THROWS_AS(write_npy(d / "taken.npy", x, {2}), IOError);
  size_t entries = 0;
  for (const auto& ent : std::filesystem::directory_iterator(d.path)) {
    INFO(ent.path());
    CHECK(ent.path().filename() == "taken.npy");
    ++entries;
  }
  CHECK(entries == 1);
  // An existing file is replaced whole.
  write_npy(d / "y.npy", x, {2});
  const double z[3] = {4, 5, 6};
  write_npy(d / "y.npy", z, {3});
  CHECK(read_npy(d / "y.npy").to_double() == std::vector<double>{4, 5, 6});
  CHECK_THROWS_AS(write_npy(d / "neg.npy", x, {-2}), InputError);
  CHECK_FALSE(std::filesystem::exists(d / "neg.npy"));
}

// ---- memory: a 2 GB file walked through the map ----

// The peak-RSS bounds hold for lipbench's code, not for AddressSanitizer's: its shadow memory (one
// byte per 8 bytes touched, 256 MB for this walk) stays resident and counts in VmHWM, so under ASan
// (the sanitized pass) the bounds are reported, not checked; the values are checked either way.
#if defined(__SANITIZE_ADDRESS__)
#define CHECK_RSS(cond) WARN("under AddressSanitizer the RSS bound is not checked: " #cond)
#else
#define CHECK_RSS(cond) CHECK(cond)
#endif

TEST_CASE("map_npy walks a 2 GB (N, V, 3) float32 file with low peak RSS", "[.slow][npy]") {
  test::ScratchDir d("npy-rss");
  const std::string p = d / "big.npy";
  // numpy writes it with open_memmap, a chunk of frames at a time; frame t holds t % 7 everywhere.
  const std::string code =
      "import sys, numpy as np\n"
      "from numpy.lib.format import open_memmap\n"
      "V = 5023; N = (2 << 30) // (V * 12)\n"
      "m = open_memmap(sys.argv[1], mode=\"w+\", dtype=\"<f4\", shape=(N, V, 3))\n"
      "for t0 in range(0, N, 1000):\n"
      "    t1 = min(N, t0 + 1000); m[t0:t1] = (np.arange(t0, t1) % 7).astype(np.float32)[:, None, None]\n"
      "m.flush(); del m\n"
      "print(N, sum(t % 7 for t in range(N)) * V * 3)\n";
  std::ofstream(d / "make.py") << code;
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " " + (d / "make.py") + " " + p);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  std::istringstream out(r.out);
  int64_t N = 0;
  double want = 0;
  out >> N >> want;
  REQUIRE(N > 0);

  std::ofstream("/proc/self/clear_refs") << "5";  // reset VmHWM to the current RSS
  const long rss_before = status_kb("VmHWM");
  const auto t_start = std::chrono::steady_clock::now();
  auto m = MappedFile::open(p);
  const NdArray a = map_npy(m);
  REQUIRE(a.is_c_float32());
  REQUIRE(a.shape == std::vector<int64_t>{N, 5023, 3});
  const size_t frame = 5023 * 3;
  const float* f = reinterpret_cast<const float*>(a.bytes);
  const size_t offset = static_cast<size_t>(a.bytes - m->data());
  double sum = 0;
  constexpr int64_t kChunk = 512;  // ~30 MB of frames between releases
  for (int64_t t0 = 0; t0 < N; t0 += kChunk) {
    const int64_t t1 = std::min(N, t0 + kChunk);
    for (int64_t t = t0; t < t1; ++t) {
      const float* q = f + static_cast<size_t>(t) * frame;
      float s[8] = {};  // independent partial sums: measure the map, not the add latency
      size_t k = 0;
      for (; k + 8 <= frame; k += 8)
        for (size_t j = 0; j < 8; ++j) s[j] += q[k + j];
      for (; k < frame; ++k) s[0] += q[k];
      for (float x : s) sum += x;
    }
    m->release(offset + static_cast<size_t>(t0) * frame * 4, static_cast<size_t>(t1 - t0) * frame * 4);
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  const long peak = status_kb("VmHWM");
  std::cout << "npy mmap walk: " << a.nbytes / (1 << 20) << " MiB in " << secs << " s ("
            << static_cast<double>(a.nbytes) / secs / 1e9 << " GB/s), VmHWM " << rss_before / 1024 << " -> "
            << peak / 1024 << " MiB\n";
  CHECK(sum == want);
  CHECK_RSS(peak < 500 * 1024);

  // load_vertices_npy on the same file: zero-copy, NaN scan releases behind itself.
  std::ofstream("/proc/self/clear_refs") << "5";
  const auto t2 = std::chrono::steady_clock::now();
  VertexArray v = load_vertices_npy(p, 5023);
  const double secs2 = std::chrono::duration<double>(std::chrono::steady_clock::now() - t2).count();
  const long peak2 = status_kb("VmHWM");
  std::cout << "load_vertices_npy (NaN scan): " << secs2 << " s, VmHWM " << peak2 / 1024 << " MiB\n";
  CHECK(v.frames == N);
  CHECK(inside_mapping_of(v.data, p));
  CHECK_RSS(peak2 < 500 * 1024);
}

// ------------------------------------------------------------------ npy_header / npy_wrap_header

TEST_CASE("npy_header: the header bytes of np.save", "[io][npy]") {
  const nlohmann::json j = test::read_json(fx("headers.json"));
  REQUIRE(j["saves"].size() == 7);
  for (const auto& c : j["saves"]) {
    INFO(c.dump());
    const std::string want = test::slurp(fx(c["file"].get<std::string>()));
    REQUIRE(!want.empty());
    const std::string got =
        npy_header(DType::parse(c["descr"].get<std::string>(), "x"), c["shape"].get<std::vector<int64_t>>(),
                   c["fortran_order"].get<bool>());
    REQUIRE(got.size() <= want.size());
    CHECK(got == want.substr(0, got.size()));
    CHECK(got.size() % 64 == 0);  // the data starts aligned
    CHECK(got.back() == '\n');
  }
  // the header write_npy and npy_bytes put in front of the data
  CHECK(npy_bytes(DType{'<', 'f', 4}, {3, 4}, std::vector<float>(12).data()).substr(0, 128) ==
        npy_header(DType{'<', 'f', 4}, {3, 4}));
}

TEST_CASE("npy_wrap_header: version 1.0 up to numpy's limit, then 2.0, as numpy writes them", "[io][npy]") {
  const nlohmann::json j = test::read_json(fx("headers.json"));
  const std::string base = j["base"].get<std::string>();
  int v1 = 0, v2 = 0;
  for (const auto& c : j["wraps"]) {
    const size_t n = c["dict_len"].get<size_t>();
    INFO("dict text of " << n << " bytes");
    const std::string got = npy_wrap_header(base + std::string(n - base.size(), ' '));
    CHECK(got == test::slurp(fx(c["file"].get<std::string>())));
    CHECK(static_cast<int>(static_cast<unsigned char>(got[6])) == c["version"].get<int>());
    (c["version"].get<int>() == 1 ? v1 : v2)++;
    // and lipbench's own reader takes it (the dict is a valid header for a (3,) float32), up to
    // its header limit kMaxNpyHeaderLen (the version 2.0 ones are beyond it)
    if (got.size() - 10 <= kMaxNpyHeaderLen) {
      std::string file = got + std::string(12, '\0');
      NpyHeader h = parse_npy_header(reinterpret_cast<const uint8_t*>(file.data()), file.size(), "wrap");
      CHECK(h.shape == std::vector<int64_t>{3});
      CHECK(h.data_offset == got.size());
    }
  }
  CHECK(v1 == 5);  // both sides of the boundary are covered
  CHECK(v2 == 4);
  // 65525 bytes: numpy pads this already aligned text by 64 more spaces, which no longer fit in
  // version 1.0; lipbench adds no padding and stays at 1.0 (65526 bytes of text, within the limit).
  const std::string aligned = npy_wrap_header(base + std::string(65525 - base.size(), ' '));
  CHECK(aligned[6] == 1);
  CHECK(aligned.size() == 10 + 65526);
}

TEST_CASE("read_npy_header reads the header only, short or longer than its first read, and dtype_name names it",
          "[io][npy]") {
  test::ScratchDir d("npy-header");
  // A header as numpy writes it (v1.0: magic, version, little-endian u16 length, dict padded with
  // spaces to a multiple of 64, '\n'), with `pad` more spaces, then 6 float64 values.
  auto write = [&](const std::string& name, size_t pad) {
    std::string dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }" + std::string(pad, ' ');
    while ((10 + dict.size() + 1) % 64 != 0) dict += ' ';
    dict += '\n';
    std::string bytes = std::string("\x93NUMPY\x01\x00", 8);
    bytes += static_cast<char>(dict.size() & 0xff);
    bytes += static_cast<char>(dict.size() >> 8);
    bytes += dict + std::string(6 * 8, '\0');
    std::ofstream(d / name, std::ios::binary) << bytes;
    return d / name;
  };
  for (size_t pad : {size_t{0}, size_t{6000}}) {  // 128 bytes, and past the first 4 KiB
    INFO(pad);
    const io::NpyHeader h = io::read_npy_header(write("a" + std::to_string(pad) + ".npy", pad));
    CHECK(h.dtype.kind == 'f');
    CHECK(h.dtype.itemsize == 8);
    CHECK(h.shape == std::vector<int64_t>{2, 3});
    CHECK(io::dtype_name(h.dtype) == "float64");
  }
  CHECK(io::dtype_name(io::DType{'<', 'f', 4}) == "float32");
  CHECK(io::dtype_name(io::DType{'>', 'i', 2}) == "int16");
  CHECK(io::dtype_name(io::DType{'|', 'u', 1}) == "uint8");
  CHECK(io::dtype_name(io::DType{'|', 'b', 1}) == "bool");
  CHECK_THROWS_AS(io::read_npy_header(d / "none.npy"), InputError);
}

}  // namespace LIPBENCH_UNITY_ID
