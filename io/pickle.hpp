#pragma once
/// \file pickle.hpp
/// A restricted unpickler: protocols 0–5 and Python-2 pickles (VOCASET, FLAME_masks.pkl). It
/// executes nothing: the only globals it accepts are the numpy array reconstruction ones
/// (numpy.core.multiarray._reconstruct, numpy.ndarray, numpy.dtype, numpy.core.multiarray.scalar,
/// numpy.core.numeric._frombuffer — protocol 5 — also under numpy._core.*), _codecs.encode and
/// builtins.bytes called without arguments (how Python 3 writes bytes and b'' in protocols 0–2),
/// each applied by lipbench's own code to plain data; any other global is a FormatError naming it:
/// "<path>: pickle refers to global 'os.system', which is not allowed (lipbench only loads plain
/// data and numpy arrays)". copyreg._reconstructor is not needed: numpy never writes it.
/// Python-2 byte strings (STRING, BINSTRING, SHORT_BINSTRING) are decoded as latin1, as Python 3
/// does with pickle.load(f, encoding='latin1'); as numpy array data they keep their exact bytes.
///
/// \note What loads, and as what:
///  - dict (→ PyValue::Dict, pairs in file order; keys may be any value), list, tuple, str
///    (UTF-8), bytes (BINBYTES*, BYTEARRAY8, Python 3's `_codecs.encode(s, 'latin1')` and
///    `bytes()`), int (up to int64; Python-2 `L` longs and LONG1/LONG4 included, larger ones are a
///    FormatError), float, bool, None.
///  - numpy arrays: `_reconstruct(ndarray, (0,), b'b')` + BUILD (1, shape, dtype, is_fortran, data)
///    (protocols 0–4, Python 2 and 3) and `_frombuffer(bytearray, dtype, shape, order)`
///    (protocol 5 in-band). The dtype and byte order are kept as in the file (a '>f4' array stays
///    '>f4'; NdArray converts on access). numpy scalars (`scalar(dtype, bytes)`) become int, float
///    or bool.
///  - Refused with a FormatError naming the problem: any other global (checked when the global is
///    named, before anything could use it), sets and frozensets (EMPTY_SET, FROZENSET, and
///    `builtins.set` in older protocols), class instances (OBJ, INST, NEWOBJ, NEWOBJ_EX), persistent
///    IDs, the extension registry, out-of-band buffers, object/string/structured dtypes,
///    recursive containers, and a root that is not a value (a bare dtype or global).
///  - Bytes after the STOP opcode are ignored, as pickle.load does.
///  - PyTorch's data.pkl: `parse_torch_pickle` (below) only; `read_pickle` refuses it as any pickle
///    naming torch globals or persistent IDs.
///
///   PyValue v = read_pickle("templates.pkl");
///   for (auto& [k, arr] : v.as_dict()) { NdArray a = arr.as_array(); ... }
///   write_pickle("masks.pkl", PyValue::dict({{PyValue(std::string("lips")), PyValue(lips)}}));  // protocol 2
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "io/ndarray.hpp"

namespace lipbench::io {

struct PyNone {};

/// A tensor of a PyTorch checkpoint's data.pkl as the pickle describes it
/// (torch._utils._rebuild_tensor_v2), not yet resolved against the archive: io/torch_checkpoint
/// reads its storage `data/<storage_key>`. Only `parse_torch_pickle` produces it.
struct TorchTensorRef {
  std::string storage_type;      ///< the storage global, e.g. "torch.FloatStorage"
  std::string dtype;             ///< safetensors spelling: "F32", "F16", "BF16", "F64", "I64", "I32", "I16", "I8", "U8", "BOOL"
  std::string storage_key;       ///< the archive member is `<archive>/data/<storage_key>`
  std::string location;          ///< "cpu", "cuda:0", ... (recorded; data are read on the CPU)
  int64_t storage_numel = 0;     ///< elements of the storage
  int64_t offset = 0;            ///< storage offset, elements
  std::vector<int64_t> size;     ///< shape
  std::vector<int64_t> stride;   ///< elements, one per dimension
  bool requires_grad = false;
  bool parameter = false;        ///< wrapped in torch._utils._rebuild_parameter (an nn.Parameter)
};

struct OpaqueObject;

/// A value from a pickle. Dict keys are kept as PyValue too (VOCASET uses ints as frame keys).
class PyValue {
 public:
  using List = std::vector<PyValue>;
  struct Tuple { std::vector<PyValue> items; };
  using Dict = std::vector<std::pair<PyValue, PyValue>>;  ///< insertion order, as Python 3.7+
  struct Bytes { std::string data; };

