#include "io/ndarray.hpp"

#include <algorithm>
#include <bit>
#include <cstring>
#include <limits>

#include "core/error.hpp"

namespace lipbench::io {
namespace {

static_assert(std::endian::native == std::endian::little, "lipbench assumes a little-endian host");

template <typename U>
inline U bswap(U v) noexcept {
  if constexpr (sizeof(U) == 1) return v;
  if constexpr (sizeof(U) == 2) return static_cast<U>(__builtin_bswap16(v));
  if constexpr (sizeof(U) == 4) return static_cast<U>(__builtin_bswap32(v));
  if constexpr (sizeof(U) == 8) return static_cast<U>(__builtin_bswap64(v));
}

template <size_t N>
struct UintOf;
template <>
struct UintOf<1> { using type = uint8_t; };
template <>
struct UintOf<2> { using type = uint16_t; };
template <>
struct UintOf<4> { using type = uint32_t; };
template <>
struct UintOf<8> { using type = uint64_t; };

// Src is the stored element type; it is loaded through memcpy (the data may be unaligned, e.g.
// inside a zip member) and byte-swapped when Swap.
template <typename Src, bool Swap, typename Dst>
void convert_run(const uint8_t* src, size_t n, Dst* dst) {
  using U = typename UintOf<sizeof(Src)>::type;
  for (size_t i = 0; i < n; ++i) {
    U u;
    std::memcpy(&u, src + i * sizeof(U), sizeof(U));
    if constexpr (Swap) u = bswap(u);
    dst[i] = static_cast<Dst>(std::bit_cast<Src>(u));
  }
}

template <bool Swap, typename Dst>
void convert_half(const uint8_t* src, size_t n, Dst* dst) {
  for (size_t i = 0; i < n; ++i) {
    uint16_t u;
    std::memcpy(&u, src + 2 * i, 2);
    if constexpr (Swap) u = bswap(u);
    dst[i] = static_cast<Dst>(half_to_float(u));
  }
}

template <typename Dst>
void convert_bool(const uint8_t* src, size_t n, Dst* dst) {
  for (size_t i = 0; i < n; ++i) dst[i] = src[i] != 0 ? Dst(1) : Dst(0);
}

template <typename Src, typename Dst>
void convert_endian(const DType& dt, const uint8_t* src, size_t n, Dst* dst) {
  if (dt.needs_swap())
    convert_run<Src, true>(src, n, dst);
  else
    convert_run<Src, false>(src, n, dst);
}

template <typename Dst>
void convert_any(const DType& dt, const uint8_t* src, size_t n, Dst* dst) {
  switch (dt.kind) {
    case 'f':
      if (dt.itemsize == 2) {
        if (dt.needs_swap())
          convert_half<true>(src, n, dst);
        else
          convert_half<false>(src, n, dst);
        return;
      }
      if (dt.itemsize == 4) return convert_endian<float>(dt, src, n, dst);
      if (dt.itemsize == 8) return convert_endian<double>(dt, src, n, dst);
      break;
    case 'i':
      if (dt.itemsize == 1) return convert_endian<int8_t>(dt, src, n, dst);
      if (dt.itemsize == 2) return convert_endian<int16_t>(dt, src, n, dst);
      if (dt.itemsize == 4) return convert_endian<int32_t>(dt, src, n, dst);
      if (dt.itemsize == 8) return convert_endian<int64_t>(dt, src, n, dst);
      break;
    case 'u':
      if (dt.itemsize == 1) return convert_endian<uint8_t>(dt, src, n, dst);
      if (dt.itemsize == 2) return convert_endian<uint16_t>(dt, src, n, dst);
      if (dt.itemsize == 4) return convert_endian<uint32_t>(dt, src, n, dst);
      if (dt.itemsize == 8) return convert_endian<uint64_t>(dt, src, n, dst);
      break;
    case 'b':
      if (dt.itemsize == 1) return convert_bool(src, n, dst);
      break;
    default:
      break;
  }
  // DType::parse never produces other combinations; a hand-built DType may.
  throw FormatError(InputName("array"), "unsupported dtype " + dt.descr());
}

// Reorders a Fortran-order (column-major) array into C order. Fortran order of shape
// (s0..sk) is C order of the reversed shape, so this is a full axis reversal.
template <typename T>
std::vector<T> fortran_to_c(const std::vector<T>& in, const std::vector<int64_t>& shape) {
  std::vector<T> out(in.size());
  const size_t nd = shape.size();
  if (in.empty()) return out;
  if (nd == 2) {
    // Tiled transpose: in is C-order (s1, s0), out is C-order (s0, s1).
    const size_t R = static_cast<size_t>(shape[0]), C = static_cast<size_t>(shape[1]);
    constexpr size_t B = 64;
    for (size_t i0 = 0; i0 < R; i0 += B)
      for (size_t j0 = 0; j0 < C; j0 += B) {
        const size_t i1 = std::min(R, i0 + B), j1 = std::min(C, j0 + B);
        for (size_t i = i0; i < i1; ++i)
          for (size_t j = j0; j < j1; ++j) out[i * C + j] = in[j * R + i];
      }
    return out;
  }
  // General case: odometer over the C-order output index; Fortran strides for the input.
  std::vector<size_t> fstride(nd), idx(nd, 0);
  size_t s = 1;
  for (size_t d = 0; d < nd; ++d) {
    fstride[d] = s;
    s *= static_cast<size_t>(shape[d]);
  }
  const size_t last = nd - 1;
  const size_t inner = static_cast<size_t>(shape[last]);
  size_t o = 0;
  while (o < out.size()) {
    size_t base = 0;
    for (size_t d = 0; d < last; ++d) base += idx[d] * fstride[d];
    for (size_t j = 0; j < inner; ++j) out[o++] = in[base + j * fstride[last]];
    // advance the outer axes
    for (size_t d = last; d-- > 0;) {
      if (++idx[d] < static_cast<size_t>(shape[d])) break;
      idx[d] = 0;
    }
  }
  return out;
}

bool needs_reorder(const NdArray& a) {
  if (!a.fortran_order) return false;
  int non_unit = 0;
  for (int64_t d : a.shape) non_unit += d > 1 ? 1 : 0;
  return non_unit > 1;  // with at most one axis longer than 1, both orders coincide
}

size_t checked_count(const NdArray& a) {
  auto nb = shape_nbytes(a.shape, a.dtype.itemsize);
  if (!nb) throw FormatError(a.source, "array shape " + format_shape(a.shape) + " is invalid or too large");
  if (*nb != a.nbytes || (a.nbytes > 0 && a.bytes == nullptr))
    throw FormatError(a.source, "array of shape " + format_shape(a.shape) + " " + a.dtype.descr() + " needs " +
                                    std::to_string(*nb) + " bytes, has " + std::to_string(a.nbytes));
  return *nb / static_cast<size_t>(a.dtype.itemsize);
}

template <typename Dst>
std::vector<Dst> convert_array(const NdArray& a) {
  const size_t n = checked_count(a);
  std::vector<Dst> out(n);
  try {
    convert_any(a.dtype, a.bytes, n, out.data());
  } catch (const FormatError& e) {
    throw FormatError(a.source, e.located_reason());
  }
  if (needs_reorder(a)) return fortran_to_c(out, a.shape);
  return out;
}

}  // namespace

DType DType::parse(const std::string& descr, const std::string& file) {
  auto fail = [&](const std::string& why) -> DType { throw FormatError(file, "dtype '" + descr + "': " + why); };
  if (descr.empty()) return fail("empty dtype");
  size_t pos = 0;
  char order = '=';
  if (descr[0] == '<' || descr[0] == '>' || descr[0] == '|' || descr[0] == '=') {
    order = descr[0];
    pos = 1;
  }
  if (pos >= descr.size()) return fail("no type code");
  const char kind = descr[pos];
  const std::string rest = descr.substr(pos + 1);
  switch (kind) {
    case 'O': return fail("object arrays (pickled Python objects) are not supported");
    case 'S': case 'a': case 'U': return fail("string arrays are not supported");
    case 'V': return fail("void / structured arrays are not supported");
    case 'c': return fail("complex arrays are not supported");
    case 'M': case 'm': return fail("datetime arrays are not supported");
    case 'f': case 'i': case 'u': case 'b': break;
    default: return fail("unknown type code");
  }
  if (rest.empty() || rest.size() > 2 || !std::all_of(rest.begin(), rest.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return fail("bad item size");
  const int size = std::stoi(rest);
  const bool ok = (kind == 'f' && (size == 2 || size == 4 || size == 8)) ||
                  ((kind == 'i' || kind == 'u') && (size == 1 || size == 2 || size == 4 || size == 8)) ||
                  (kind == 'b' && size == 1);
  if (!ok) return fail("unsupported item size " + rest);
  DType dt;
  dt.kind = kind;
  dt.itemsize = size;
  dt.byteorder = size == 1 ? '|' : (order == '>' ? '>' : '<');
  return dt;
}

std::string DType::descr() const {
  char order = itemsize == 1 ? '|' : (byteorder == '>' ? '>' : '<');
  return std::string(1, order) + kind + std::to_string(itemsize);
}

int64_t NdArray::size() const noexcept {
  uint64_t n = 1;  // unsigned: no undefined behaviour on a hand-built absurd shape
  for (int64_t d : shape) n *= static_cast<uint64_t>(d);
  return static_cast<int64_t>(n);
}

std::vector<float> NdArray::to_float() const { return convert_array<float>(*this); }
std::vector<double> NdArray::to_double() const { return convert_array<double>(*this); }

std::vector<int64_t> NdArray::to_int64() const {
  if (dtype.kind == 'f')
    throw FormatError(source, "expected an integer array, got dtype " + dtype.descr());
  const size_t n = checked_count(*this);
  if (dtype.kind == 'u' && dtype.itemsize == 8) {
    for (size_t i = 0; i < n; ++i) {
      uint64_t u;
      std::memcpy(&u, bytes + 8 * i, 8);
      if (dtype.needs_swap()) u = bswap(u);
      if (u > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()))
        throw FormatError(source, "uint64 value " + std::to_string(u) + " does not fit in int64");
    }
  }
  std::vector<int64_t> out(n);
  switch (dtype.kind) {
    case 'b': convert_bool(bytes, n, out.data()); break;
    case 'i':
    case 'u': {
      // Integer → int64 conversions are exact; reuse the typed loops.
      auto go = [&](auto tag) {
        using Src = decltype(tag);
        if (dtype.needs_swap())
          convert_run<Src, true>(bytes, n, out.data());
        else
          convert_run<Src, false>(bytes, n, out.data());
      };
      const bool s = dtype.kind == 'i';
      switch (dtype.itemsize) {
        case 1: s ? go(int8_t{}) : go(uint8_t{}); break;
        case 2: s ? go(int16_t{}) : go(uint16_t{}); break;
        case 4: s ? go(int32_t{}) : go(uint32_t{}); break;
        case 8: s ? go(int64_t{}) : go(uint64_t{}); break;
        default: throw FormatError(source, "unsupported dtype " + dtype.descr());
      }
      break;
    }
    default: throw FormatError(source, "unsupported dtype " + dtype.descr());
  }
  if (needs_reorder(*this)) return fortran_to_c(out, shape);
  return out;
}

bool NdArray::is_c_float32() const noexcept {
  return dtype.kind == 'f' && dtype.itemsize == 4 && !dtype.needs_swap() && !needs_reorder(*this) &&
         reinterpret_cast<uintptr_t>(bytes) % alignof(float) == 0;
}

NdArray NdArray::from_bytes(DType dt, std::vector<int64_t> shape, bool fortran, const void* data, size_t n,
                            std::string source) {
  NdArray a;
  a.dtype = dt;
  a.shape = std::move(shape);
  a.fortran_order = fortran;
  a.source = std::move(source);
  // Uninitialised storage (no zero-fill before the copy); operator new aligns to 16 bytes.
  std::shared_ptr<uint8_t[]> buf(new uint8_t[n > 0 ? n : 1]);
  if (n > 0) std::memcpy(buf.get(), data, n);
  a.bytes = buf.get();
  a.nbytes = n;
  a.owner = std::shared_ptr<const void>(buf, buf.get());
  return a;
}

std::optional<size_t> shape_nbytes(const std::vector<int64_t>& shape, int itemsize) noexcept {
  if (itemsize <= 0) return std::nullopt;
  for (int64_t d : shape) {
    if (d < 0) return std::nullopt;
    if (d == 0) return size_t{0};  // an empty array, however large the other axes
  }
  size_t n = static_cast<size_t>(itemsize);
  for (int64_t d : shape) {
    if (__builtin_mul_overflow(n, static_cast<size_t>(d), &n)) return std::nullopt;
  }
  return n;
}

std::string format_shape(const std::vector<int64_t>& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ", ";
    s += std::to_string(shape[i]);
  }
  if (shape.size() == 1) s += ",";
  return s + ")";
}

void convert_elements(const DType& dt, const uint8_t* src, size_t count, float* dst) {
  convert_any(dt, src, count, dst);
}
void convert_elements(const DType& dt, const uint8_t* src, size_t count, double* dst) {
  convert_any(dt, src, count, dst);
}

}  // namespace lipbench::io
