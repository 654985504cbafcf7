#include "io/pickle.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <limits>
#include <optional>
#include <string_view>
#include <unordered_map>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/huge_pages.hpp"
#include "io/mapped_file.hpp"

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(LIPBENCH_NO_CLONES)
// GCC 12's AVX-512 intrinsics pass undefined merge sources that -Wmaybe-uninitialized reports
// once inlined: silenced for the header only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop
#define LIPBENCH_LATIN1_AVX512 1
#endif

namespace lipbench::io {

// ============================================================================================
// PyValue

std::string PyValue::kind_name() const {
  switch (v_.index()) {
    case 0: return "None";
    case 1: return "bool";
    case 2: return "int";
    case 3: return "float";
    case 4: return "str";
    case 5: return "bytes";
    case 6: return "list";
    case 7: return "tuple";
    case 8: return "dict";
    case 9: return "ndarray";
    case 10: return "tensor";
    case 11: return "object";
    default: return "?";
  }
}

namespace {
[[noreturn]] void kind_mismatch(const char* want, const PyValue& v) {
  throw FormatError(InputName("pickle value"), std::string("expected ") + want + ", got " + v.kind_name());
}
}  // namespace

bool PyValue::as_bool() const {
  if (auto p = std::get_if<bool>(&v_)) return *p;
  kind_mismatch("bool", *this);
}
int64_t PyValue::as_int() const {
  if (auto p = std::get_if<int64_t>(&v_)) return *p;
  if (auto p = std::get_if<bool>(&v_)) return *p ? 1 : 0;
  kind_mismatch("int", *this);
}
double PyValue::as_float() const {
  if (auto p = std::get_if<double>(&v_)) return *p;
  if (auto p = std::get_if<int64_t>(&v_)) return static_cast<double>(*p);
  kind_mismatch("float", *this);
}
const std::string& PyValue::as_str() const {
  if (auto p = std::get_if<std::string>(&v_)) return *p;
  kind_mismatch("str", *this);
}
const std::string& PyValue::as_bytes() const {
  if (auto p = std::get_if<Bytes>(&v_)) return p->data;
  kind_mismatch("bytes", *this);
}
const PyValue::List& PyValue::as_list() const {
  if (auto p = std::get_if<std::shared_ptr<List>>(&v_)) return **p;
  kind_mismatch("list", *this);
}
const std::vector<PyValue>& PyValue::as_tuple() const {
  if (auto p = std::get_if<std::shared_ptr<Tuple>>(&v_)) return (*p)->items;
  kind_mismatch("tuple", *this);
}
const PyValue::Dict& PyValue::as_dict() const {
  if (auto p = std::get_if<std::shared_ptr<Dict>>(&v_)) return **p;
  kind_mismatch("dict", *this);
}
const NdArray& PyValue::as_array() const {
  if (auto p = std::get_if<std::shared_ptr<NdArray>>(&v_)) return **p;
  kind_mismatch("ndarray", *this);
}
PyValue::PyValue(OpaqueObject o) : v_(std::make_shared<OpaqueObject>(std::move(o))) {}
const TorchTensorRef& PyValue::as_tensor() const {
  if (auto p = std::get_if<std::shared_ptr<TorchTensorRef>>(&v_)) return **p;
  kind_mismatch("tensor", *this);
}
const OpaqueObject& PyValue::as_object() const {
  if (auto p = std::get_if<std::shared_ptr<OpaqueObject>>(&v_)) return **p;
  kind_mismatch("object", *this);
}
const PyValue* PyValue::get(const std::string& key) const {
  auto p = std::get_if<std::shared_ptr<Dict>>(&v_);
  if (!p) return nullptr;
  // The last pair wins, as in Python, where a repeated key overwrites the earlier value.
  for (auto it = (*p)->rbegin(); it != (*p)->rend(); ++it)
    if (it->first.is_str() && it->first.as_str() == key) return &it->second;
  return nullptr;
}

// ============================================================================================
// text helpers

namespace {

void append_utf8(std::string& out, uint32_t cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xC0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xE0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  }
}

std::string latin1_to_utf8(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) append_utf8(out, static_cast<uint8_t>(c));
  return out;
}

/// Decodes one UTF-8 sequence at s[i]; strict (no overlongs, surrogates or > U+10FFFF).
/// Returns false on malformed input.
bool next_utf8(std::string_view s, size_t& i, uint32_t& cp) {
  const auto b = [&](size_t k) { return static_cast<uint8_t>(s[k]); };
  const uint8_t c = b(i);
  size_t len;
  uint32_t min;
  if (c < 0x80) {
    cp = c;
    ++i;
    return true;
  } else if ((c & 0xE0) == 0xC0) {
    len = 2, cp = c & 0x1Fu, min = 0x80;
  } else if ((c & 0xF0) == 0xE0) {
    len = 3, cp = c & 0x0Fu, min = 0x800;
  } else if ((c & 0xF8) == 0xF0) {
    len = 4, cp = c & 0x07u, min = 0x10000;
  } else {
    return false;
  }
  if (s.size() - i < len) return false;
  for (size_t k = 1; k < len; ++k) {
    if ((b(i + k) & 0xC0) != 0x80) return false;
    cp = (cp << 6) | (b(i + k) & 0x3Fu);
  }
  if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return false;
  i += len;
  return true;
}

/// Decodes `s`, UTF-8 made of U+0000..U+00FF only (what numpy's array data pickled as a latin1
/// str is), into one byte per character at `out` (room for s.size() bytes); the number written,
/// or -1 when `s` holds anything else (another character, or invalid UTF-8: the caller then takes
/// the general path, which says what is wrong). Branch-free per character: such data is random.
int64_t latin1_from_utf8_scalar(std::string_view s, char* out) {
  const auto* p = reinterpret_cast<const uint8_t*>(s.data());
  const size_t n = s.size();
  size_t i = 0, j = 0;
  uint32_t bad = 0;
  while (i + 1 < n) {
    const uint32_t c = p[i], d = p[i + 1];
    const uint32_t hi = c >> 7;  // a lead byte: it must be 0xC2 or 0xC3, then a continuation byte
    bad |= hi & (static_cast<uint32_t>((c & 0xFEu) != 0xC2u) | static_cast<uint32_t>((d & 0xC0u) != 0x80u));
    const uint32_t two = ((c & 0x1Fu) << 6) | (d & 0x3Fu);
    if (out) out[j] = static_cast<char>(hi ? two : c);
    ++j;
    i += 1 + hi;
  }
  if (i < n) {
    if (p[i] >= 0x80) return -1;
    if (out) out[j] = static_cast<char>(p[i]);
    ++j;
  }
  return bad ? -1 : static_cast<int64_t>(j);
}

/// BINUNICODE strings at least this long are decoded to latin1 when read (Obj::latin1).
constexpr uint64_t kEagerLatin1 = 4096;

#ifdef LIPBENCH_LATIN1_AVX512
/// latin1_from_utf8 64 bytes a step (AVX-512 BW + VBMI2), the same result: the string is valid
/// exactly when every byte is ASCII, a lead C2/C3 or a continuation 80-BF, the continuations are
/// exactly the bytes after a lead, and the last byte is not a lead. A continuation after C3 gains
/// 0x40 (C3 xx → xx + 0x40, C2 xx → xx); the leads are squeezed out (vpcompressb), order kept.
__attribute__((target("avx512f,avx512bw,avx512vbmi2"))) int64_t latin1_from_utf8_avx512(std::string_view s, char* out) {
  const auto* p = reinterpret_cast<const uint8_t*>(s.data());
  const size_t n = s.size();
  const __m512i xFE = _mm512_set1_epi8(static_cast<char>(0xFE)), xC0 = _mm512_set1_epi8(static_cast<char>(0xC0));
  const __m512i xC2 = _mm512_set1_epi8(static_cast<char>(0xC2)), xC3 = _mm512_set1_epi8(static_cast<char>(0xC3));
  const __m512i x80 = _mm512_set1_epi8(static_cast<char>(0x80)), x40 = _mm512_set1_epi8(0x40);
  uint64_t bad = 0, lead_in = 0, c3_in = 0;
  size_t i = 0, j = 0;
  while (i < n) {
    const size_t m = std::min<size_t>(64, n - i);
    const __mmask64 in = m == 64 ? ~__mmask64{0} : ((__mmask64{1} << m) - 1);
    const __m512i b = _mm512_maskz_loadu_epi8(in, p + i);  // beyond the end: zeros, ASCII
    const __mmask64 lead = _mm512_cmpeq_epi8_mask(_mm512_and_si512(b, xFE), xC2);
    const __mmask64 cont = _mm512_cmpeq_epi8_mask(_mm512_and_si512(b, xC0), x80);
    const __mmask64 ascii = _mm512_cmplt_epu8_mask(b, x80);
    const __mmask64 c3 = _mm512_cmpeq_epi8_mask(b, xC3);
    bad |= ~(lead | cont | ascii);
    bad |= cont ^ ((lead << 1) | lead_in);  // also a lead as the last byte: the zero after it
    const __mmask64 after_c3 = (c3 << 1) | c3_in;
    lead_in = lead >> 63;
    c3_in = c3 >> 63;
    const __mmask64 keep = ~lead & in;
    const auto count = static_cast<unsigned>(std::popcount(keep));
    if (out) {
      const __m512i v = _mm512_mask_blend_epi8(after_c3, b, _mm512_or_si512(b, x40));
      const __m512i packed = _mm512_maskz_compress_epi8(keep, v);
      _mm512_mask_storeu_epi8(out + j, count == 64 ? ~__mmask64{0} : ((__mmask64{1} << count) - 1), packed);
    }
    j += count;
    i += m;
  }
  return (bad | lead_in) ? -1 : static_cast<int64_t>(j);
}
#endif

int64_t latin1_from_utf8(std::string_view s, char* out) {
#ifdef LIPBENCH_LATIN1_AVX512
  static const bool wide = [] {
    __builtin_cpu_init();
    return std::getenv("LIPBENCH_NO_AVX512") == nullptr && __builtin_cpu_supports("avx512bw") &&
           __builtin_cpu_supports("avx512vbmi2");
  }();
  if (wide && s.size() >= 64) return latin1_from_utf8_avx512(s, out);
#endif
  return latin1_from_utf8_scalar(s, out);
}

