#include "io/safetensors.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/fd_io.hpp"
#include "io/mapped_file.hpp"
#include "io/ndarray.hpp"

namespace lipbench::io {

static_assert(std::endian::native == std::endian::little, "safetensors data is little-endian; add byte swapping");

namespace {

std::string shape_string(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

/// numel × itemsize without overflow; false when it does not fit in 63 bits.
bool byte_size(const std::vector<int64_t>& shape, size_t itemsize, uint64_t& out) {
  constexpr uint64_t kMax = static_cast<uint64_t>(std::numeric_limits<int64_t>::max());
  uint64_t n = 1;
  for (int64_t d : shape) {
    if (d < 0) return false;
    const auto u = static_cast<uint64_t>(d);
    if (u != 0 && n > kMax / u) return false;
    n *= u;
  }
  if (itemsize != 0 && n > kMax / itemsize) return false;
  out = n * itemsize;
  return true;
}

template <typename T>
T load(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

template <typename T>
void convert(const uint8_t* p, size_t n, std::vector<float>& out) {
  for (size_t i = 0; i < n; ++i) out[i] = static_cast<float>(load<T>(p + i * sizeof(T)));
}

/// A non-negative JSON integer, or false.
bool get_uint(const nlohmann::json& j, uint64_t& out) {
  if (j.is_number_unsigned()) {
    out = j.get<uint64_t>();
    return true;
  }
  if (j.is_number_integer() && j.get<int64_t>() >= 0) {
    out = static_cast<uint64_t>(j.get<int64_t>());
    return true;
  }
  return false;
}

}  // namespace

// ------------------------------------------------------------------------------------ TensorView

int64_t TensorView::numel() const noexcept {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;  // bounded by parse()
  return n;
}

size_t TensorView::itemsize(const std::string& dtype) noexcept {
  if (dtype == "F64" || dtype == "I64") return 8;
  if (dtype == "F32" || dtype == "I32") return 4;
  if (dtype == "F16" || dtype == "BF16" || dtype == "I16") return 2;
  if (dtype == "I8" || dtype == "U8" || dtype == "BOOL") return 1;
  return 0;
}

const float* TensorView::f32() const noexcept {
  if (dtype != "F32" || reinterpret_cast<uintptr_t>(data) % alignof(float) != 0) return nullptr;
  return reinterpret_cast<const float*>(data);
}

std::vector<float> TensorView::to_float() const {
  const size_t n = static_cast<size_t>(numel());
  std::vector<float> out(n);
  if (n == 0) return out;
  if (dtype == "F32") {
    std::memcpy(out.data(), data, n * sizeof(float));
  } else if (dtype == "F16") {
    for (size_t i = 0; i < n; ++i) out[i] = half_to_float(load<uint16_t>(data + 2 * i));
  } else if (dtype == "BF16") {
    for (size_t i = 0; i < n; ++i)
      out[i] = std::bit_cast<float>(static_cast<uint32_t>(load<uint16_t>(data + 2 * i)) << 16);
  } else if (dtype == "F64") {
    convert<double>(data, n, out);
  } else if (dtype == "I64") {
    convert<int64_t>(data, n, out);
  } else if (dtype == "I32") {
    convert<int32_t>(data, n, out);
  } else if (dtype == "I16") {
    convert<int16_t>(data, n, out);
  } else if (dtype == "I8") {
    convert<int8_t>(data, n, out);
  } else if (dtype == "U8") {
    convert<uint8_t>(data, n, out);
  } else if (dtype == "BOOL") {
    for (size_t i = 0; i < n; ++i) out[i] = data[i] != 0 ? 1.0f : 0.0f;
  } else {
    throw std::logic_error("TensorView::to_float: unknown dtype " + dtype);  // parse() rejects these
  }
  return out;
}

// ----------------------------------------------------------------------------------- SafeTensors

SafeTensors SafeTensors::open(const std::string& path) {
  auto m = MappedFile::open(path, /*huge_pages=*/true);
  const uint8_t* p = m->data();
  const size_t n = m->size();
  SafeTensors st = parse(m, p, n, path);
  st.file_ = std::move(m);
  return st;
}

void SafeTensors::prefetch() const noexcept {
  if (file_) file_->populate(0, file_->size());  // mapped with MADV_HUGEPAGE (open)
}

SafeTensors SafeTensors::parse(std::shared_ptr<const void> owner, const uint8_t* p, size_t n,
                               const std::string& file) {
  if (n < 8) throw FormatError(file, "too short for a safetensors file (" + std::to_string(n) + " bytes)");
  uint64_t hlen = 0;
  for (int i = 7; i >= 0; --i) hlen = (hlen << 8) | p[i];
  if (hlen > kSafetensorsMaxHeader)
    throw FormatError(file, "safetensors header length " + std::to_string(hlen) + " exceeds the limit of " +
                                std::to_string(kSafetensorsMaxHeader) + " bytes");
  if (hlen > n - 8)
    throw FormatError(file, "safetensors header length " + std::to_string(hlen) + " is larger than the file (" +
                                std::to_string(n) + " bytes)");
  const char* h = reinterpret_cast<const char*>(p + 8);
  if (hlen == 0 || h[0] != '{') throw FormatError(file, "safetensors header is not a JSON object");

  // Duplicate names would silently shadow each other in the parsed object: count them.
  std::set<std::string> seen;
  std::string duplicate;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(h, h + hlen, [&](int depth, nlohmann::json::parse_event_t ev, nlohmann::json& v) {
      if (depth == 1 && ev == nlohmann::json::parse_event_t::key && v.is_string() && duplicate.empty() &&
          !seen.insert(v.get<std::string>()).second)
        duplicate = v.get<std::string>();
      return true;
    });
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(file, std::string("safetensors header is not valid JSON: ") + e.what());
  }
  if (!j.is_object()) throw FormatError(file, "safetensors header is not a JSON object");
  if (!duplicate.empty()) throw FormatError(file, "tensor '" + duplicate + "' appears twice in the header");

  SafeTensors st;
  st.owner_ = std::move(owner);
  st.path_ = file;
  const uint8_t* base = p + 8 + hlen;
  const uint64_t data_size = n - 8 - hlen;
  struct Span {
    uint64_t begin, end;
    const std::string* name;
  };
  std::vector<Span> spans;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& name = it.key();
    const nlohmann::json& v = it.value();
    if (name == "__metadata__") {
      if (v.is_null()) continue;
      if (!v.is_object()) throw FormatError(file, "__metadata__ must be a map of strings to strings");
      for (auto m = v.begin(); m != v.end(); ++m) {
        if (!m.value().is_string())
          throw FormatError(file, "__metadata__ entry '" + m.key() + "' is not a string");
        st.metadata_[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    const std::string what = "tensor '" + name + "'";
    if (!v.is_object()) throw FormatError(file, what + ": header entry is not an object");
    auto dt = v.find("dtype"), sh = v.find("shape"), off = v.find("data_offsets");
    if (dt == v.end() || sh == v.end() || off == v.end())
      throw FormatError(file, what + ": header entry needs dtype, shape and data_offsets");
    if (!dt->is_string()) throw FormatError(file, what + ": dtype is not a string");
    TensorView t;
    t.name = name;
    t.dtype = dt->get<std::string>();
    const size_t item = TensorView::itemsize(t.dtype);
    if (item == 0) throw FormatError(file, what + " has unsupported dtype '" + t.dtype + "'");
    if (!sh->is_array() || sh->size() > 64) throw FormatError(file, what + ": shape is not a list of sizes");
    for (const auto& d : *sh) {
      uint64_t u = 0;
      if (!get_uint(d, u) || u > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()))
        throw FormatError(file, what + ": shape is not a list of non-negative integers");
      t.shape.push_back(static_cast<int64_t>(u));
    }
    uint64_t b = 0, e = 0;
    if (!off->is_array() || off->size() != 2 || !get_uint((*off)[0], b) || !get_uint((*off)[1], e))
      throw FormatError(file, what + ": data_offsets is not [begin, end]");
    if (b > e || e > data_size)
      throw FormatError(file, what + ": data_offsets [" + std::to_string(b) + ", " + std::to_string(e) +
                                  "] are outside the data region of " + std::to_string(data_size) + " bytes");
    uint64_t need = 0;
    if (!byte_size(t.shape, item, need)) throw FormatError(file, what + ": shape " + shape_string(t.shape) + " is too large");
    if (need != e - b)
      throw FormatError(file, what + ": data_offsets span " + std::to_string(e - b) + " bytes but shape " +
                                  shape_string(t.shape) + " of " + t.dtype + " needs " + std::to_string(need));
    t.data = base + b;
    t.nbytes = static_cast<size_t>(need);
    auto ins = st.tensors_.emplace(name, std::move(t));
    spans.push_back({b, e, &ins.first->first});
  }
  // As the reference reader: tensors tile the data region exactly (no overlap, no holes, nothing after).
  std::sort(spans.begin(), spans.end(), [](const Span& a, const Span& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
  });
  uint64_t pos = 0;
  const std::string* prev = nullptr;
  for (const Span& s : spans) {
    if (s.begin < pos)
      throw FormatError(file, "tensors '" + *prev + "' and '" + *s.name + "' overlap in the data region");
    if (s.begin > pos)
      throw FormatError(file, "tensor '" + *s.name + "' starts at byte " + std::to_string(s.begin) +
                                  " of the data region but the previous tensor ends at " + std::to_string(pos) +
                                  " (holes are not allowed)");
    if (s.end > s.begin || prev == nullptr) prev = s.name;
    pos = s.end;
  }
  if (pos != data_size)
    throw FormatError(file, "the data region has " + std::to_string(data_size) + " bytes but the tensors cover " +
                                std::to_string(pos));
  return st;
}

const TensorView& SafeTensors::at(const std::string& name) const {
  auto it = tensors_.find(name);
  if (it == tensors_.end()) throw FormatError(path_, "tensor '" + name + "' is missing");
  return it->second;
}

void validate_tensors(const std::map<std::string, TensorView>& tensors,
                      const std::map<std::string, std::vector<int64_t>>& expected,
                      const std::function<bool(const std::string&)>& ignored, const std::string& file) {
  std::set<std::string> names;
  for (const auto& [n, t] : tensors)
    if (!ignored || expected.count(n) || !ignored(n)) names.insert(n);
  for (const auto& [n, s] : expected) names.insert(n);
  for (const std::string& n : names) {
    auto have = tensors.find(n);
    auto want = expected.find(n);
    if (want == expected.end()) throw FormatError(file, "unknown tensor '" + n + "'");
    if (have == tensors.end()) throw FormatError(file, "tensor '" + n + "' is missing");
    if (have->second.shape != want->second)
      throw FormatError(file, "tensor '" + n + "' has wrong shape: got " + shape_string(have->second.shape) +
                                  ", expected " + shape_string(want->second));
  }
}

void SafeTensors::validate(const std::map<std::string, std::vector<int64_t>>& expected,
                           const std::function<bool(const std::string&)>& ignored) const {
  validate_tensors(tensors_, expected, ignored, path_);
}

// ---------------------------------------------------------------------------------------- writer

void write_safetensors(const std::string& path, const std::vector<TensorToWrite>& tensors,
                       const std::map<std::string, std::string>& metadata) {
  std::vector<const TensorToWrite*> sorted;
  std::set<std::string> names;
  for (const auto& t : tensors) {
    if (t.name.empty() || t.name == "__metadata__")
      throw InputError(path, "tensor name '" + t.name + "' cannot be written");
    if (!names.insert(t.name).second) throw InputError(path, "tensor '" + t.name + "' is given twice");
    uint64_t bytes = 0;
    if (!byte_size(t.shape, sizeof(float), bytes) || bytes != t.data.size() * sizeof(float))
      throw InputError(path, "tensor '" + t.name + "' has " + std::to_string(t.data.size()) +
                                 " values but shape " + shape_string(t.shape));
    sorted.push_back(&t);
  }
  std::sort(sorted.begin(), sorted.end(), [](const auto* a, const auto* b) { return a->name < b->name; });

  nlohmann::ordered_json h = nlohmann::ordered_json::object();
  if (!metadata.empty()) {
    nlohmann::ordered_json m = nlohmann::ordered_json::object();
    for (const auto& [k, v] : metadata) m[k] = v;
    h["__metadata__"] = m;
  }
  uint64_t offset = 0;
  for (const auto* t : sorted) {
    const uint64_t bytes = t->data.size() * sizeof(float);
    nlohmann::ordered_json e = nlohmann::ordered_json::object();
    e["dtype"] = "F32";
    e["shape"] = t->shape;
    e["data_offsets"] = {offset, offset + bytes};
    h[t->name] = e;
    offset += bytes;
  }
  std::string header;
  try {
    header = h.dump();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("cannot write the header (names must be UTF-8): ") + e.what());
  }
  header.append((8 - header.size() % 8) % 8, ' ');  // data starts 8-byte aligned, as the reference writer
  uint8_t len[8];
  for (int i = 0; i < 8; ++i) len[i] = static_cast<uint8_t>(static_cast<uint64_t>(header.size()) >> (8 * i));

  AtomicFile out(path);
  int fd = ::open(out.temp_path().c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw IOError(path, std::string("cannot create: ") + std::strerror(errno));
  try {
    write_all(fd, len, sizeof len, path);
    write_all(fd, header.data(), header.size(), path);
    for (const auto* t : sorted) write_all(fd, t->data.data(), t->data.size() * sizeof(float), path);
  } catch (...) {
    ::close(fd);
    throw;
  }
  if (::close(fd) != 0) throw IOError(path, std::string("cannot write: ") + std::strerror(errno));
  out.commit();
}

}  // namespace lipbench::io