  PyValue() : v_(PyNone{}) {}
  explicit PyValue(bool b) : v_(b) {}
  explicit PyValue(int64_t i) : v_(i) {}
  explicit PyValue(double d) : v_(d) {}
  explicit PyValue(std::string s) : v_(std::move(s)) {}   ///< str (UTF-8)
  explicit PyValue(Bytes b) : v_(std::move(b)) {}
  explicit PyValue(List l) : v_(std::make_shared<List>(std::move(l))) {}
  explicit PyValue(Tuple t) : v_(std::make_shared<Tuple>(std::move(t))) {}
  explicit PyValue(Dict d) : v_(std::make_shared<Dict>(std::move(d))) {}
  explicit PyValue(NdArray a) : v_(std::make_shared<NdArray>(std::move(a))) {}
  explicit PyValue(TorchTensorRef t) : v_(std::make_shared<TorchTensorRef>(std::move(t))) {}
  explicit PyValue(OpaqueObject o);
  static PyValue dict(Dict d) { return PyValue(std::move(d)); }

  bool is_none() const noexcept { return std::holds_alternative<PyNone>(v_); }
  bool is_bool() const noexcept { return std::holds_alternative<bool>(v_); }
  bool is_int() const noexcept { return std::holds_alternative<int64_t>(v_); }
  bool is_float() const noexcept { return std::holds_alternative<double>(v_); }
  bool is_str() const noexcept { return std::holds_alternative<std::string>(v_); }
  bool is_bytes() const noexcept { return std::holds_alternative<Bytes>(v_); }
  bool is_list() const noexcept { return std::holds_alternative<std::shared_ptr<List>>(v_); }
  bool is_tuple() const noexcept { return std::holds_alternative<std::shared_ptr<Tuple>>(v_); }
  bool is_dict() const noexcept { return std::holds_alternative<std::shared_ptr<Dict>>(v_); }
  bool is_array() const noexcept { return std::holds_alternative<std::shared_ptr<NdArray>>(v_); }
  /// Only in values from parse_torch_pickle:
  bool is_tensor() const noexcept { return std::holds_alternative<std::shared_ptr<TorchTensorRef>>(v_); }
  bool is_object() const noexcept { return std::holds_alternative<std::shared_ptr<OpaqueObject>>(v_); }

  /// Accessors throw FormatError(InputName("pickle value"), "expected <kind>, got <kind>") on a kind mismatch; callers
  /// that know the file rethrow with it (see `kind_name`).
  bool as_bool() const;
  int64_t as_int() const;       ///< also accepts bool
  double as_float() const;      ///< also accepts int
  const std::string& as_str() const;  ///< str, or Python-2 str decoded as latin1 (→ UTF-8)
  const std::string& as_bytes() const;
  const List& as_list() const;
  const std::vector<PyValue>& as_tuple() const;
  const Dict& as_dict() const;
  const NdArray& as_array() const;
  const TorchTensorRef& as_tensor() const;
  const OpaqueObject& as_object() const;
  /// Dict lookup by exact str key; nullptr if absent or not a dict.
  const PyValue* get(const std::string& key) const;
  /// "dict", "list", "ndarray", "tensor", "object", ... for messages.
  std::string kind_name() const;