bool valid_utf8(std::string_view s) {
  if (s.size() > 64 && latin1_from_utf8(s, nullptr) >= 0) return true;
  size_t i = 0;
  uint32_t cp;
  while (i < s.size())
    if (!next_utf8(s, i, cp)) return false;
  return true;
}

/// A name or string for an error message: printable ASCII kept, the rest escaped, length capped.
std::string printable(std::string_view s) {
  std::string out;
  for (size_t i = 0; i < s.size() && out.size() < 120; ++i) {
    const auto c = static_cast<uint8_t>(s[i]);
    if (c >= 0x20 && c < 0x7F && c != '\\') {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  if (out.size() >= 120) out += "...";
  return out;
}

int hex_digit(uint8_t c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string_view trim(std::string_view s) {
  const auto ws = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; };
  while (!s.empty() && ws(s.front())) s.remove_prefix(1);
  while (!s.empty() && ws(s.back())) s.remove_suffix(1);
  return s;
}

// ============================================================================================
// the unpickler

const char* op_name(uint8_t op) {
  switch (op) {
    case '(': return "MARK";
    case '.': return "STOP";
    case '0': return "POP";
    case '1': return "POP_MARK";
    case '2': return "DUP";
    case 'F': return "FLOAT";
    case 'I': return "INT";
    case 'J': return "BININT";
    case 'K': return "BININT1";
    case 'L': return "LONG";
    case 'M': return "BININT2";
    case 'N': return "NONE";
    case 'P': return "PERSID";
    case 'Q': return "BINPERSID";
    case 'R': return "REDUCE";
    case 'S': return "STRING";
    case 'T': return "BINSTRING";
    case 'U': return "SHORT_BINSTRING";
    case 'V': return "UNICODE";
    case 'X': return "BINUNICODE";
    case 'a': return "APPEND";
    case 'b': return "BUILD";
    case 'c': return "GLOBAL";
    case 'd': return "DICT";
    case '}': return "EMPTY_DICT";
    case 'e': return "APPENDS";
    case 'g': return "GET";
    case 'h': return "BINGET";
    case 'i': return "INST";
    case 'j': return "LONG_BINGET";
    case 'l': return "LIST";
    case ']': return "EMPTY_LIST";
    case 'o': return "OBJ";
    case 'p': return "PUT";
    case 'q': return "BINPUT";
    case 'r': return "LONG_BINPUT";
    case 's': return "SETITEM";
    case 't': return "TUPLE";
    case ')': return "EMPTY_TUPLE";
    case 'u': return "SETITEMS";
    case 'G': return "BINFLOAT";
    case 0x80: return "PROTO";
    case 0x81: return "NEWOBJ";
    case 0x82: return "EXT1";
    case 0x83: return "EXT2";
    case 0x84: return "EXT4";
    case 0x85: return "TUPLE1";
    case 0x86: return "TUPLE2";
    case 0x87: return "TUPLE3";
    case 0x88: return "NEWTRUE";
    case 0x89: return "NEWFALSE";
    case 0x8a: return "LONG1";
    case 0x8b: return "LONG4";
    case 'B': return "BINBYTES";
    case 'C': return "SHORT_BINBYTES";
    case 0x8c: return "SHORT_BINUNICODE";
    case 0x8d: return "BINUNICODE8";
    case 0x8e: return "BINBYTES8";
    case 0x8f: return "EMPTY_SET";
    case 0x90: return "ADDITEMS";
    case 0x91: return "FROZENSET";
    case 0x92: return "NEWOBJ_EX";
    case 0x93: return "STACK_GLOBAL";
    case 0x94: return "MEMOIZE";
    case 0x95: return "FRAME";
    case 0x96: return "BYTEARRAY8";
    case 0x97: return "NEXT_BUFFER";
    case 0x98: return "READONLY_BUFFER";
    default: return nullptr;
  }
}

/// The globals a pickle may name. Everything else is refused by name at GLOBAL/STACK_GLOBAL/INST,
/// before anything could use it.
enum class GlobalId : uint8_t {
  Reconstruct, NdArrayClass, DtypeClass, Scalar, FromBuffer, CodecsEncode, BytesClass,
  // PyTorch mode only (parse_torch_pickle)
  OrderedDict, RebuildTensorV2, RebuildTensor, RebuildParameter, RebuildParameterWithState, Storage, TorchSize,
  CopyregReconstructor, SetClass, DefaultDict, RecordedCall, Opaque,
  // face-model files (FLAME 2020's generic_model.pkl): recorded, never imported or called
  ChumpyCh, SparseMatrix, ObjectClass
};

/// The classes of face-model files that an instance may be created of (NEWOBJ or
/// copyreg._reconstructor) outside PyTorch mode: chumpy arrays and scipy sparse matrices.
bool model_class(GlobalId id) { return id == GlobalId::ChumpyCh || id == GlobalId::SparseMatrix; }

std::optional<GlobalId> allowed_global(std::string_view module, std::string_view name) {
  struct Entry {
    const char* module;
    const char* name;
    GlobalId id;
  };
  static const Entry table[] = {
      {"numpy.core.multiarray", "_reconstruct", GlobalId::Reconstruct},
      {"numpy._core.multiarray", "_reconstruct", GlobalId::Reconstruct},
      {"numpy", "ndarray", GlobalId::NdArrayClass},
      {"numpy", "dtype", GlobalId::DtypeClass},
      {"numpy.core.multiarray", "scalar", GlobalId::Scalar},
      {"numpy._core.multiarray", "scalar", GlobalId::Scalar},
      // numpy's protocol-5 form: _frombuffer(bytearray, dtype, shape, order)
      {"numpy.core.numeric", "_frombuffer", GlobalId::FromBuffer},
      {"numpy._core.numeric", "_frombuffer", GlobalId::FromBuffer},
      // Python 3's way of writing bytes in protocols 0-2: _codecs.encode(str, 'latin1')
      {"_codecs", "encode", GlobalId::CodecsEncode},
      // ...and of writing b'' there: bytes() with no arguments (anything else is refused)
      {"__builtin__", "bytes", GlobalId::BytesClass},
      {"builtins", "bytes", GlobalId::BytesClass},
      // Face-model files (FLAME 2020's generic_model.pkl, written by Python 2): chumpy arrays
      // (a Ch whose state holds the array in 'x' and a set), scipy sparse matrices (state: shape,
      // data, indices, indptr) under scipy's old and new module names. An instance of these is
      // recorded with its state; nothing is imported or called. A Ch reads as its array.
      {"chumpy.ch", "Ch", GlobalId::ChumpyCh},
      {"scipy.sparse.csc", "csc_matrix", GlobalId::SparseMatrix},
      {"scipy.sparse._csc", "csc_matrix", GlobalId::SparseMatrix},
      {"scipy.sparse.csr", "csr_matrix", GlobalId::SparseMatrix},
      {"scipy.sparse._csr", "csr_matrix", GlobalId::SparseMatrix},
      // set([...]) in protocols 0-3 (chumpy's state; an nn.Module's _non_persistent_buffers_set): read as a list
      {"builtins", "set", GlobalId::SetClass},
      {"__builtin__", "set", GlobalId::SetClass},
      {"builtins", "frozenset", GlobalId::SetClass},
      {"__builtin__", "frozenset", GlobalId::SetClass},
      // copyreg._reconstructor(cls, object, None): how protocols 0-1 create an instance without
      // calling its class (only of the classes above outside PyTorch mode)
      {"copyreg", "_reconstructor", GlobalId::CopyregReconstructor},
      {"copy_reg", "_reconstructor", GlobalId::CopyregReconstructor},
      {"builtins", "object", GlobalId::ObjectClass},
      {"__builtin__", "object", GlobalId::ObjectClass},
  };
  for (const Entry& e : table)
    if (module == e.module && name == e.name) return e.id;
  return std::nullopt;
}

/// PyTorch mode: the globals torch.save writes for a state_dict. `dtype` is set for the storage
/// types (safetensors spelling).
std::optional<GlobalId> torch_global(std::string_view module, std::string_view name, std::string& dtype) {
  struct Entry {
    const char* module;
    const char* name;
    GlobalId id;
  };
  static const Entry table[] = {
      {"collections", "OrderedDict", GlobalId::OrderedDict},
      {"torch._utils", "_rebuild_tensor_v2", GlobalId::RebuildTensorV2},
      {"torch._utils", "_rebuild_tensor", GlobalId::RebuildTensor},
      {"torch._utils", "_rebuild_parameter", GlobalId::RebuildParameter},
      {"torch._utils", "_rebuild_parameter_with_state", GlobalId::RebuildParameterWithState},
      {"torch", "Size", GlobalId::TorchSize},
      // collections.defaultdict(factory) + SETITEMS: read as a dict (the factory is not called)
      {"collections", "defaultdict", GlobalId::DefaultDict},
      // value classes whose constructors only store their arguments, as Lightning's
      // hyper-parameters hold them: recorded as an opaque object with the arguments as its state,
      // never called
      {"pathlib", "PosixPath", GlobalId::RecordedCall},
      {"pathlib", "WindowsPath", GlobalId::RecordedCall},
      {"pathlib", "PurePosixPath", GlobalId::RecordedCall},
      {"pathlib", "PureWindowsPath", GlobalId::RecordedCall},
      {"datetime", "datetime", GlobalId::RecordedCall},
      {"datetime", "date", GlobalId::RecordedCall},
      {"datetime", "timedelta", GlobalId::RecordedCall},
      {"torch", "device", GlobalId::RecordedCall},
  };
  for (const Entry& e : table)
    if (module == e.module && name == e.name) return e.id;
  struct StorageEntry {
    const char* name;
    const char* dtype;
  };
  static const StorageEntry storages[] = {
      {"FloatStorage", "F32"}, {"DoubleStorage", "F64"}, {"HalfStorage", "F16"}, {"BFloat16Storage", "BF16"},
      {"LongStorage", "I64"},  {"IntStorage", "I32"},    {"ShortStorage", "I16"}, {"CharStorage", "I8"},
      {"ByteStorage", "U8"},   {"BoolStorage", "BOOL"},
  };
  if (module == "torch")
    for (const StorageEntry& e : storages)
      if (name == e.name) {
        dtype = e.dtype;
        return GlobalId::Storage;
      }
  return std::nullopt;
}

enum class VT : uint8_t { None, Bool, Int, Float, Ref };

/// A stack or memo slot: an immediate scalar or a reference to a heap object. Heap objects have
/// reference semantics, as in Python (a memoized dict filled later is the same dict).
struct Val {
  VT t = VT::None;
  union {
    int64_t i = 0;
    bool b;
    double f;
    uint32_t ref;
  };
};

enum class OK : uint8_t { Str, Py2Str, Bytes, List, Tuple, Dict, Global, DType, ArrayStub, Array, Storage, Tensor, Instance };

const char* ok_name(OK k) {
  switch (k) {
    case OK::Str: return "str";
    case OK::Py2Str: return "str";
    case OK::Bytes: return "bytes";
    case OK::List: return "list";
    case OK::Tuple: return "tuple";
    case OK::Dict: return "dict";
    case OK::Global: return "global";
    case OK::DType: return "numpy dtype";
    case OK::ArrayStub: return "numpy array";
    case OK::Array: return "numpy array";
    case OK::Storage: return "torch storage";
    case OK::Tensor: return "torch tensor";
    case OK::Instance: return "object";
  }
  return "?";
}

struct Obj {
  OK kind = OK::Str;
  // Str (UTF-8), Py2Str (raw bytes, latin1 when read as text) and Bytes: a view into the input
  // when `view` is set, else `own`.
  const uint8_t* view = nullptr;
  size_t view_len = 0;
  std::shared_ptr<const uint8_t> hold;  // keeps `view` alive when it points into a decoded buffer
  std::string own;
  // Str of at least kEagerLatin1 bytes whose characters all fit latin1: the latin1 bytes, decoded
  // when the string was read (the check that it is valid UTF-8 and the decoding in one pass; numpy
  // arrays of Python 3 pickles at protocol 2 carry their data so).
  std::shared_ptr<const uint8_t> latin1;
  size_t latin1_len = 0;
  std::vector<Val> items;  // List, Tuple; Dict: k0 v0 k1 v1 ...
  GlobalId global{};
  std::string name;     // Global: "module.name"
  DType dtype;          // DType
  std::string typestr;  // DType: "f8" (kind and size, without byte order)
  std::shared_ptr<NdArray> array;  // Array
  // Storage: name = storage type, typestr = dtype ("F32"), own = key, text2 = location, numel
  // Tensor: tensor; Instance: name = class, items (dict pairs), list_items, state
  std::string text2;
  int64_t numel = 0;
  std::shared_ptr<TorchTensorRef> tensor;
  std::vector<Val> list_items;
  Val state;
  bool has_state = false;

  std::string_view text() const {
    return view ? std::string_view(reinterpret_cast<const char*>(view), view_len) : std::string_view(own);
  }
};

class Parser {
 public:
  Parser(const uint8_t* p, size_t n, const std::string& file, const PickleLimits& limits, bool torch)
      : p_(p), n_(n), file_(file), limits_(limits), torch_(torch) {
    // Copies the pickle may make of its own data (arrays, _codecs.encode results). A real pickle
    // needs at most about twice its size; repeated references to one big string must not turn a
    // small file into a huge allocation.
    budget_ = 2 * n + (size_t{1} << 20);
  }

  /// Arrays whose bytes lie in the pickle's own data share `owner` (the memory map that data is)
  /// instead of copying them.
  void share_data(std::shared_ptr<const void> owner) { data_owner_ = std::move(owner); }

  PyValue run() {
    for (;;) {
      if (pos_ >= n_) fail("truncated pickle at byte " + std::to_string(n_) + ": no STOP opcode");
      op_pos_ = pos_;
      op_ = p_[pos_++];
      if (step()) break;
    }
    Val root = pop();
    cache_.resize(objs_.size());
    height_.assign(objs_.size(), 0);
    state_.assign(objs_.size(), 0);
    size_t h = 0;
    return convert(root, 0, h);
  }

 private:
  const uint8_t* p_;
  size_t n_;
  std::shared_ptr<const void> data_owner_;
  size_t pos_ = 0;
  size_t op_pos_ = 0;
  uint8_t op_ = 0;
  const std::string& file_;
  PickleLimits limits_;
  bool torch_ = false;  // parse_torch_pickle
  size_t budget_;
  std::vector<Val> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint64_t, Val> memo_;
  std::deque<Obj> objs_;  // deque: references stay valid while objects are added
  // conversion state
  std::vector<std::optional<PyValue>> cache_;
  std::vector<size_t> height_;
  std::vector<uint8_t> state_;  // 0 new, 1 in progress, 2 done

  // ---- errors and input -----------------------------------------------------------------------
  [[noreturn]] void fail(const std::string& why) const { throw FormatError(file_, why); }
  std::string where() const {
    const char* nm = op_name(op_);
    return std::string(nm ? nm : "opcode") + " at byte " + std::to_string(op_pos_);
  }
  [[noreturn]] void fail_op(const std::string& why) const { fail(where() + ": " + why); }

  const uint8_t* take(uint64_t k) {
    const size_t rem = n_ - pos_;
    if (k > rem)
      fail("truncated pickle at byte " + std::to_string(n_) + ": " + where() + " needs " + std::to_string(k) +
           " bytes, " + std::to_string(rem) + " remain");
    const uint8_t* q = p_ + pos_;
    pos_ += static_cast<size_t>(k);
    return q;
  }
  uint64_t le(size_t k) {
    const uint8_t* q = take(k);
    uint64_t v = 0;
    for (size_t j = 0; j < k; ++j) v |= static_cast<uint64_t>(q[j]) << (8 * j);
    return v;
  }
  int64_t le_signed32() { return static_cast<int32_t>(static_cast<uint32_t>(le(4))); }
  /// The bytes up to (not including) the next '\n'; consumes the newline.
  std::string_view line() {
    const void* nl = std::memchr(p_ + pos_, '\n', n_ - pos_);
    if (!nl)
      fail("truncated pickle at byte " + std::to_string(n_) + ": " + where() + " has no end of line");
    const size_t len = static_cast<size_t>(static_cast<const uint8_t*>(nl) - (p_ + pos_));
    std::string_view s(reinterpret_cast<const char*>(p_ + pos_), len);
    pos_ += len + 1;
    return s;
  }
  void charge(size_t k) {
    if (k > budget_)
      fail_op("the pickle copies its own data far beyond its size (repeated references to large "
              "data); refusing to allocate");
    budget_ -= k;
  }

  // ---- stack ----------------------------------------------------------------------------------
  size_t fence() const { return marks_.empty() ? 0 : marks_.back(); }
  void push(Val v) {
    if (stack_.size() >= limits_.max_stack)
      fail_op("pickle stack exceeds " + std::to_string(limits_.max_stack) + " entries (PickleLimits::max_stack)");
    stack_.push_back(v);
  }
  Val pop() {
    if (stack_.size() <= fence())
      fail_op(marks_.empty() ? "stack underflow (no value to take)" : "stack underflow (MARK mismatch: no value above the MARK)");
    Val v = stack_.back();
    stack_.pop_back();
    return v;
  }
  Val& top() {
    if (stack_.size() <= fence())
      fail_op(marks_.empty() ? "stack underflow (no value to take)" : "stack underflow (MARK mismatch: no value above the MARK)");
    return stack_.back();
  }
  std::vector<Val> pop_mark() {
    if (marks_.empty()) fail_op("no MARK before it (MARK mismatch)");
    const size_t m = marks_.back();
    marks_.pop_back();
    std::vector<Val> items(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m);
    return items;
  }

  // ---- objects --------------------------------------------------------------------------------
  Val new_obj(OK kind, Obj** out = nullptr) {
    if (objs_.size() >= std::numeric_limits<uint32_t>::max()) fail_op("too many objects");
    objs_.emplace_back();
    objs_.back().kind = kind;
    if (out) *out = &objs_.back();
    Val v;
    v.t = VT::Ref;
    v.ref = static_cast<uint32_t>(objs_.size() - 1);
    return v;
  }
  Val text_obj(OK kind, const uint8_t* q, size_t len) {
    Obj* o;
    Val v = new_obj(kind, &o);
    o->view = q;
    o->view_len = len;
    return v;
  }
  Val text_obj(OK kind, std::string s) {
    Obj* o;
    Val v = new_obj(kind, &o);
    o->own = std::move(s);
    return v;
  }
  Obj* as_obj(const Val& v) { return v.t == VT::Ref ? &objs_[v.ref] : nullptr; }
  std::string kind_of(const Val& v) {
    switch (v.t) {
      case VT::None: return "None";
      case VT::Bool: return "bool";
      case VT::Int: return "int";
      case VT::Float: return "float";
      case VT::Ref: {
        const Obj& o = objs_[v.ref];
        return o.kind == OK::Global ? "global '" + o.name + "'" : ok_name(o.kind);
      }
    }
    return "?";
  }
  Obj& expect(const Val& v, OK kind, const char* what) {
    Obj* o = as_obj(v);
    if (!o || o->kind != kind) fail_op(std::string(what) + " must be a " + ok_name(kind) + ", got " + kind_of(v));
    return *o;
  }
  static Val make_int(int64_t i) {
    Val v;
    v.t = VT::Int;
    v.i = i;
    return v;
  }
  static Val make_bool(bool b) {
    Val v;
    v.t = VT::Bool;
    v.b = b;
    return v;
  }
  static Val make_float(double f) {
    Val v;
    v.t = VT::Float;
    v.f = f;
    return v;
  }

  // ---- scalar decoding ------------------------------------------------------------------------
  int64_t parse_int_text(std::string_view s) {
    s = trim(s);
    const std::string shown(s);
    bool neg = false;
    if (!s.empty() && (s[0] == '+' || s[0] == '-')) {
      neg = s[0] == '-';
      s.remove_prefix(1);
    }
    if (s.empty()) fail_op("'" + printable(shown) + "' is not an integer");
    uint64_t mag = 0;
    for (char c : s) {
      if (c == '_') continue;
      if (c < '0' || c > '9') fail_op("'" + printable(shown) + "' is not an integer");
      const auto d = static_cast<uint64_t>(c - '0');
      if (mag > (std::numeric_limits<uint64_t>::max() - d) / 10) mag = std::numeric_limits<uint64_t>::max();
      else mag = mag * 10 + d;
    }
    const uint64_t lim = neg ? (uint64_t{1} << 63) : (uint64_t{1} << 63) - 1;
    if (mag > lim) fail_op("integer " + printable(shown) + " does not fit in 64 bits (lipbench supports int64)");
    return neg ? static_cast<int64_t>(0 - mag) : static_cast<int64_t>(mag);
  }
  double parse_float_text(std::string_view s) {
    s = trim(s);
    const std::string shown(s);
    bool neg = false;
    if (!s.empty() && (s[0] == '+' || s[0] == '-')) {
      neg = s[0] == '-';
      s.remove_prefix(1);
    }
    if (!s.empty() && s[0] == '-') fail_op("'" + printable(shown) + "' is not a float");
    double d = 0;
    auto r = std::from_chars(s.data(), s.data() + s.size(), d, std::chars_format::general);
    if (s.empty() || r.ec == std::errc::invalid_argument || r.ptr != s.data() + s.size())
      fail_op("'" + printable(shown) + "' is not a float");
    if (r.ec == std::errc::result_out_of_range) {
      // from_chars refuses literals beyond the double range; Python (like strtod) gives inf or 0.
      d = std::strtod(std::string(s).c_str(), nullptr);
    }
    return neg ? -d : d;
  }
  /// LONG1/LONG4 payload: little-endian two's complement.
  int64_t decode_long(const uint8_t* q, size_t len) {
    if (len == 0) return 0;
    const bool negative = (q[len - 1] & 0x80) != 0;
    const uint8_t ext = negative ? 0xFF : 0x00;
    for (size_t j = 8; j < len; ++j)
      if (q[j] != ext) fail_op("integer of " + std::to_string(len) + " bytes does not fit in 64 bits (lipbench supports int64)");
    if (len > 8 && ((q[7] & 0x80) != 0) != negative)
      fail_op("integer of " + std::to_string(len) + " bytes does not fit in 64 bits (lipbench supports int64)");
    uint64_t u = negative ? ~uint64_t{0} : 0;
    const size_t k = std::min<size_t>(len, 8);
    for (size_t j = 0; j < k; ++j) {
      u &= ~(uint64_t{0xFF} << (8 * j));
      u |= static_cast<uint64_t>(q[j]) << (8 * j);
    }
    return static_cast<int64_t>(u);
  }
  /// Python's codecs.escape_decode, which pickle applies to STRING arguments.
  std::string escape_decode(std::string_view s) {
    std::string out;
    out.reserve(s.size());
    size_t i = 0;
    while (i < s.size()) {
      const auto c = static_cast<uint8_t>(s[i++]);
      if (c != '\\') {
        out += static_cast<char>(c);
        continue;
      }
      if (i >= s.size()) fail_op("STRING ends with a lone backslash (\"Trailing \\ in string\")");
      const auto e = static_cast<uint8_t>(s[i++]);
      switch (e) {
        case '\n': break;
        case '\\': out += '\\'; break;
        case '\'': out += '\''; break;
        case '"': out += '"'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 't': out += '\t'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 'v': out += '\v'; break;
        case 'a': out += '\a'; break;
        case '0': case '1': case '2': case '3': case '4': case '5': case '6': case '7': {
          unsigned v = e - '0';
          for (int k = 0; k < 2 && i < s.size() && s[i] >= '0' && s[i] <= '7'; ++k) v = v * 8 + static_cast<unsigned>(s[i++] - '0');
          out += static_cast<char>(v & 0xFF);  // Python keeps the low byte of \400..\777
          break;
        }
        case 'x': {
          int h1 = i < s.size() ? hex_digit(static_cast<uint8_t>(s[i])) : -1;
          int h2 = i + 1 < s.size() ? hex_digit(static_cast<uint8_t>(s[i + 1])) : -1;
          if (h1 < 0 || h2 < 0) fail_op("invalid \\x escape in STRING");
          out += static_cast<char>(h1 * 16 + h2);
          i += 2;
          break;
        }
        default:  // unknown escapes are kept, backslash included
          out += '\\';
          out += static_cast<char>(e);
      }
    }
    return out;
  }
  /// Python's raw-unicode-escape decoding (UNICODE): bytes are latin1 code points except
  /// \uXXXX / \UXXXXXXXX after an odd run of backslashes. Returns UTF-8.
  std::string raw_unicode_escape(std::string_view s) {
    std::string out;
    out.reserve(s.size());
    size_t i = 0;
    while (i < s.size()) {
      const auto c = static_cast<uint8_t>(s[i]);
      if (c != '\\') {
        append_utf8(out, c);
        ++i;
        continue;
      }
      size_t j = i;
      while (j < s.size() && s[j] == '\\') ++j;
      const size_t run = j - i;
      const bool esc = (run % 2 == 1) && j < s.size() && (s[j] == 'u' || s[j] == 'U');
      out.append(esc ? run - 1 : run, '\\');
      i = j;
      if (!esc) continue;
      const size_t count = s[j] == 'u' ? 4 : 8;
      ++i;
      uint32_t cp = 0;
      for (size_t k = 0; k < count; ++k) {
        const int h = i + k < s.size() ? hex_digit(static_cast<uint8_t>(s[i + k])) : -1;
        if (h < 0) fail_op(count == 4 ? "truncated \\uXXXX escape in UNICODE" : "truncated \\UXXXXXXXX escape in UNICODE");
        cp = cp * 16 + static_cast<uint32_t>(h);
      }
      i += count;
      if (cp > 0x10FFFF) fail_op("\\Uxxxxxxxx escape out of range in UNICODE");
      if (cp >= 0xD800 && cp <= 0xDFFF) fail_op("UNICODE holds a lone surrogate, which lipbench does not support");
      append_utf8(out, cp);
    }
    return out;
  }

  // ---- values as arguments --------------------------------------------------------------------
  /// A str-ish argument (descr, byte order, encoding, order) as text.
  std::string text_arg(const Val& v, const char* what) {
    Obj* o = as_obj(v);
    if (!o || (o->kind != OK::Str && o->kind != OK::Py2Str && o->kind != OK::Bytes))
      fail_op(std::string(what) + " must be a string, got " + kind_of(v));
    return o->kind == OK::Py2Str ? latin1_to_utf8(o->text()) : std::string(o->text());
  }
  int64_t int_arg(const Val& v, const char* what) {
    if (v.t == VT::Int) return v.i;
    if (v.t == VT::Bool) return v.b ? 1 : 0;
    fail_op(std::string(what) + " must be an int, got " + kind_of(v));
  }
  /// Raw bytes of a data argument: bytes, a Python-2 str (its raw bytes) or a str (encoded as
  /// latin1, as numpy does). `tmp` holds a converted copy when needed.
  /// `owner`, when given, receives what keeps a decoded buffer alive (then the data need not be copied).
  std::string_view data_arg(const Val& v, std::string& tmp, const char* what, std::shared_ptr<const void>* owner = nullptr) {
    Obj* o = as_obj(v);
    if (o && (o->kind == OK::Bytes || o->kind == OK::Py2Str)) {
      if (owner && o->hold) *owner = o->hold;
      return o->text();
    }
    if (o && o->kind == OK::Str && o->latin1) {
      if (owner) *owner = o->latin1;
      return std::string_view(reinterpret_cast<const char*>(o->latin1.get()), o->latin1_len);
    }
    if (o && o->kind == OK::Str) {
      tmp = utf8_to_latin1(o->text(), what);
      return tmp;
    }
    if (o && o->kind == OK::List) fail_op(std::string(what) + " is a list: object arrays are not supported");
    fail_op(std::string(what) + " must be bytes, got " + kind_of(v));
  }
  std::string utf8_to_latin1(std::string_view s, const char* what) {
    std::string out(s.size(), '\0');
    if (const int64_t n = latin1_from_utf8(s, out.data()); n >= 0) {
      out.resize(static_cast<size_t>(n));
      return out;
    }
    out.clear();
    size_t i = 0;
    uint32_t cp;
    while (i < s.size()) {
      if (!next_utf8(s, i, cp)) fail_op(std::string(what) + " is not valid UTF-8");
      if (cp > 0xFF) {
        char buf[16];
        std::snprintf(buf, sizeof buf, "U+%04X", static_cast<unsigned>(cp));
        fail_op(std::string(what) + ": character " + buf + " cannot be encoded as latin1");
      }
      out += static_cast<char>(cp);
    }
    return out;
  }
  const std::vector<Val>& tuple_arg(const Val& v, const char* what) { return expect(v, OK::Tuple, what).items; }
  std::vector<int64_t> shape_arg(const Val& v) {
    const std::vector<Val>& items = tuple_arg(v, "numpy array shape");
    if (items.size() > 64) fail_op("numpy array has " + std::to_string(items.size()) + " dimensions (at most 64)");
    std::vector<int64_t> shape;
    for (const Val& d : items) {
      const int64_t x = int_arg(d, "numpy array dimension");
      if (x < 0) fail_op("numpy array has a negative dimension " + std::to_string(x));
      shape.push_back(x);
    }
    return shape;
  }
  /// With `owner` (a buffer of the parse that `data` lies in) the array shares it instead of copying.
  std::shared_ptr<NdArray> make_array(const DType& dt, std::vector<int64_t> shape, bool fortran, std::string_view data,
                                      std::shared_ptr<const void> owner = nullptr) {
    const auto need = shape_nbytes(shape, dt.itemsize);
    if (!need) fail_op("numpy array shape " + format_shape(shape) + " is too large");
    if (*need != data.size())
      fail_op("numpy array of shape " + format_shape(shape) + " " + dt.descr() + " needs " + std::to_string(*need) +
              " bytes of data, the pickle has " + std::to_string(data.size()));
    charge(data.size());
    const auto* at = reinterpret_cast<const uint8_t*>(data.data());
    if (!owner && data_owner_ && at >= p_ && at + data.size() <= p_ + n_) owner = data_owner_;  // a view into the map
    if (owner) {
      auto a = std::make_shared<NdArray>();
      a->dtype = dt;
      a->shape = std::move(shape);
      a->fortran_order = fortran;
      a->source = file_;
      a->bytes = reinterpret_cast<const uint8_t*>(data.data());
      a->nbytes = data.size();
      a->owner = std::move(owner);
      return a;
    }
    return std::make_shared<NdArray>(NdArray::from_bytes(dt, std::move(shape), fortran, data.data(), data.size(), file_));
  }

  // ---- globals and calls ----------------------------------------------------------------------
  Val make_global(std::string_view module, std::string_view name) {
    if (!valid_utf8(module) || !valid_utf8(name)) fail_op("global name is not valid UTF-8");
    auto id = allowed_global(module, name);
    std::string dtype;
    if (!id && torch_) {
      // PyTorch mode: the torch globals, and any other global as an opaque name that may be
      // referred to or instantiated without a call, never imported or called (call() refuses it).
      id = torch_global(module, name, dtype);
      if (!id) id = GlobalId::Opaque;
    }
    if (!id)
      fail("pickle refers to global '" + printable(module) + "." + printable(name) +
           "', which is not allowed (lipbench only loads plain data and numpy arrays)");
    Obj* o;
    Val v = new_obj(OK::Global, &o);
    o->global = *id;
    o->name = std::string(module) + "." + std::string(name);
    o->typestr = dtype;
    return v;
  }

  Val call(const Val& fn, const Val& argv) {
    Obj* f = as_obj(fn);
    if (!f || f->kind != OK::Global) fail_op("calls a " + kind_of(fn) + ", not an allowed numpy function");
    const std::vector<Val> args = tuple_arg(argv, "REDUCE arguments");  // copy: objs_ may grow
    auto want = [&](size_t k) {
      if (args.size() != k)
        fail_op(f->name + " takes " + std::to_string(k) + " arguments, the pickle gives " + std::to_string(args.size()));
    };
    switch (f->global) {
      case GlobalId::Reconstruct: {
        want(3);
        Obj* cls = as_obj(args[0]);
        if (!cls || cls->kind != OK::Global || cls->global != GlobalId::NdArrayClass)
          fail_op("numpy _reconstruct of " + kind_of(args[0]) + " (only numpy.ndarray is supported)");
        return new_obj(OK::ArrayStub);
      }
      case GlobalId::DtypeClass: {
        if (args.empty() || args.size() > 3) want(3);
        std::string descr = text_arg(args[0], "numpy dtype descr");
        DType dt = DType::parse(descr, file_);
        std::string typestr = descr;
        if (!typestr.empty() && std::strchr("<>|=", typestr[0])) typestr.erase(0, 1);
        Obj* o;
        Val v = new_obj(OK::DType, &o);
        o->dtype = dt;
        o->typestr = typestr;
        return v;
      }
      case GlobalId::Scalar: {
        want(2);
        const DType dt = expect(args[0], OK::DType, "numpy scalar dtype").dtype;
        std::string tmp;
        std::string_view data = data_arg(args[1], tmp, "numpy scalar data");
        if (data.size() != static_cast<size_t>(dt.itemsize))
          fail_op("numpy scalar " + dt.descr() + " needs " + std::to_string(dt.itemsize) + " bytes, the pickle has " +
                  std::to_string(data.size()));
        NdArray a = NdArray::from_bytes(dt, {}, false, data.data(), data.size(), file_);
        if (dt.kind == 'f') return make_float(a.to_double()[0]);
        if (dt.kind == 'b') return make_bool(a.to_int64()[0] != 0);
        return make_int(a.to_int64()[0]);
      }
      case GlobalId::FromBuffer: {
        want(4);
        std::string tmp;
        std::shared_ptr<const void> owner;
        std::string_view data = data_arg(args[0], tmp, "numpy _frombuffer data", &owner);
        const DType dt = expect(args[1], OK::DType, "numpy _frombuffer dtype").dtype;
        std::vector<int64_t> shape = shape_arg(args[2]);
        const std::string order = text_arg(args[3], "numpy _frombuffer order");
        if (order != "C" && order != "F") fail_op("numpy _frombuffer order '" + printable(order) + "' (expected 'C' or 'F')");
        Obj* o;
        Val v = new_obj(OK::Array, &o);
        o->array = make_array(dt, std::move(shape), order == "F", data, std::move(owner));
        return v;
      }
      case GlobalId::CodecsEncode: {
        want(2);
        std::string enc = text_arg(args[1], "_codecs.encode encoding");
        std::transform(enc.begin(), enc.end(), enc.begin(), [](char c) { return c == '_' ? '-' : static_cast<char>(std::tolower(static_cast<unsigned char>(c))); });
        if (enc != "latin1" && enc != "latin-1" && enc != "iso-8859-1" && enc != "iso8859-1")
          fail_op("_codecs.encode with encoding '" + printable(enc) + "' is not supported (only latin1)");
        Obj* s = as_obj(args[0]);
        if (!s || (s->kind != OK::Str && s->kind != OK::Py2Str)) fail_op("_codecs.encode of a " + kind_of(args[0]));
        if (s->kind == OK::Str && s->latin1) {  // decoded when read: shared, not copied
          const std::shared_ptr<const uint8_t> buf = s->latin1;
          const size_t len = s->latin1_len;
          charge(len);
          Obj* o;
          Val v = new_obj(OK::Bytes, &o);  // (may move the objects: `s` is not used after this)
          o->view = buf.get();
          o->view_len = len;
          o->hold = buf;
          return v;
        }
        std::string out = s->kind == OK::Py2Str ? std::string(s->text()) : utf8_to_latin1(s->text(), "_codecs.encode argument");
        charge(out.size());
        return text_obj(OK::Bytes, std::move(out));
      }
      case GlobalId::BytesClass:
        if (!args.empty()) fail_op(f->name + " is only supported without arguments (b'')");
        return text_obj(OK::Bytes, std::string());
      case GlobalId::NdArrayClass:
        fail_op("numpy.ndarray cannot be called directly; arrays must come through _reconstruct");
      case GlobalId::OrderedDict: {
        Obj* o;
        Val v = new_obj(OK::Dict, &o);
        if (args.size() == 1) {  // OrderedDict([(k, v), ...])
          const Obj* l = as_obj(args[0]);
          if (!l || (l->kind != OK::List && l->kind != OK::Tuple)) fail_op("collections.OrderedDict of a " + kind_of(args[0]));
          const std::vector<Val> pairs = l->items;
          for (const Val& pr : pairs) {
            const Obj* t = as_obj(pr);
            if (!t || (t->kind != OK::List && t->kind != OK::Tuple) || t->items.size() != 2)
              fail_op("collections.OrderedDict item is not a (key, value) pair");
            const Val k = t->items[0], x = t->items[1];
            objs_[v.ref].items.push_back(k);
            objs_[v.ref].items.push_back(x);
          }
        } else if (!args.empty()) {
          want(0);
        }
        return v;
      }
      case GlobalId::RebuildTensorV2:
      case GlobalId::RebuildTensor: {
        if (f->global == GlobalId::RebuildTensor) want(4);
        else if (args.size() != 6 && args.size() != 7) want(6);
        const Obj& st = expect(args[0], OK::Storage, "tensor storage");
        auto t = std::make_shared<TorchTensorRef>();
        t->storage_type = st.name;
        t->dtype = st.typestr;
        t->storage_key = st.own;
        t->location = st.text2;
        t->storage_numel = st.numel;
        t->offset = int_arg(args[1], "tensor storage offset");
        if (t->offset < 0) fail_op("tensor storage offset " + std::to_string(t->offset) + " is negative");
        t->size = int_tuple(args[2], "tensor size");
        t->stride = int_tuple(args[3], "tensor stride");
        if (t->size.size() != t->stride.size())
          fail_op("tensor size " + format_shape(t->size) + " and stride " + format_shape(t->stride) +
                  " have different lengths");
        for (int64_t x : t->size)
          if (x < 0) fail_op("tensor size " + format_shape(t->size) + " has a negative dimension");
        for (int64_t x : t->stride)
          if (x < 0) fail_op("tensor stride " + format_shape(t->stride) + " is negative");
        if (args.size() > 4) t->requires_grad = int_arg(args[4], "tensor requires_grad") != 0;
        // args[5] (backward hooks, an OrderedDict) and args[6] (metadata) do not change the data.
        Obj* o;
        Val v = new_obj(OK::Tensor, &o);
        o->tensor = std::move(t);
        return v;
      }
      case GlobalId::RebuildParameter:
      case GlobalId::RebuildParameterWithState: {
        want(f->global == GlobalId::RebuildParameter ? 3 : 4);
        const Obj& data = expect(args[0], OK::Tensor, "nn.Parameter data");
        auto t = std::make_shared<TorchTensorRef>(*data.tensor);
        t->parameter = true;
        t->requires_grad = int_arg(args[1], "nn.Parameter requires_grad") != 0;
        // args[2] backward hooks; args[3] the Parameter's Python attributes: not data, dropped.
        Obj* o;
        Val v = new_obj(OK::Tensor, &o);
        o->tensor = std::move(t);
        return v;
      }
      case GlobalId::TorchSize: {
        want(1);
        const std::vector<int64_t> dims = int_tuple(args[0], "torch.Size");
        Obj* o;
        Val v = new_obj(OK::Tuple, &o);
        for (int64_t d : dims) o->items.push_back(make_int(d));
        return v;
      }
      case GlobalId::CopyregReconstructor: {
        // copyreg._reconstructor(cls, base, state): how protocols 0-1 create an instance without
        // calling its class. Recorded as an opaque instance of `cls`.
        want(3);
        const Obj* cls = as_obj(args[0]);
        if (!cls || cls->kind != OK::Global) fail_op("copyreg._reconstructor of a " + kind_of(args[0]));
        return new_instance(*cls);
      }
      case GlobalId::SetClass: {
        Obj* o;
        Val v = new_obj(OK::List, &o);
        if (args.size() == 1) {
          const Obj* l = as_obj(args[0]);
          if (!l || (l->kind != OK::List && l->kind != OK::Tuple)) fail_op(f->name + " of a " + kind_of(args[0]));
          const std::vector<Val> items = l->items;
          objs_[v.ref].items = items;
        } else if (!args.empty()) {
          want(1);
        }
        return v;
      }
      case GlobalId::DefaultDict:
        if (args.size() > 1) want(1);
        return new_obj(OK::Dict);
      case GlobalId::RecordedCall: {
        const std::string name = f->name;
        Obj* o;
        Val v = new_obj(OK::Instance, &o);
        o->name = name;
        o->state = argv;
        o->has_state = true;
        return v;
      }
      case GlobalId::ChumpyCh:
      case GlobalId::SparseMatrix:
      case GlobalId::ObjectClass:
        fail("pickle calls '" + f->name + "', which is not allowed (lipbench records instances of it, never calls it)");
      case GlobalId::Storage:
        fail("pickle calls the storage type '" + f->name + "', which is not allowed (storages come only through persistent IDs)");
      case GlobalId::Opaque:
        fail("pickle calls '" + printable(f->name) +
             "', which is not allowed (lipbench reads the tensors and plain data of a PyTorch checkpoint and never "
             "calls a function or class the file names)");
    }
    fail_op("unsupported call");
  }

  void build() {
    const Val state = pop();
    Val& target = top();
    Obj* o = as_obj(target);
    if (o && o->kind == OK::DType) {
      const std::vector<Val> st = tuple_arg(state, "numpy dtype state");
      if (st.size() != 8 && st.size() != 9)
        fail_op("numpy dtype state has " + std::to_string(st.size()) + " items (expected 8 or 9)");
      const int64_t version = int_arg(st[0], "numpy dtype state version");
      if (version != 3 && version != 4)
        fail_op("numpy dtype state version " + std::to_string(version) + " is not supported (expected 3 or 4)");
      const std::string order = text_arg(st[1], "numpy dtype byte order");
      if (order.size() != 1 || !std::strchr("<>|=", order[0]))
        fail_op("numpy dtype byte order '" + printable(order) + "' (expected '<', '>', '|' or '=')");
      for (int k = 2; k <= 4; ++k)
        if (st[static_cast<size_t>(k)].t != VT::None)
          fail_op("structured or sub-array numpy dtypes are not supported");
      const int64_t elsize = int_arg(st[5], "numpy dtype element size");
      if (elsize != -1 && elsize != o->dtype.itemsize)
        fail_op("numpy dtype element size " + std::to_string(elsize) + " for " + o->typestr);
      (void)int_arg(st[6], "numpy dtype alignment");
      (void)int_arg(st[7], "numpy dtype flags");
      // '=' is native order; lipbench runs on little-endian hosts (ndarray.cpp asserts it).
      const char bo = order[0] == '=' ? '<' : order[0];
      o->dtype = DType::parse(std::string(1, bo) + o->typestr, file_);
      return;
    }
    if (o && o->kind == OK::ArrayStub) {
      const std::vector<Val> st = tuple_arg(state, "numpy array state");
      size_t k = 0;
      if (st.size() == 5) {
        const int64_t version = int_arg(st[0], "numpy array state version");
        if (version != 0 && version != 1)
          fail_op("numpy array state version " + std::to_string(version) + " is not supported");
        k = 1;
      } else if (st.size() != 4) {
        fail_op("numpy array state has " + std::to_string(st.size()) + " items (expected 5)");
      }
      std::vector<int64_t> shape = shape_arg(st[k]);
      const DType dt = expect(st[k + 1], OK::DType, "numpy array dtype").dtype;
      const bool fortran = int_arg(st[k + 2], "numpy array is_fortran") != 0;
      std::string tmp;
      std::shared_ptr<const void> owner;
      std::string_view data = data_arg(st[k + 3], tmp, "numpy array data", &owner);
      // The stub becomes the array in place: every memo reference to it sees the data.
      o->array = make_array(dt, std::move(shape), fortran, data, std::move(owner));
      o->kind = OK::Array;
      return;
    }
    if (o && o->kind == OK::Array) fail_op("numpy array state given twice");
    if (o && o->kind == OK::Instance && o->global == GlobalId::ChumpyCh) {
      // chumpy's __getstate__: the instance dict, the value in 'x'. The Ch becomes that array in
      // place, so that every memo reference to it reads as the array.
      const Obj& d = expect(state, OK::Dict, "chumpy Ch state");
      const Obj* x = nullptr;
      for (size_t k = 0; k + 1 < d.items.size(); k += 2) {
        const Obj* key = as_obj(d.items[k]);
        if (key && (key->kind == OK::Str || key->kind == OK::Py2Str) && key->text() == "x") x = as_obj(d.items[k + 1]);
      }
      if (!x || x->kind != OK::Array) fail_op("chumpy Ch state without a numpy array 'x'");
      o->array = x->array;
      o->kind = OK::Array;
      return;
    }
    if (o && o->kind == OK::Instance && (torch_ || model_class(o->global))) {
      o->state = state;
      o->has_state = true;
      return;
    }
    // An OrderedDict's attributes (a state_dict's `_metadata`: module versions), not its items.
    if (torch_ && o && o->kind == OK::Dict) return;
    fail_op("BUILD on a " + kind_of(target) + " is not supported (lipbench only loads plain data and numpy arrays)");
  }

  std::vector<int64_t> int_tuple(const Val& v, const char* what) {
    const std::vector<Val> items = tuple_arg(v, what);
    if (items.size() > 64) fail_op(std::string(what) + " has " + std::to_string(items.size()) + " dimensions (at most 64)");
    std::vector<int64_t> out;
    for (const Val& d : items) out.push_back(int_arg(d, what));
    return out;
  }

  /// An object of an opaque class (PyTorch mode) or of a face-model class (model_class), created
  /// without calling anything.
  Val new_instance(const Obj& cls) {
    if (torch_ && cls.global == GlobalId::OrderedDict) return new_obj(OK::Dict);
    if (!(torch_ && cls.global == GlobalId::Opaque) && !model_class(cls.global))
      fail_op("instantiates '" + cls.name + "', which is not a class lipbench records");
    const std::string name = cls.name;
    const GlobalId id = cls.global;
    Obj* o;
    Val v = new_obj(OK::Instance, &o);
    o->name = name;
    o->global = id;
    return v;
  }

  /// NEWOBJ / NEWOBJ_EX: an opaque instance in PyTorch mode, an instance of a face-model class in
  /// any mode, refused otherwise.
  Val instantiate(const Val& cls) {
    Obj* o = as_obj(cls);
    if (!o || o->kind != OK::Global || !(torch_ || model_class(o->global))) refuse_instantiation(cls);
    return new_instance(*o);
  }

  /// BINPERSID in PyTorch mode: ('storage', torch.<T>Storage, key, location, numel).
  Val persistent_storage(const Val& pid) {
    const std::vector<Val> items = tuple_arg(pid, "persistent ID");
    if (items.size() == 6)
      fail_op("persistent ID with a view (legacy PyTorch format, before torch 1.6); re-save the file with torch.save");
    if (items.size() != 5) fail_op("persistent ID has " + std::to_string(items.size()) + " items (expected 5: 'storage', type, key, location, numel)");
    if (text_arg(items[0], "persistent ID tag") != "storage")
      fail_op("persistent ID '" + printable(text_arg(items[0], "persistent ID tag")) + "' (only 'storage' is supported)");
    const Obj* type = as_obj(items[1]);
    if (!type || type->kind != OK::Global) fail_op("persistent ID storage type is a " + kind_of(items[1]));
    if (type->global != GlobalId::Storage)
      fail("pickle refers to storage type '" + printable(type->name) +
           "', which lipbench does not read (supported: Float, Double, Half, BFloat16, Long, Int, Short, Char, Byte "
           "and Bool storages)");
    const std::string storage_type = type->name, dtype = type->typestr;
    std::string key = text_arg(items[2], "persistent ID storage key");
    std::string location = text_arg(items[3], "persistent ID storage location");
    const int64_t numel = int_arg(items[4], "persistent ID storage size");
    if (numel < 0) fail_op("storage '" + printable(key) + "' has a negative size " + std::to_string(numel));
    Obj* o;
    Val v = new_obj(OK::Storage, &o);
    o->name = storage_type;
    o->typestr = dtype;
    o->own = std::move(key);
    o->text2 = std::move(location);
    o->numel = numel;
    return v;
  }

  /// The items a SETITEM(S) adds to: a dict, or in PyTorch mode an opaque instance (a dict subclass).
  std::vector<Val>& dict_target(const Val& v, const char* what) {
    Obj* o = as_obj(v);
    if (torch_ && o && o->kind == OK::Instance) return o->items;
    return expect(v, OK::Dict, what).items;
  }
  std::vector<Val>& list_target(const Val& v, const char* what) {
    Obj* o = as_obj(v);
    if (torch_ && o && o->kind == OK::Instance) return o->list_items;
    return expect(v, OK::List, what).items;
  }

  [[noreturn]] void refuse_instantiation(const Val& cls) {
    Obj* o = as_obj(cls);
    const std::string what = o && o->kind == OK::Global ? "'" + o->name + "'" : "a " + kind_of(cls);
    fail_op("instantiates " + what + "; creating class instances is not supported (lipbench only loads plain data and numpy arrays)");
  }

  // ---- one opcode; true at STOP ---------------------------------------------------------------
  bool step() {
    switch (op_) {
      case '.': return true;
      case '(':
        if (marks_.size() >= limits_.max_stack) fail_op("too many open MARKs");
        marks_.push_back(stack_.size());
        break;
      case '0':
        if (stack_.size() > fence()) stack_.pop_back();
        else if (!marks_.empty()) pop_mark();
        else fail_op("stack underflow (no value to take)");
        break;
      case '1': pop_mark(); break;
      case '2': push(top()); break;
      case 'N': push(Val{}); break;
      case 0x88: push(make_bool(true)); break;
      case 0x89: push(make_bool(false)); break;
      case 'I': {
        const std::string_view s = line();
        if (s == "00") push(make_bool(false));
        else if (s == "01") push(make_bool(true));
        else push(make_int(parse_int_text(s)));
        break;
      }
      case 'J': push(make_int(le_signed32())); break;
      case 'K': push(make_int(static_cast<int64_t>(le(1)))); break;
      case 'M': push(make_int(static_cast<int64_t>(le(2)))); break;
      case 'L': {
        std::string_view s = line();
        if (!s.empty() && s.back() == 'L') s.remove_suffix(1);
        push(make_int(parse_int_text(s)));
        break;
      }
      case 0x8a: {
        const size_t len = static_cast<size_t>(le(1));
        push(make_int(decode_long(take(len), len)));
        break;
      }
      case 0x8b: {
        const int64_t len = le_signed32();
        if (len < 0) fail_op("negative byte count " + std::to_string(len));
        push(make_int(decode_long(take(static_cast<uint64_t>(len)), static_cast<size_t>(len))));
        break;
      }
      case 'F': push(make_float(parse_float_text(line()))); break;
      case 'G': {
        const uint8_t* q = take(8);
        uint64_t u = 0;
        for (int j = 0; j < 8; ++j) u = (u << 8) | q[j];
        push(make_float(std::bit_cast<double>(u)));
        break;
      }
      case 'S': {
        const std::string_view s = line();
        if (s.size() < 2 || s.front() != s.back() || (s.front() != '\'' && s.front() != '"'))
          fail_op("the STRING argument must be quoted");
        push(text_obj(OK::Py2Str, escape_decode(s.substr(1, s.size() - 2))));
        break;
      }
      case 'T': {
        const int64_t len = le_signed32();
        if (len < 0) fail_op("negative byte count " + std::to_string(len));
        push(text_obj(OK::Py2Str, take(static_cast<uint64_t>(len)), static_cast<size_t>(len)));
        break;
      }
      case 'U': {
        const size_t len = static_cast<size_t>(le(1));
        push(text_obj(OK::Py2Str, take(len), len));
        break;
      }
      case 'V': push(text_obj(OK::Str, raw_unicode_escape(line()))); break;
      case 'X':
      case 0x8c:
      case 0x8d: {
        const uint64_t len = le(op_ == 'X' ? 4 : op_ == 0x8c ? 1 : 8);
        const uint8_t* q = take(len);
        const std::string_view sv(reinterpret_cast<const char*>(q), static_cast<size_t>(len));
        std::shared_ptr<uint8_t> dec;
        int64_t dec_len = -1;
        if (len >= kEagerLatin1) {
          dec = std::shared_ptr<uint8_t>(new uint8_t[len], std::default_delete<uint8_t[]>());  // not zero-filled
          advise_huge_pages(dec.get(), static_cast<size_t>(len));
          dec_len = latin1_from_utf8(sv, reinterpret_cast<char*>(dec.get()));  // ≥ 0: valid UTF-8, every character ≤ U+00FF
        }
        if (dec_len < 0 && !valid_utf8(sv)) fail_op("string is not valid UTF-8");
        const Val v = text_obj(OK::Str, q, static_cast<size_t>(len));
        if (dec_len >= 0) {
          Obj* o = as_obj(v);
          o->latin1 = std::move(dec);
          o->latin1_len = static_cast<size_t>(dec_len);
        }
        push(v);
        break;
      }
      case 'B':
      case 'C':
      case 0x8e:
      case 0x96: {
        const uint64_t len = le(op_ == 'B' ? 4 : op_ == 'C' ? 1 : 8);
        push(text_obj(OK::Bytes, take(len), static_cast<size_t>(len)));
        break;
      }
      case ']': push(new_obj(OK::List)); break;
      case ')': push(new_obj(OK::Tuple)); break;
      case '}': push(new_obj(OK::Dict)); break;
      case 'l':
      case 't': {
        std::vector<Val> items = pop_mark();
        Obj* o;
        Val v = new_obj(op_ == 'l' ? OK::List : OK::Tuple, &o);
        o->items = std::move(items);
        push(v);
        break;
      }
      case 0x85:
      case 0x86:
      case 0x87: {
        const size_t k = static_cast<size_t>(op_ - 0x84);
        if (stack_.size() < fence() + k) fail_op("stack underflow (needs " + std::to_string(k) + " values)");
        Obj* o;
        Val v = new_obj(OK::Tuple, &o);
        o->items.assign(stack_.end() - static_cast<std::ptrdiff_t>(k), stack_.end());
        stack_.resize(stack_.size() - k);
        push(v);
        break;
      }
      case 'd': {
        std::vector<Val> items = pop_mark();
        if (items.size() % 2 != 0) fail_op("odd number of items for DICT");
        Obj* o;
        Val v = new_obj(OK::Dict, &o);
        o->items = std::move(items);
        push(v);
        break;
      }
      case 'a': {
        const Val x = pop();
        list_target(top(), "APPEND target").push_back(x);
        break;
      }
      case 'e': {
        std::vector<Val> items = pop_mark();
        std::vector<Val>& dst = list_target(top(), "APPENDS target");
        dst.insert(dst.end(), items.begin(), items.end());
        break;
      }
      case 's': {
        const Val value = pop();
        const Val key = pop();
        std::vector<Val>& dst = dict_target(top(), "SETITEM target");
        dst.push_back(key);
        dst.push_back(value);
        break;
      }
      case 'u': {
        std::vector<Val> items = pop_mark();
        if (items.size() % 2 != 0) fail_op("odd number of items for SETITEMS");
        std::vector<Val>& dst = dict_target(top(), "SETITEMS target");
        dst.insert(dst.end(), items.begin(), items.end());
        break;
      }
      case 0x8f: push(new_obj(OK::List)); break;  // EMPTY_SET: read as a list (chumpy's state holds one)
      case 0x90: {                                 // ADDITEMS
        std::vector<Val> items = pop_mark();
        std::vector<Val>& dst = expect(top(), OK::List, "ADDITEMS target").items;
        dst.insert(dst.end(), items.begin(), items.end());
        break;
      }
      case 0x91: {  // FROZENSET
        std::vector<Val> items = pop_mark();
        Obj* o;
        Val v = new_obj(OK::List, &o);
        o->items = std::move(items);
        push(v);
        break;
      }
      case 'g': memo_get(parse_memo_index(line())); break;
      case 'h': memo_get(le(1)); break;
      case 'j': memo_get(le(4)); break;
      case 'p': memo_put(parse_memo_index(line())); break;
      case 'q': memo_put(le(1)); break;
      case 'r': memo_put(le(4)); break;
      case 0x94: memo_put(memo_.size()); break;
      case 0x80: {
        const uint64_t proto = le(1);
        if (proto > 5) fail_op("unsupported pickle protocol " + std::to_string(proto));
        break;
      }
      case 0x95: {
        const uint64_t len = le(8);
        if (len > n_ - pos_)
          fail("truncated pickle at byte " + std::to_string(n_) + ": " + where() + " announces " + std::to_string(len) +
               " bytes, " + std::to_string(n_ - pos_) + " remain");
        break;
      }
      case 'c': {
        const std::string_view module = line();
        const std::string_view name = line();
        push(make_global(module, name));
        break;
      }
      case 0x93: {
        const Val name = pop();
        const Val module = pop();
        Obj* m = as_obj(module);
        Obj* nm = as_obj(name);
        if (!m || !nm || (m->kind != OK::Str && m->kind != OK::Py2Str) || (nm->kind != OK::Str && nm->kind != OK::Py2Str))
          fail_op("STACK_GLOBAL needs two strings");
        const std::string ms = m->kind == OK::Py2Str ? latin1_to_utf8(m->text()) : std::string(m->text());
        const std::string ns = nm->kind == OK::Py2Str ? latin1_to_utf8(nm->text()) : std::string(nm->text());
        push(make_global(ms, ns));
        break;
      }
      case 'R': {
        const Val args = pop();
        const Val fn = pop();
        push(call(fn, args));
        break;
      }
      case 'b': build(); break;
      case 'i': {
        const std::string_view module = line();
        const std::string_view name = line();
        const Val cls = make_global(module, name);  // refuses any global outside the allow-list
        refuse_instantiation(cls);
      }
      case 'o': {
        std::vector<Val> items = pop_mark();
        if (items.empty()) fail_op("OBJ without a class");
        refuse_instantiation(items[0]);
      }
      case 0x81: {
        pop();
        const Val cls = pop();
        push(instantiate(cls));
        break;
      }
      case 0x92: {
        pop();
        pop();
        const Val cls = pop();
        push(instantiate(cls));
        break;
      }
      case 'P': line(); fail_op("the pickle uses persistent IDs, which lipbench does not support");
      case 'Q': {
        if (!torch_) fail_op("the pickle uses persistent IDs, which lipbench does not support");
        const Val pid = pop();
        push(persistent_storage(pid));
        break;
      }
      case 0x82:
      case 0x83:
      case 0x84: fail_op("the pickle uses the copyreg extension registry, which lipbench does not support");
      case 0x97:
      case 0x98: fail_op("the pickle uses out-of-band buffers, which lipbench does not support");
      default: {
        char buf[8];
        std::snprintf(buf, sizeof buf, "0x%02x", op_);
        fail("unknown pickle opcode " + std::string(buf) + " at byte " + std::to_string(op_pos_));
      }
    }
    return false;
  }

  uint64_t parse_memo_index(std::string_view s) {
    const int64_t i = parse_int_text(s);
    if (i < 0) fail_op("negative memo index " + std::to_string(i));
    return static_cast<uint64_t>(i);
  }
  void memo_get(uint64_t idx) {
    auto it = memo_.find(idx);
    if (it == memo_.end()) fail_op("memo key " + std::to_string(idx) + " not found");
    push(it->second);
  }
  void memo_put(uint64_t idx) {
    const Val v = top();
    auto it = memo_.find(idx);
    if (it != memo_.end()) {
      it->second = v;
      return;
    }
    if (memo_.size() >= limits_.max_memo)
      fail_op("memo exceeds " + std::to_string(limits_.max_memo) + " entries (PickleLimits::max_memo)");
    memo_.emplace(idx, v);
  }

  // ---- conversion to PyValue ------------------------------------------------------------------
  [[noreturn]] void too_deep() const {
    fail("containers nested deeper than " + std::to_string(limits_.max_depth) + " levels (PickleLimits::max_depth)");
  }
  /// `depth` containers enclose `v`; sets `h` to the nesting height of the result. Recursion is
  /// bounded by max_depth; shared objects are converted once (a DAG stays a DAG).
  PyValue convert(const Val& v, size_t depth, size_t& h) {
    h = 0;
    switch (v.t) {
      case VT::None: return PyValue();
      case VT::Bool: return PyValue(v.b);
      case VT::Int: return PyValue(v.i);
      case VT::Float: return PyValue(v.f);
      case VT::Ref: break;
    }
    const uint32_t id = v.ref;
    if (state_[id] == 2) {
      h = height_[id];
      if (depth + h > limits_.max_depth) too_deep();
      return *cache_[id];
    }
    if (state_[id] == 1) fail("the pickle holds a container that contains itself; recursive structures are not supported");
    const Obj& o = objs_[id];
    PyValue out;
    switch (o.kind) {
      case OK::Str: out = PyValue(std::string(o.text())); break;
      case OK::Py2Str: out = PyValue(latin1_to_utf8(o.text())); break;
      case OK::Bytes: out = PyValue(PyValue::Bytes{std::string(o.text())}); break;
      case OK::Array: out = PyValue(NdArray(*o.array)); break;
      case OK::Global:
        if (!torch_) fail("the pickle's data holds the bare global '" + o.name + "', not a value");
        out = PyValue(OpaqueObject{o.name, false, PyValue(), {}, {}});
        break;
      case OK::Storage: out = PyValue(OpaqueObject{o.name, true, PyValue(), {}, {}}); break;
      case OK::Tensor: out = PyValue(TorchTensorRef(*o.tensor)); break;
      case OK::Instance: {
        if (depth + 1 > limits_.max_depth) too_deep();
        state_[id] = 1;
        size_t hmax = 0, hc = 0;
        OpaqueObject obj;
        obj.cls = o.name;
        obj.instance = true;
        if (o.has_state) {
          obj.state = convert(o.state, depth + 1, hc);
          hmax = std::max(hmax, hc);
        }
        for (size_t k = 0; k + 1 < o.items.size(); k += 2) {
          PyValue key = convert(o.items[k], depth + 1, hc);
          hmax = std::max(hmax, hc);
          PyValue val = convert(o.items[k + 1], depth + 1, hc);
          hmax = std::max(hmax, hc);
          obj.items.emplace_back(std::move(key), std::move(val));
        }
        for (const Val& x : o.list_items) {
          obj.list_items.push_back(convert(x, depth + 1, hc));
          hmax = std::max(hmax, hc);
        }
        h = hmax + 1;
        out = PyValue(std::move(obj));
        break;
      }
      case OK::DType: fail("the pickle's data holds a numpy dtype object on its own, which is not supported");
      case OK::ArrayStub: fail("a numpy array in the pickle never receives its data (BUILD missing)");
      case OK::List:
      case OK::Tuple:
      case OK::Dict: {
        if (depth + 1 > limits_.max_depth) too_deep();
        state_[id] = 1;
        size_t hmax = 0, hc = 0;
        std::vector<PyValue> items;
        items.reserve(o.items.size());
        for (const Val& x : o.items) {
          items.push_back(convert(x, depth + 1, hc));
          hmax = std::max(hmax, hc);
        }
        h = hmax + 1;
        if (o.kind == OK::List) {
          out = PyValue(std::move(items));
        } else if (o.kind == OK::Tuple) {
          out = PyValue(PyValue::Tuple{std::move(items)});
        } else {
          PyValue::Dict d;
          d.reserve(items.size() / 2);
          for (size_t k = 0; k + 1 < items.size(); k += 2) d.emplace_back(std::move(items[k]), std::move(items[k + 1]));
          out = PyValue(std::move(d));
        }
        break;
      }
    }
    state_[id] = 2;
    height_[id] = h;
    cache_[id] = out;
    return out;
  }
};

// ============================================================================================
// the writer (protocol 2)

class Writer {
 public:
  std::string out;

  /// Appends a literal byte for byte (literals here hold NUL bytes).
  template <size_t N>
  void raw(const char (&s)[N]) {
    out.append(s, N - 1);
  }

  void save(const PyValue& v, size_t depth) {
    if (depth > 10000) throw InputError(InputName("value to pickle"), "nested too deeply");
    if (v.is_none()) {
      out += 'N';
    } else if (v.is_bool()) {
      out += static_cast<char>(v.as_bool() ? 0x88 : 0x89);
    } else if (v.is_int()) {
      save_int(v.as_int());
    } else if (v.is_float()) {
      out += 'G';
      const auto u = std::bit_cast<uint64_t>(v.as_float());
      for (int j = 7; j >= 0; --j) out += static_cast<char>((u >> (8 * j)) & 0xFF);
    } else if (v.is_str()) {
      const std::string& s = v.as_str();
      if (!valid_utf8(s)) throw InputError(InputName("value to pickle"), "str value is not valid UTF-8: '" + printable(s) + "'");
      save_unicode(s);
    } else if (v.is_bytes()) {
      // As Python 3 writes bytes at protocol 2: _codecs.encode(<latin1 text>, 'latin1'). Loads
      // as bytes in Python 3 whatever the encoding= argument.
      raw("c_codecs\nencode\n");
      save_unicode(latin1_to_utf8(v.as_bytes()));
      save_unicode("latin1");
      raw("\x86R");
    } else if (v.is_list()) {
      out += ']';
      const auto& l = v.as_list();
      for (size_t i = 0; i < l.size(); i += 1000) {
        const size_t k = std::min<size_t>(1000, l.size() - i);
        if (k > 1) out += '(';
        for (size_t j = i; j < i + k; ++j) save(l[j], depth + 1);
        out += k > 1 ? 'e' : 'a';
      }
    } else if (v.is_tuple()) {
      save_tuple(v.as_tuple(), depth);
    } else if (v.is_dict()) {
      out += '}';
      const auto& d = v.as_dict();
      for (size_t i = 0; i < d.size(); i += 1000) {
        const size_t k = std::min<size_t>(1000, d.size() - i);
        if (k > 1) out += '(';
        for (size_t j = i; j < i + k; ++j) {
          save(d[j].first, depth + 1);
          save(d[j].second, depth + 1);
        }
        out += k > 1 ? 'u' : 's';
      }
    } else if (v.is_array()) {
      save_array(v.as_array());
    } else {
      throw InputError(InputName("value to pickle"), "a " + v.kind_name() + " value cannot be written to a pickle");
    }
  }

 private:
  void le_bytes(uint64_t u, int k) {
    for (int j = 0; j < k; ++j) out += static_cast<char>((u >> (8 * j)) & 0xFF);
  }
  void save_int(int64_t i) {
    if (i >= 0 && i < 256) {
      out += 'K';
      le_bytes(static_cast<uint64_t>(i), 1);
    } else if (i >= 0 && i < 65536) {
      out += 'M';
      le_bytes(static_cast<uint64_t>(i), 2);
    } else if (i >= std::numeric_limits<int32_t>::min() && i <= std::numeric_limits<int32_t>::max()) {
      out += 'J';
      le_bytes(static_cast<uint32_t>(static_cast<int32_t>(i)), 4);
    } else {
      // LONG1, minimal two's complement (as pickle.encode_long)
      const auto u = static_cast<uint64_t>(i);
      int k = 8;
      while (k > 1) {
        const uint8_t top = static_cast<uint8_t>(u >> (8 * (k - 1)));
        const uint8_t next = static_cast<uint8_t>(u >> (8 * (k - 2)));
        if ((top == 0x00 && !(next & 0x80)) || (top == 0xFF && (next & 0x80))) --k;
        else break;
      }
      out += '\x8a';
      out += static_cast<char>(k);
      le_bytes(u, k);
    }
  }
  void save_unicode(const std::string& s) {
    if (s.size() > std::numeric_limits<uint32_t>::max()) throw InputError(InputName("value to pickle"), "str value over 4 GiB");
    out += 'X';
    le_bytes(s.size(), 4);
    out += s;
  }
  void save_binstring(std::string_view s) {
    if (s.size() < 256) {
      out += 'U';
      out += static_cast<char>(s.size());
    } else {
      if (s.size() > static_cast<size_t>(std::numeric_limits<int32_t>::max()))
        throw InputError(InputName("value to pickle"), "array data of " + std::to_string(s.size()) + " bytes is too large for pickle protocol 2 (at most 2 GiB)");
      out += 'T';
      le_bytes(s.size(), 4);
    }
    out += s;
  }
  void save_tuple(const std::vector<PyValue>& t, size_t depth) {
    if (t.empty()) {
      out += ')';
      return;
    }
    if (t.size() > 3) out += '(';
    for (const PyValue& x : t) save(x, depth + 1);
    out += t.size() == 1 ? '\x85' : t.size() == 2 ? '\x86' : t.size() == 3 ? '\x87' : 't';
  }
  /// As numpy under Python 2 writes an array at protocol 2 (what VOCASET's pickles hold).
  void save_array(const NdArray& a) {
    const DType& dt = a.dtype;
    const std::string typestr = std::string(1, dt.kind) + std::to_string(dt.itemsize);
    DType::parse(typestr, "");  // refuses anything lipbench cannot read back
    const auto need = shape_nbytes(a.shape, dt.itemsize);
    if (!need || *need != a.nbytes || (a.nbytes > 0 && a.bytes == nullptr))
      throw InputError(InputName("value to pickle"), "array of shape " + format_shape(a.shape) + " " + dt.descr() + " has " + std::to_string(a.nbytes) +
                               " bytes of data");
    raw("cnumpy.core.multiarray\n_reconstruct\n");
    raw("cnumpy\nndarray\n");
    raw("K\x00\x85");
    raw("U\x01" "b");
    raw("\x87R");
    raw("(K\x01");
    if (a.shape.empty()) {
      out += ')';
    } else {
      if (a.shape.size() > 3) out += '(';
      for (int64_t d : a.shape) save_int(d);
      out += a.shape.size() == 1 ? '\x85' : a.shape.size() == 2 ? '\x86' : a.shape.size() == 3 ? '\x87' : 't';
    }
    raw("cnumpy\ndtype\n");
    save_binstring(typestr);
    raw("K\x00K\x01\x87R");
    const char order = dt.itemsize == 1 ? '|' : (dt.byteorder == '>' ? '>' : '<');
    raw("(K\x03");
    save_binstring(std::string_view(&order, 1));
    raw("NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xff");
    raw("K\x00tb");
    out += static_cast<char>(a.fortran_order ? 0x88 : 0x89);
    save_binstring(std::string_view(reinterpret_cast<const char*>(a.bytes), a.nbytes));
    raw("tb");
  }
};

}  // namespace

PyValue parse_pickle(const uint8_t* p, size_t n, const std::string& file, const PickleLimits& limits) {
  Parser parser(p, n, file, limits, /*torch=*/false);
  return parser.run();
}

PyValue parse_torch_pickle(const uint8_t* p, size_t n, const std::string& file, const PickleLimits& limits) {
  Parser parser(p, n, file, limits, /*torch=*/true);
  return parser.run();
}

PyValue read_pickle(const std::string& path, const PickleLimits& limits) {
  auto map = MappedFile::open(path);
  Parser parser(map->data(), map->size(), path, limits, /*torch=*/false);
  parser.share_data(map);
  return parser.run();
}

std::string pickle_bytes(const PyValue& v) {
  Writer w;
  w.out = "\x80\x02";
  w.save(v, 0);
  w.out += '.';
  return std::move(w.out);
}

void write_pickle(const std::string& path, const PyValue& v) {
  std::string bytes;
  try {
    bytes = pickle_bytes(v);
  } catch (const Error& e) {  // the value to pickle is what `path` will hold: its name adds nothing
    throw InputError(path, e.marked_reason());
  }
  write_file_atomic(path, bytes);
}

}  // namespace lipbench::io
