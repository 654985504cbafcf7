#pragma once
/// \file ndarray.hpp
/// A numpy array as read from a file (npy, npz, pickle, HDF5...): dtype, shape, order and the
/// raw bytes, which may be owned or point into a memory map. Conversions check the dtype.
///
///   NdArray a = read_npy("x.npy");
///   std::vector<float> v = a.to_float();   // C order, whatever the dtype / endianness / order
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace lipbench::io {

/// Element type of an array. `descr` follows numpy ('<f4', '>f8', '|u1', '|b1', '<i8', '<f2').
struct DType {
  char byteorder = '<';  ///< '<', '>' or '|' (not applicable)
  char kind = 'f';       ///< 'f' float, 'i' signed, 'u' unsigned, 'b' bool
  int itemsize = 4;      ///< bytes
  /// Parses a numpy descr string; '=' and native are taken as little-endian (x86).
  /// \throw FormatError(file, ...) for object, string, structured or unknown dtypes.
  static DType parse(const std::string& descr, const std::string& file);
  std::string descr() const;  ///< canonical form, e.g. "<f4"
};

struct NdArray {
  DType dtype;
  std::vector<int64_t> shape;
  bool fortran_order = false;
  std::shared_ptr<const void> owner;  ///< keeps `bytes` alive
  const uint8_t* bytes = nullptr;     ///< `nbytes` raw bytes, as stored
  size_t nbytes = 0;
  std::string source;                 ///< file (and member) it came from, for errors

  int64_t size() const noexcept;  ///< number of elements (product of shape; 1 for a scalar)
  /// Element values converted, in C (row-major) order; bool converts to 0/1.
  std::vector<float> to_float() const;
  std::vector<double> to_double() const;
  /// \throw FormatError for float dtypes (indices must be integers).
  std::vector<int64_t> to_int64() const;
  /// True when the bytes are already little-endian float32 in C order (zero-copy possible).
  bool is_c_float32() const noexcept;

  /// Builds an owned array from a copy of `data`.
  static NdArray from_bytes(DType dt, std::vector<int64_t> shape, bool fortran, const void* data, size_t n,
                            std::string source);
};

}  // namespace lipbench::io
