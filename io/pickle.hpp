#pragma once
/// \file pickle.hpp
/// A restricted unpickler: protocols 0–5 and Python-2 pickles (VOCASET, FLAME_masks.pkl). It
/// executes nothing: the only globals it accepts are the numpy array reconstruction ones
/// (numpy.core.multiarray._reconstruct, numpy.ndarray, numpy.dtype, numpy.core.multiarray.scalar,
/// also under numpy._core.*) and _codecs.encode; any other global is a FormatError naming it.
/// Python-2 byte strings (STRING, BINSTRING, SHORT_BINSTRING) are decoded as latin1, as Python 3
/// does with pickle.load(f, encoding='latin1').
///
///   PyValue v = read_pickle("templates.pkl");
///   for (auto& [k, arr] : v.as_dict()) { NdArray a = arr.as_array(); ... }
///   write_pickle("masks.pkl", PyValue::dict({{"lips", PyValue(ndarray)}}));  // protocol 2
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

  /// Accessors throw FormatError("", "expected <kind>, got <kind>") on a kind mismatch; callers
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
  /// Dict lookup by exact str key; nullptr if absent or not a dict.
  const PyValue* get(const std::string& key) const;
  /// "dict", "list", "ndarray", ... for messages.
  std::string kind_name() const;

 private:
  std::variant<PyNone, bool, int64_t, double, std::string, Bytes, std::shared_ptr<List>,
               std::shared_ptr<Tuple>, std::shared_ptr<Dict>, std::shared_ptr<NdArray>>
      v_;
};

struct PickleLimits {
  size_t max_depth = 1000;  ///< nesting of containers / stack size bound
};

/// \throw FormatError(file, ...) for truncation, unknown opcodes, refused globals ("global
/// 'os.system' is not allowed"), malformed numpy states, or bounds exceeded.
PyValue read_pickle(const std::string& path, const PickleLimits& limits = {});
PyValue parse_pickle(const uint8_t* p, size_t n, const std::string& file, const PickleLimits& limits = {});

/// Writes protocol 2 (readable by Python 2 and 3; arrays as numpy's _reconstruct + BUILD, loadable
/// with pickle.load(f, encoding='latin1')). Supports dict/list/tuple/str/bytes/int/float/bool/None
/// and NdArray. Atomic. \throw IOError
void write_pickle(const std::string& path, const PyValue& v);
std::string pickle_bytes(const PyValue& v);

}  // namespace lipbench::io
