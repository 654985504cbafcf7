// Mesh I/O against files written by hand in Python (tools/fixtures/mesh_fixtures.py), expected
// values from mesh/expected.json; writes checked by small Python parsers.
#include "io/mesh.hpp"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::io;
using nlohmann::json;

namespace {

std::string mfix(const std::string& name) { return test::fixture("mesh/" + name); }

const json& expected() {
  static const json j = [] {
    std::ifstream f(mfix("expected.json"));
    REQUIRE(f.good());
    return json::parse(f);
  }();
  return j;
}

std::vector<float> flat_positions(const json& rows) {
  std::vector<float> r;
  for (const auto& p : rows)
    for (const auto& c : p) r.push_back(static_cast<float>(c.get<double>()));
  return r;
}

std::vector<std::array<int32_t, 3>> triangles(const json& rows) {
  std::vector<std::array<int32_t, 3>> r;
  for (const auto& t : rows) r.push_back({t[0].get<int32_t>(), t[1].get<int32_t>(), t[2].get<int32_t>()});
  return r;
}

void require_positions(const std::vector<float>& got, const std::vector<float>& want) {
  REQUIRE(got.size() == want.size());
  for (size_t i = 0; i < got.size(); ++i) {
    INFO("coordinate " << i);
    REQUIRE(got[i] == Approx(want[i]).margin(1e-7).epsilon(1e-7));
  }
}

void require_mesh(const Mesh& m, const json& e) {
  require_positions(m.positions, flat_positions(e["positions"]));
  CHECK(m.faces == triangles(e["triangles"]));
}

template <class F>
void require_error(F&& f, const std::string& path, const std::string& needle, bool format_error = true) {
  try {
    f();
    FAIL("no exception for " << path);
  } catch (const FormatError& e) {
    CHECK(format_error);
    CHECK(e.file() == path);
    CHECK_THAT(e.what(), Catch::Contains(path) && Catch::Contains(needle, Catch::CaseSensitive::No));
  } catch (const InputError& e) {
    CHECK_FALSE(format_error);
    CHECK(e.file() == path);
    CHECK_THAT(e.what(), Catch::Contains(path) && Catch::Contains(needle, Catch::CaseSensitive::No));
  }
}

std::string python(const std::string& code, const std::string& arg) {
  test::RunResult r = test::run(std::string(LIPBENCH_PYTHON) + " -c \"" + code + "\" " + arg);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  return r.out;
}

}  // namespace

TEST_CASE("OBJ: quads, v/vt/vn faces, negative indices, isolated vertex", "[io][mesh]") {
  Mesh m = read_mesh(mfix("cube.obj"));
  require_mesh(m, expected()["cube"]);
  CHECK(m.vertices() == 9);
  CHECK(m.faces.size() == 12);
  require_positions(read_mesh_positions(mfix("cube.obj")), flat_positions(expected()["cube"]["positions"]));
}

TEST_CASE("PLY ascii (quads, extra property) and binary (struct-packed) through OpenMesh", "[io][mesh]") {
  require_mesh(read_mesh(mfix("cube_ascii.ply")), expected()["cube"]);
  require_mesh(read_mesh(mfix("cube_binary.ply")), expected()["cube_binary"]);
  require_positions(read_mesh_positions(mfix("cube_binary.ply")), flat_positions(expected()["cube"]["positions"]));
}

TEST_CASE("OFF with comments and face colours", "[io][mesh]") {
  require_mesh(read_mesh(mfix("cube.off")), expected()["cube"]);
  require_positions(read_mesh_positions(mfix("cube.off")), flat_positions(expected()["cube"]["positions"]));
}

