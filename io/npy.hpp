#pragma once
/// \file npy.hpp
/// numpy .npy files: versions 1.0–3.0, every numeric dtype of DType, both endians, C and Fortran
/// order. Headers are bounded and shape × itemsize must equal the bytes that follow before
/// anything is allocated.
///
///   NdArray a = read_npy("x.npy");                 // reads into memory
///   NdArray m = map_npy("data_verts.npy");         // memory-mapped, bytes point into the map
///   VertexArray v = load_vertices_npy("seq.npy", 5023);   // (T,V·3) or (T,V,3) → T×V×3 float
///   write_npy("out.npy", data.data(), {T, V * 3});        // <f4, atomic (temp + rename)
#include <cstdint>
#include <string>
#include <vector>

#include "core/vertex_array.hpp"
#include "io/ndarray.hpp"

namespace lipbench::io {

struct NpyHeader {
  DType dtype;
  std::vector<int64_t> shape;
  bool fortran_order = false;
  size_t data_offset = 0;  ///< bytes from the file start to the first element
};

/// Parses the header at the start of `p[0..n)`. \throw FormatError(file, ...)
/// (bad magic, unsupported version, truncated or malformed header, object dtype, size that does not
/// match `n` — the data must be exactly shape×itemsize bytes after the header).
NpyHeader parse_npy_header(const uint8_t* p, size_t n, const std::string& file);

NdArray read_npy(const std::string& path);
NdArray map_npy(const std::string& path);
/// Parses an npy held in memory (e.g. an npz member); `owner` keeps `p` alive.
NdArray parse_npy(const uint8_t* p, size_t n, std::shared_ptr<const void> owner, const std::string& file);

/// Loads a vertex sequence: (T, V·3) or (T, V, 3), any float/int dtype, any order. Zero-copy
/// (memory-mapped) when the file is little-endian float32 in C order; converted otherwise.
/// `expected_vertices` > 0 checks V (error names the file, got vs expected); 0 infers V from a 3-D
/// shape or (T, K) with K % 3 == 0. NaN/Inf are a FormatError naming the file and the frame.
VertexArray load_vertices_npy(const std::string& path, int64_t expected_vertices = 0);

/// Writes little-endian arrays, version 1.0, C order, atomically. \throw IOError
void write_npy(const std::string& path, const float* data, const std::vector<int64_t>& shape);
void write_npy(const std::string& path, const double* data, const std::vector<int64_t>& shape);
void write_npy(const std::string& path, const int64_t* data, const std::vector<int64_t>& shape);
void write_npy(const std::string& path, const int32_t* data, const std::vector<int64_t>& shape);
void write_npy(const std::string& path, const int16_t* data, const std::vector<int64_t>& shape);
/// The bytes of an npy file (header + data), for embedding in other containers.
std::string npy_bytes(const DType& dt, const std::vector<int64_t>& shape, const void* data);

}  // namespace lipbench::io
