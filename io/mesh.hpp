#pragma once
/// \file mesh.hpp
/// Triangle meshes through OpenMesh: .obj, .ply (ascii and binary), .off, .stl. lipbench only
/// needs vertex positions (meters) and triangle indices.
///
///   Mesh m = read_mesh("template.ply");        // m.positions V×3, m.faces F×3
///   write_mesh("out.obj", m);
///   std::vector<std::string> frames = list_frame_files("seq01/");  // frame_2 before frame_10
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace lipbench::io {

struct Mesh {
  std::vector<float> positions;               ///< V×3 row-major
  std::vector<std::array<int32_t, 3>> faces;  ///< triangles (polygons are fan-triangulated)
  int64_t vertices() const noexcept { return static_cast<int64_t>(positions.size() / 3); }
};

/// \throw InputError(path, ...) for a missing file, an unknown extension or a file OpenMesh cannot
/// read; FormatError for NaN/Inf positions.
Mesh read_mesh(const std::string& path);
/// Vertex positions only (faster; per-frame files of a sequence). Same errors.
std::vector<float> read_mesh_positions(const std::string& path);
/// Writes by extension (obj, ply (binary), off, stl), atomically. \throw IOError / InputError
void write_mesh(const std::string& path, const Mesh& m);
/// Whether `path`'s extension is a mesh format lipbench reads.
bool is_mesh_file(const std::string& path);
/// The mesh files directly inside `dir`, sorted by the last number in the file name (numerically:
/// frame_2 before frame_10; ties and names without numbers by name). \throw InputError
std::vector<std::string> list_frame_files(const std::string& dir);

}  // namespace lipbench::io