TEST_CASE("STL is a triangle soup: identical corners are merged", "[io][mesh]") {
  Mesh m = read_mesh(mfix("tetra.stl"));
  const json& e = expected()["tetra_stl"];
  std::vector<float> pts = flat_positions(e["points"]);
  REQUIRE(m.vertices() == 4);  // 12 corner records, 4 distinct points
  REQUIRE(m.faces.size() == 4);
  // Each face, in file order, has the file's corner points in the file's cyclic order.
  auto tt = triangles(e["triangles"]);
  for (size_t f = 0; f < 4; ++f) {
    bool match = false;
    for (int rot = 0; rot < 3 && !match; ++rot) {
      match = true;
      for (int k = 0; k < 3; ++k) {
        const float* g = &m.positions[3 * static_cast<size_t>(m.faces[f][static_cast<size_t>((k + rot) % 3)])];
        const float* w = &pts[3 * static_cast<size_t>(tt[f][static_cast<size_t>(k)])];
        for (int c = 0; c < 3; ++c) match = match && g[c] == w[c];
      }
    }
    INFO("face " << f);
    CHECK(match);
  }
}

TEST_CASE("vertices-only files", "[io][mesh]") {
  Mesh m = read_mesh(mfix("vertices_only.obj"));
  require_positions(m.positions, flat_positions(expected()["cube"]["positions"]));
  CHECK(m.faces.empty());
  require_positions(read_mesh_positions(mfix("vertices_only.obj")), m.positions);
}

TEST_CASE("non-manifold faces: OBJ keeps them, PLY is an error naming the problem", "[io][mesh]") {
  require_mesh(read_mesh(mfix("nonmanifold.obj")), expected()["nonmanifold"]);
  require_error([] { read_mesh(mfix("nonmanifold.ply")); }, mfix("nonmanifold.ply"), "non-manifold");
  // Its vertices are still readable, in file order, without OpenMesh's duplicates.
  require_positions(read_mesh_positions(mfix("nonmanifold.ply")), flat_positions(expected()["nonmanifold"]["positions"]));
}

TEST_CASE("frame folders sort by the last number in the name", "[io][mesh]") {
  std::vector<std::string> files = list_frame_files(mfix("seq"));
  const json& e = expected()["seq"];
  REQUIRE(files.size() == 12);  // notes.txt ignored
  std::vector<float> tmpl = flat_positions(e["template"]);
  for (size_t k = 0; k < files.size(); ++k) {
    CHECK(std::filesystem::path(files[k]).filename() == "frame_" + std::to_string(k + 1) + ".obj");
    // The content confirms the order: frame k = template + k * 0.001.
    std::vector<float> p = read_mesh_positions(files[k]);
    REQUIRE(p.size() == tmpl.size());
    for (size_t i = 0; i < p.size(); ++i)
      REQUIRE(p[i] == Approx(tmpl[i] + 0.001 * static_cast<double>(k + 1)).margin(1e-6));
  }
  std::vector<std::string> padded = list_frame_files(mfix("seq_padded"));
  std::vector<std::string> names;
  for (const auto& f : padded) names.push_back(std::filesystem::path(f).filename().string());
  CHECK(names == expected()["seq_padded_order"].get<std::vector<std::string>>());
  require_error([] { list_frame_files(mfix("cube.obj")); }, mfix("cube.obj"), "not a directory", false);
  test::ScratchDir empty("mesh-empty");
  require_error([&] { list_frame_files(empty.path.string()); }, empty.path.string(), "no mesh files", false);
}

TEST_CASE("is_mesh_file", "[io][mesh]") {
  CHECK(is_mesh_file("a/b.obj"));
  CHECK(is_mesh_file("x.PLY"));
  CHECK(is_mesh_file("x.off"));
  CHECK(is_mesh_file("x.stl"));
  CHECK_FALSE(is_mesh_file("x.npy"));
  CHECK_FALSE(is_mesh_file("obj"));
}