 private:
  std::variant<PyNone, bool, int64_t, double, std::string, Bytes, std::shared_ptr<List>,
               std::shared_ptr<Tuple>, std::shared_ptr<Dict>, std::shared_ptr<NdArray>,
               std::shared_ptr<TorchTensorRef>, std::shared_ptr<OpaqueObject>>
      v_;
};

/// What a PyTorch checkpoint's pickle holds of a class outside the allow-list: the class (or
/// function) is named, never imported or called (parse_torch_pickle only). `instance` is false for
/// a bare reference to a global (`torch.float32`, `typing.Any`), true for an object the pickle
/// creates (NEWOBJ, copyreg._reconstructor) with the state BUILD gives it and, for dict or list
/// subclasses, the items SETITEMS/APPENDS add.
struct OpaqueObject {
  std::string cls;          ///< "module.qualname", e.g. "argparse.Namespace"
  bool instance = false;
  PyValue state;            ///< None when BUILD never ran
  PyValue::Dict items;
  PyValue::List list_items;
};

/// Bounds for hostile input. Every length in the file is also checked against the bytes that
/// remain before anything is allocated, and copies of the pickle's own data (arrays,
/// _codecs.encode) are capped at about twice the file size.
struct PickleLimits {
  size_t max_depth = 1000;       ///< nesting of containers in the result (also bounds recursion)
  size_t max_stack = 1u << 24;   ///< entries on the unpickler stack, and open MARKs
  size_t max_memo = 1u << 24;    ///< memo entries
};

/// \throw FormatError(file, ...) for truncation, unknown opcodes, refused globals ("global
/// 'os.system' is not allowed"), malformed numpy states, or bounds exceeded.
PyValue read_pickle(const std::string& path, const PickleLimits& limits = {});
PyValue parse_pickle(const uint8_t* p, size_t n, const std::string& file, const PickleLimits& limits = {});

/// The same unpickler in its PyTorch mode, for the data.pkl of a torch.save zip archive
/// (io/torch_checkpoint.hpp documents the allow-list and reads the tensors). On top of
/// parse_pickle it accepts: BINPERSID storage ids ('storage', torch.<T>Storage, key, location,
/// numel); torch._utils._rebuild_tensor_v2 / _rebuild_tensor (→ TorchTensorRef),
/// _rebuild_parameter / _rebuild_parameter_with_state (the Parameter's extra state is dropped);
/// collections.OrderedDict (→ Dict; attributes BUILD gives it, such as a state_dict's `_metadata`,
/// are dropped); torch.Size (→ tuple); builtins.set / frozenset (→ list); collections.defaultdict
/// (→ dict); copyreg._reconstructor; and a few value classes recorded with their arguments as an
/// OpaqueObject, never called (pathlib paths, datetime.datetime/date/timedelta, torch.device). Any other global becomes an
/// OpaqueObject naming it: it may be referred to, instantiated without a call (NEWOBJ), given a
/// state (BUILD) and items, but a pickle that calls it (REDUCE) is refused naming it:
/// "<file>: pickle calls 'os.system', which is not allowed (...)". Nothing is executed.
PyValue parse_torch_pickle(const uint8_t* p, size_t n, const std::string& file, const PickleLimits& limits = {});

/// Writes protocol 2. Arrays are written as numpy under Python 2 writes them (what VOCASET's
/// pickles hold): `numpy.core.multiarray._reconstruct` GLOBAL, BUILD state (1, shape,
/// numpy.dtype('f8', 0, 1) with state (3, '<', None, None, None, -1, -1, 0), is_fortran, raw data
/// as SHORT_BINSTRING/BINSTRING). Python 3 loads them with pickle.load(f, encoding='latin1') (or
/// encoding='bytes'). str is BINUNICODE; bytes are `_codecs.encode(latin1 text, 'latin1')` as
/// Python 3 writes them, so they load as bytes in Python 3 whatever the encoding. Supports
/// dict/list/tuple/str/bytes/int/float/bool/None and NdArray (dtypes DType::parse accepts);
/// TorchTensorRef and OpaqueObject values are refused (InputError).
/// Written to a temporary file and renamed (atomic).
/// \throw InputError(path, ...) for a value that cannot be written (invalid UTF-8 str, array
///        data not matching its shape, data over 2 GiB), IOError when writing fails.
void write_pickle(const std::string& path, const PyValue& v);
std::string pickle_bytes(const PyValue& v);

}  // namespace lipbench::io
