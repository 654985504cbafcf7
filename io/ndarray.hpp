#pragma once
/// \file ndarray.hpp
/// A numpy array as read from a file (npy, npz, pickle, HDF5...): dtype, shape, order and the
/// raw bytes, which may be owned or point into a memory map. Conversions check the dtype.
///
///   NdArray a = read_npy("x.npy");
///   std::vector<float> v = a.to_float();   // C order, whatever the dtype / endianness / order
#include <cstddef>
#include <bit>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace lipbench::io {

/// IEEE binary16 → binary32 (exact: every half is representable as a float), for the readers of
/// float16 arrays (npy, safetensors, torch checkpoints).
inline float half_to_float(uint16_t h) noexcept {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t exp = (h >> 10) & 0x1fu;
  const uint32_t mant = h & 0x3ffu;
  if (exp == 0) {
    // zero or subnormal: mant × 2^-24
    float mag = static_cast<float>(mant) * 0x1p-24f;
    return sign ? -mag : mag;
  }
  uint32_t bits = exp == 31 ? (sign | 0x7f800000u | (mant << 13)) : (sign | ((exp + 112u) << 23) | (mant << 13));
  return std::bit_cast<float>(bits);
}

/// Element type of an array. `descr` follows numpy ('<f4', '>f8', '|u1', '|b1', '<i8', '<f2').
/// Supported: kind 'f' (itemsize 2, 4, 8), 'i' and 'u' (1, 2, 4, 8), 'b' (1).
struct DType {
  char byteorder = '<';  ///< '<', '>' or '|' (not applicable: itemsize 1)
  char kind = 'f';       ///< 'f' float, 'i' signed, 'u' unsigned, 'b' bool
  int itemsize = 4;      ///< bytes
  /// Parses a numpy descr string ("<f4", "|b1", ">i8"; the byte-order character may be omitted);
  /// '=' and '|' on multi-byte types are taken as little-endian (x86).
  /// \throw FormatError(file, ...) for object, string, structured, complex, datetime or unknown
  /// dtypes.
  static DType parse(const std::string& descr, const std::string& file);
  std::string descr() const;  ///< canonical form, e.g. "<f4"; itemsize-1 types get '|'
  /// True when the stored byte order differs from the machine's (little-endian).
  bool needs_swap() const noexcept { return byteorder == '>' && itemsize > 1; }
  bool operator==(const DType& o) const noexcept {
    return kind == o.kind && itemsize == o.itemsize && (itemsize == 1 || byteorder == o.byteorder);
  }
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
  /// \throw FormatError(source, ...) when `nbytes` does not match shape × itemsize.
  std::vector<float> to_float() const;
  std::vector<double> to_double() const;
  /// \throw FormatError for float dtypes (indices must be integers) and for uint64 values above
  /// INT64_MAX.
  std::vector<int64_t> to_int64() const;
  /// True when the bytes are already little-endian float32 in C order, 4-byte aligned
  /// (zero-copy possible: `reinterpret_cast<const float*>(bytes)`).
  bool is_c_float32() const noexcept;

  /// Builds an owned array from a copy of `data`.
  static NdArray from_bytes(DType dt, std::vector<int64_t> shape, bool fortran, const void* data, size_t n,
                            std::string source);
};

/// shape × itemsize in bytes; nullopt when a dimension is negative or the product overflows.
std::optional<size_t> shape_nbytes(const std::vector<int64_t>& shape, int itemsize) noexcept;
/// Python spelling of a shape: "()", "(3,)", "(2, 3)".
std::string format_shape(const std::vector<int64_t>& shape);

/// Converts `count` contiguous elements of type `dt` at `src` (any alignment, as stored) to
/// `dst`. Tight loops, one per dtype; the building block of NdArray::to_float for chunked use
/// (e.g. converting a memory-mapped file piece by piece).
void convert_elements(const DType& dt, const uint8_t* src, size_t count, float* dst);
void convert_elements(const DType& dt, const uint8_t* src, size_t count, double* dst);

}  // namespace lipbench::io