TEST_CASE("malformed meshes raise errors naming the file and the problem", "[io][mesh]") {
  require_error([] { read_mesh(mfix("missing.obj")); }, mfix("missing.obj"), "no such file", false);
  require_error([] { read_mesh(mfix("expected.json")); }, mfix("expected.json"), "unknown mesh extension", false);
  require_error([] { read_mesh(mfix("seq")); }, mfix("seq"), "not a regular file", false);
  require_error([] { read_mesh(mfix("empty.obj")); }, mfix("empty.obj"), "empty file");
  require_error([] { read_mesh(mfix("garbage.obj")); }, mfix("garbage.obj"), "binary data");
  require_error([] { read_mesh_positions(mfix("garbage.obj")); }, mfix("garbage.obj"), "binary data");
  require_error([] { read_mesh(mfix("garbage.ply")); }, mfix("garbage.ply"), "not a PLY file");
  require_error([] { read_mesh(mfix("garbage.off")); }, mfix("garbage.off"), "not an OFF file");
  require_error([] { read_mesh(mfix("garbage.stl")); }, mfix("garbage.stl"), "neither an ascii STL");
  require_error([] { read_mesh(mfix("truncated.ply")); }, mfix("truncated.ply"), "only 60 bytes follow");
  require_error([] { read_mesh(mfix("lying.ply")); }, mfix("lying.ply"), "declares 3000000000 vertices");
  require_error([] { read_mesh(mfix("lying.off")); }, mfix("lying.off"), "declares 3000000000 vertices");
  require_error([] { read_mesh(mfix("truncated.off")); }, mfix("truncated.off"), "found 5");
  require_error([] { read_mesh(mfix("nan.obj")); }, mfix("nan.obj"), "vertex 2 has a non-finite");
  require_error([] { read_mesh_positions(mfix("nan.obj")); }, mfix("nan.obj"), "vertex 2 has a non-finite");
  require_error([] { read_mesh(mfix("nan_binary.ply")); }, mfix("nan_binary.ply"), "vertex 1 has a non-finite");
  require_error([] { read_mesh(mfix("inf.ply")); }, mfix("inf.ply"), "unparsable");  // OpenMesh cannot parse "inf"
  require_error([] { read_mesh_positions(mfix("inf.ply")); }, mfix("inf.ply"), "unparsable");
  require_error([] { read_mesh(mfix("bad_index.obj")); }, mfix("bad_index.obj"), "line 5: face refers to vertex 99");
  require_error([] { read_mesh(mfix("bad_index.ply")); }, mfix("bad_index.ply"), "invalid face(s)");
  require_error([] { read_mesh(mfix("bad_vertex.obj")); }, mfix("bad_vertex.obj"), "line 2: a vertex needs 3 numbers");
  require_error([] { read_mesh(mfix("no_vertices.obj")); }, mfix("no_vertices.obj"), "no vertices");
}

TEST_CASE("a truncated binary PLY body is an error, also when the header is not lying", "[io][mesh]") {
  // Header claims 3 vertices + 1 face; one byte of the face is missing: passes the size bound,
  // OpenMesh must report the short read.
  test::ScratchDir dir("mesh-trunc");
  std::string path = dir / "short.ply";
  {
    std::string h = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                    "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    std::ofstream f(path, std::ios::binary);
    f << h;
    std::vector<char> body(36 + 12, '\0');  // 9 floats (0) + count byte + 11 of the 12 index bytes
    body[36] = 3;
    body[37] = 0;
    f.write(body.data(), static_cast<std::streamsize>(body.size()));
  }
  require_error([&] { read_mesh(path); }, path, "end of file");
}

TEST_CASE("write_mesh round-trips every format and Python reads the files", "[io][mesh]") {
  test::ScratchDir dir("mesh-write");
  Mesh m = read_mesh(mfix("cube.obj"));
  m.positions[4] = 0.1f;  // not exactly representable: needs enough digits in text formats
  m.positions[5] = -1.234567e-5f;
  for (const char* ext : {"obj", "ply", "off"}) {
    std::string path = dir / (std::string("out.") + ext);
    write_mesh(path, m);
    Mesh back = read_mesh(path);
    INFO(ext);
    CHECK(back.positions == m.positions);  // exact: binary floats or round-trip text
    CHECK(back.faces == m.faces);
  }
  // STL: the soup keeps only the points faces use (the isolated vertex is gone) but the triangles
  // are the same point triples.
  write_mesh(dir / "out.stl", m);
  Mesh s = read_mesh(dir / "out.stl");
  REQUIRE(s.faces.size() == m.faces.size());
  CHECK(s.vertices() == 8);
  for (size_t f = 0; f < m.faces.size(); ++f)
    for (size_t k = 0; k < 3; ++k)
      for (size_t c = 0; c < 3; ++c)
        CHECK(s.positions[3 * static_cast<size_t>(s.faces[f][k]) + c] ==
              m.positions[3 * static_cast<size_t>(m.faces[f][k]) + c]);

  // Python parses the binary PLY with struct and prints counts, positions and faces.
  const std::string ply_py =
      "import struct,sys; d=open(sys.argv[1],'rb').read(); e=d.index(b'end_header\\n')+11; h=d[:e].decode(); "
      "nv=int(h.split('element vertex ')[1].split()[0]); nf=int(h.split('element face ')[1].split()[0]); "
      "assert 'binary_little_endian' in h; p=struct.unpack_from('<%df'%(3*nv), d, e); o=e+12*nv; F=[]; "
      "exec('for i in range(nf):\\n c=d[o]; assert c==3; F.append(struct.unpack_from(\\'<3i\\', d, o+1)); o+=13'); "
      "assert o==len(d); print(nv, nf); print(*[repr(x) for x in p]); print(*[i for f in F for i in f])";
  std::istringstream ply(python(ply_py, dir / "out.ply"));
  size_t nv = 0, nf = 0;
  ply >> nv >> nf;
  REQUIRE(nv == 9);
  REQUIRE(nf == 12);
  for (size_t i = 0; i < 27; ++i) {
    double v = 0;
    ply >> v;
    CHECK(static_cast<float>(v) == m.positions[i]);
  }
  for (size_t f = 0; f < 12; ++f)
    for (size_t k = 0; k < 3; ++k) {
      int v = -1;
      ply >> v;
      CHECK(v == m.faces[f][k]);
    }

  // Python parses the OBJ text: float() of each coordinate, 1-based faces.
  const std::string obj_py =
      "import sys; L=[l.split() for l in open(sys.argv[1])]; V=[l[1:] for l in L if l and l[0]=='v']; "
      "F=[l[1:] for l in L if l and l[0]=='f']; print(len(V), len(F)); "
      "print(*[repr(float(x)) for v in V for x in v]); print(*[int(i)-1 for f in F for i in f])";
  std::istringstream obj(python(obj_py, dir / "out.obj"));
  obj >> nv >> nf;
  REQUIRE(nv == 9);
  REQUIRE(nf == 12);
  for (size_t i = 0; i < 27; ++i) {
    double v = 0;
    obj >> v;
    CHECK(static_cast<float>(v) == m.positions[i]);
  }
  for (size_t f = 0; f < 12; ++f)
    for (size_t k = 0; k < 3; ++k) {
      int v = -1;
      obj >> v;
      CHECK(v == m.faces[f][k]);
    }
  // Binary STL size: 84 + 50 per triangle.
  CHECK(std::filesystem::file_size(dir / "out.stl") == 84 + 50 * 12);
}

TEST_CASE("write_mesh keeps non-manifold faces and rejects bad meshes", "[io][mesh]") {
  test::ScratchDir dir("mesh-bad");
  Mesh nm = read_mesh(mfix("nonmanifold.obj"));
  write_mesh(dir / "nm.obj", nm);
  CHECK(read_mesh(dir / "nm.obj").faces == nm.faces);
  write_mesh(dir / "nm.ply", nm);  // written as given; OpenMesh cannot read it back as given
  CHECK(read_mesh_positions(dir / "nm.ply") == nm.positions);

  Mesh m = nm;
  m.faces.push_back({0, 1, 5});
  require_error([&] { write_mesh(dir / "x.obj", m); }, dir / "x.obj", "refers to vertex 5", false);
  m = nm;
  m.positions[1] = std::nanf("");
  require_error([&] { write_mesh(dir / "x.ply", m); }, dir / "x.ply", "non-finite", false);
  m = nm;
  m.positions.pop_back();
  require_error([&] { write_mesh(dir / "x.off", m); }, dir / "x.off", "multiple of 3", false);
  require_error([&] { write_mesh(dir / "x.xyz", nm); }, dir / "x.xyz", "unknown mesh extension", false);
  Mesh verts;
  verts.positions = {0, 0, 0};
  require_error([&] { write_mesh(dir / "x.stl", verts); }, dir / "x.stl", "no faces", false);
  CHECK_THROWS_AS(write_mesh(dir / "no/such/dir/x.obj", nm), IOError);
  // Nothing but the two good outputs was left behind.
  int files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir.path)) { (void)e; ++files; }
  CHECK(files == 2);
}

TEST_CASE("read_mesh with positions_f64 keeps the file's double values (OBJ, OFF, PLY ascii and binary)",
          "[io][mesh][f64]") {
  test::ScratchDir dir("mesh-f64");
  // Coordinates float32 cannot hold: 0.1 + 2⁻⁴⁰ etc. (the shortest round-trip digits below).
  const double want[9] = {0.10000000000090949, -0.2000000000001819, 0.30000000000291038,
                          1.0000000000000002, 0.0, -0.012345678901234567,
                          0.5, 0.333333333333333315, -1e-9};
  for (double x : want)
    if (x != 0.0 && x != 0.5) REQUIRE(static_cast<double>(static_cast<float>(x)) != x);
  std::string digits;
  for (int v = 0; v < 3; ++v) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g\n", want[3 * v], want[3 * v + 1], want[3 * v + 2]);
    digits += buf;
  }
  auto check = [&](const std::string& path) {
    INFO(path);
    std::vector<double> f64;
    Mesh m = read_mesh(path, f64);
    REQUIRE(f64.size() == 9);
    REQUIRE(m.positions.size() == 9);
    for (size_t i = 0; i < 9; ++i) {
      CHECK(f64[i] == want[i]);
      CHECK(m.positions[i] == static_cast<float>(want[i]));  // the float32 reading is unchanged
    }
    CHECK(m.faces.size() == 1);
  };
  auto put = [&](const std::string& name, const std::string& bytes) {
    std::ofstream(dir / name, std::ios::binary) << bytes;
    return dir / name;
  };
  std::string obj;
  {
    std::istringstream in(digits);
    for (std::string l; std::getline(in, l);) obj += "v " + l + "\n";
  }
  check(put("t.obj", obj + "f 1 2 3\n"));
  check(put("t.off", "OFF\n3 1 0\n" + digits + "3 0 1 2\n"));
  const std::string head_ascii = "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
                                 "property double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  check(put("ta.ply", head_ascii + digits + "3 0 1 2\n"));
  // binary little- and big-endian float64, with an extra property before x and a comment
  for (const bool big : {false, true}) {
    std::string b = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\ncomment f64\nelement vertex 3\nproperty uchar flag\nproperty double x\nproperty double y\n"
                    "property double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    auto append = [&](const void* p, size_t n) {
      std::string s(static_cast<const char*>(p), n);
      if (big) std::reverse(s.begin(), s.end());
      b += s;
    };
    for (int v = 0; v < 3; ++v) {
      b += '\x07';
      for (int c = 0; c < 3; ++c) append(&want[3 * v + c], 8);
    }
    b += '\x03';
    for (int32_t i : {0, 1, 2}) append(&i, 4);
    check(put(big ? "tb.ply" : "tl.ply", b));
  }
  // a float32 binary PLY (the existing fixture, with a double "quality" after z): widened exactly
  std::vector<double> f64;
  Mesh m = read_mesh(mfix("cube_binary.ply"), f64);
  REQUIRE(f64.size() == m.positions.size());
  for (size_t i = 0; i < f64.size(); ++i) CHECK(f64[i] == static_cast<double>(m.positions[i]));
}

}  // namespace LIPBENCH_UNITY_ID
