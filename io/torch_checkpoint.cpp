#include "io/torch_checkpoint.hpp"

#include <algorithm>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>

#include "core/error.hpp"
#include "io/mapped_file.hpp"
#include "io/zip_archive.hpp"

namespace lipbench::io {
namespace {

/// torch.save's legacy format starts with the pickled magic number 0x1950a86a20f9469cfc6c
/// (protocol 2: PROTO 2, LONG1 of 10 bytes).
constexpr unsigned char kLegacyMagic[] = {0x80, 0x02, 0x8a, 0x0a, 0x6c, 0xfc, 0x9c, 0x46,
                                          0xf9, 0x20, 0x6a, 0xa8, 0x50, 0x19};

bool is_legacy(const uint8_t* p, size_t n) {
  if (n >= sizeof kLegacyMagic && std::memcmp(p, kLegacyMagic, sizeof kLegacyMagic) == 0) return true;
  // torch < 0.4 wrote a tar archive (members 'sys_info', 'pickle', 'storages', 'tensors').
  return n >= 262 && std::memcmp(p + 257, "ustar", 5) == 0;
}

bool is_zip(const uint8_t* p, size_t n) { return n >= 4 && p[0] == 'P' && p[1] == 'K' && p[2] == 3 && p[3] == 4; }

bool ends_with(const std::string& s, const std::string& suf) {
  return s.size() >= suf.size() && s.compare(s.size() - suf.size(), suf.size(), suf) == 0;
}

/// The archive's top folder: the one `<name>/data.pkl` member.
std::string archive_folder(const ZipArchive& z, const std::string& path) {
  std::vector<std::string> found;
  for (const ZipMember& m : z.members()) {
    if (!ends_with(m.name, "/data.pkl")) continue;
    const std::string folder = m.name.substr(0, m.name.size() - 9);
    if (folder.find('/') == std::string::npos && !folder.empty()) found.push_back(folder);
  }
  if (found.empty())
    throw FormatError(path, "zip archive without a '<name>/data.pkl' member: not a PyTorch checkpoint (torch.save)");
  if (found.size() > 1)
    throw FormatError(path, "zip archive with " + std::to_string(found.size()) + " data.pkl members ('" + found[0] +
                                "/data.pkl', '" + found[1] + "/data.pkl'): not one PyTorch checkpoint");
  return found[0];
}

ZipData read_member(const ZipArchive& z, const ZipMember& m, size_t max_bytes, bool crc, const std::string& path) {
  try {
    return z.read(m, max_bytes, crc);
  } catch (const FormatError& e) {
    throw FormatError(path, "member '" + m.name + "': " + e.located_reason());
  }
}

std::string small_text(const ZipArchive& z, const std::string& name, const std::string& path) {
  const ZipMember* m = z.find(name);
  if (!m) return "";
  const ZipData d = read_member(z, *m, 4096, true, path);
  std::string s(reinterpret_cast<const char*>(d.data), d.size);
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

std::string shape_text(const std::vector<int64_t>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + "]";
}

/// An opaque root or value that is a whole nn.Module (its pickled state has `_modules`).
bool is_module_object(const PyValue& v) {
  if (!v.is_object()) return false;
  const OpaqueObject& o = v.as_object();
  return o.instance && o.state.is_dict() && (o.state.get("_modules") || o.state.get("_parameters"));
}

[[noreturn]] void refuse_object(const std::string& path, const OpaqueObject& o) {
  if (o.instance && o.state.is_dict() && (o.state.get("_modules") || o.state.get("_parameters")))
    throw FormatError(path, "pickle refers to class '" + o.cls +
                                "' (a whole pickled module, not a state_dict); save model.state_dict() instead");
  throw FormatError(path, "the checkpoint is a pickled '" + o.cls + "' " + (o.instance ? "object" : "global") +
                              ", not a state_dict (a dict of tensors)");
}

bool all_tensors(const PyValue::Dict& d) {
  for (const auto& [k, v] : d)
    if (!v.is_tensor()) return false;
  return true;
}

struct Holder {
  std::shared_ptr<const MappedFile> map;
  std::vector<std::shared_ptr<const void>> buffers;
};

/// Checked a·b + c for non-negative int64; nullopt on overflow.
std::optional<int64_t> mul_add(int64_t a, int64_t b, int64_t c) {
  if (a != 0 && b > (std::numeric_limits<int64_t>::max() - c) / a) return std::nullopt;
  return a * b + c;
}

/// Copies the strided elements of `t` from `src` (storage start) into `dst`, row-major.
void gather(const TorchTensorRef& t, size_t item, const uint8_t* src, uint8_t* dst, int64_t numel) {
  const size_t nd = t.size.size();
  std::vector<int64_t> idx(nd, 0);
  for (int64_t k = 0; k < numel; ++k) {
    int64_t e = t.offset;
    for (size_t d = 0; d < nd; ++d) e += idx[d] * t.stride[d];
    std::memcpy(dst + static_cast<size_t>(k) * item, src + static_cast<size_t>(e) * item, item);
    for (size_t d = nd; d-- > 0;) {
      if (++idx[d] < t.size[d]) break;
      idx[d] = 0;
    }
  }
}

}  // namespace

bool is_torch_checkpoint(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char head[sizeof kLegacyMagic] = {};
  in.read(reinterpret_cast<char*>(head), sizeof head);
  const auto got = static_cast<size_t>(in.gcount());
  if (got == sizeof head && std::memcmp(head, kLegacyMagic, sizeof head) == 0) return true;
  if (!is_zip(head, got)) return false;
  try {
    const ZipArchive z = ZipArchive::open(path);
    archive_folder(z, path);
    return true;
  } catch (const Error&) {
    return false;
  }
}

const TensorView& TorchCheckpoint::at(const std::string& name) const {
  auto it = tensors_.find(name);
  if (it == tensors_.end()) throw FormatError(path_, "tensor '" + name + "' is missing");
  return it->second;
}

TorchCheckpoint TorchCheckpoint::open(const std::string& path, const TorchOpenOptions& options) {
  return open(MappedFile::open(path, /*huge_pages=*/true), options);
}

TorchCheckpoint TorchCheckpoint::open(std::shared_ptr<const MappedFile> map, const TorchOpenOptions& options) {
  const std::string path = map->path();
  const uint8_t* p = map->data();
  const size_t n = map->size();
  if (is_legacy(p, n))
    throw UnsupportedFormatError(path, "legacy PyTorch format (before torch 1.6); re-save it with "
                                       "torch.save(torch.load(X), Y), which writes the zip format");
  if (!is_zip(p, n)) {
    if (n >= 2 && p[0] == 0x80 && p[1] <= 5)
      throw FormatError(path, "a plain pickle, not a PyTorch checkpoint (torch.save writes a zip archive)");
    throw FormatError(path, "not a PyTorch checkpoint (neither a zip archive nor a pickle)");
  }
  const ZipArchive z = ZipArchive::from_map(map, path, "zip archive");

  TorchCheckpoint ck;
  ck.path_ = path;
  ck.map_ = map;
  ck.archive_ = archive_folder(z, path);
  const std::string& folder = ck.archive_;
  if (z.find(folder + "/constants.pkl"))
    throw FormatError(path, "a TorchScript module (torch.jit.save), not a torch.save checkpoint; save "
                            "model.state_dict() with torch.save instead");

  const std::string order = small_text(z, folder + "/byteorder", path);
  if (!order.empty() && order != "little")
    throw FormatError(path, "byte order '" + order + "' (member '" + folder +
                                "/byteorder'): only little-endian checkpoints are read");
  std::string version = small_text(z, folder + "/version", path);
  if (version.empty()) version = small_text(z, folder + "/.data/version", path);
  if (!version.empty()) {
    int64_t v = 0;
    for (char c : version) {
      if (c < '0' || c > '9' || v > 1'000'000) throw FormatError(path, "member '" + folder + "/version' is not a number");
      v = v * 10 + (c - '0');
    }
    ck.version_ = v;
  }

  const ZipMember* pkl = z.find(folder + "/data.pkl");
  const ZipData pd = read_member(z, *pkl, kMaxTorchPickleBytes, options.verify_crc, path);
  const PyValue root = parse_torch_pickle(pd.data, pd.size, path);

  // ---- which dict is the state dict -------------------------------------------------------
  const PyValue::Dict* sd = nullptr;
  if (!root.is_dict()) {
    if (root.is_object()) refuse_object(path, root.as_object());
    throw FormatError(path, "the checkpoint holds a " + root.kind_name() + ", not a state_dict (a dict of tensors)");
  }
  const PyValue::Dict& rd = root.as_dict();
  bool tensors_of_root = false;
  if (all_tensors(rd)) {
    sd = &rd;
  } else {
    for (const char* key : {"state_dict", "model_state_dict", "model", "module"}) {
      const PyValue* v = root.get(key);
      if (!v) continue;
      if (v->is_dict()) {
        sd = &v->as_dict();
        ck.state_dict_key_ = key;
        break;
      }
      if (is_module_object(*v)) refuse_object(path, v->as_object());
    }
    if (!sd) {
      sd = &rd;
      tensors_of_root = true;
    }
  }
  if (sd != &rd || tensors_of_root) {
    for (const auto& [k, v] : rd) {
      if (tensors_of_root ? v.is_tensor() : (k.is_str() && k.as_str() == ck.state_dict_key_)) continue;
      ck.entries_.emplace_back(k, v);
    }
  }

  // ---- the tensors --------------------------------------------------------------------------
  auto holder = std::make_shared<Holder>();
  holder->map = map;
  std::map<std::string, ZipData> storages;  // key → member bytes
  // Copies of strided tensors: overlapping or zero strides can make a tensor larger than its
  // storage, so a small hostile file could ask for a huge gather. Real checkpoints copy at most
  // their own size; the budget is twice the file plus 64 MiB.
  size_t copy_budget = 2 * n + (size_t{1} << 26);
  for (const auto& [k, v] : *sd) {
    if (tensors_of_root && !v.is_tensor()) continue;
    const std::string where = ck.state_dict_key_.empty() ? "state_dict" : "'" + ck.state_dict_key_ + "'";
    if (!k.is_str()) throw FormatError(path, where + " has a key of type " + k.kind_name() + " (tensor names are str)");
    const std::string& name = k.as_str();
    if (!v.is_tensor()) {
      if (v.is_object())
        throw FormatError(path, "tensor '" + name + "' in " + where + " is a pickled '" + v.as_object().cls +
                                    "' object, not a tensor");
      throw FormatError(path, "entry '" + name + "' in " + where + " is a " + v.kind_name() + ", not a tensor");
    }
    const TorchTensorRef& t = v.as_tensor();
    const size_t item = TensorView::itemsize(t.dtype);
    const std::string member = folder + "/data/" + t.storage_key;
    auto it = storages.find(t.storage_key);
    if (it == storages.end()) {
      const ZipMember* m = z.find(member);
      if (!m)
        throw FormatError(path, "tensor '" + name + "': its storage, member '" + member +
                                    "', is missing from the archive (truncated or incomplete checkpoint)");
      ZipData d = read_member(z, *m, kMaxTorchStorageBytes, options.verify_crc, path);
      it = storages.emplace(t.storage_key, std::move(d)).first;
    }
    const ZipData& data = it->second;
    const auto need = mul_add(t.storage_numel, static_cast<int64_t>(item), 0);
    if (!need || static_cast<uint64_t>(*need) > data.size)
      throw FormatError(path, "tensor '" + name + "': storage member '" + member + "' has " + std::to_string(data.size) +
                                  " bytes, the pickle declares " + std::to_string(t.storage_numel) + " elements of " +
                                  t.dtype + " (" + (need ? std::to_string(*need) : std::string("too many")) + " bytes)");
    // Elements, and the last storage element the tensor reaches.
    int64_t numel = 1;
    std::optional<int64_t> last = t.offset;
    for (size_t d = 0; d < t.size.size(); ++d) {
      const auto nn = mul_add(numel, t.size[d], 0);
      if (!nn) throw FormatError(path, "tensor '" + name + "': size " + shape_text(t.size) + " is too large");
      numel = *nn;
      if (t.size[d] > 0 && last) last = mul_add(t.size[d] - 1, t.stride[d], *last);
    }
    if (numel > 0 && (!last || *last >= t.storage_numel))
      throw FormatError(path, "tensor '" + name + "' of size " + shape_text(t.size) + ", stride " + shape_text(t.stride) +
                                  " and offset " + std::to_string(t.offset) + " reaches element " +
                                  (last ? std::to_string(*last) : std::string("beyond 2^63")) + " of a storage of " +
                                  std::to_string(t.storage_numel) + " (member '" + member + "')");
    bool contiguous = true;
    int64_t expect = 1;
    for (size_t d = t.size.size(); d-- > 0;) {
      if (t.size[d] != 1 && t.stride[d] != expect) contiguous = false;
      expect *= t.size[d];
    }
    TensorView view;
    view.name = name;
    view.dtype = t.dtype;
    view.shape = t.size;
    view.nbytes = static_cast<size_t>(numel) * item;
    if (numel == 0) {
      view.data = data.data;
    } else if (contiguous) {
      view.data = data.data + static_cast<size_t>(t.offset) * item;
      if (data.in_map) ++ck.zero_copy_;
    } else {
      if (view.nbytes > copy_budget)
        throw FormatError(path, "tensor '" + name + "' of size " + shape_text(t.size) + " and stride " +
                                    shape_text(t.stride) + " would be copied into " + std::to_string(view.nbytes) +
                                    " bytes, far more than the file holds; refusing to allocate");
      copy_budget -= view.nbytes;
      std::shared_ptr<uint8_t[]> buf(new uint8_t[view.nbytes]);
      gather(t, item, data.data, buf.get(), numel);
      view.data = buf.get();
      holder->buffers.emplace_back(buf, buf.get());
    }
    if (!ck.tensors_.emplace(name, std::move(view)).second)
      throw FormatError(path, "tensor '" + name + "' appears twice in " + where);
  }
  for (auto& [key, d] : storages)
    if (!d.in_map) holder->buffers.push_back(d.owner);  // inflated storages that views point into
  ck.owner_ = holder;
  return ck;
}

std::string common_name_prefix(const std::map<std::string, TensorView>& tensors) {
  if (tensors.size() < 2) return "";
  const std::string& a = tensors.begin()->first;
  const std::string& b = tensors.rbegin()->first;  // sorted: the shared prefix of first and last is everyone's
  size_t k = 0;
  while (k < a.size() && k < b.size() && a[k] == b[k]) ++k;
  const size_t dot = a.rfind('.', k == 0 ? 0 : k - 1);
  if (k == 0 || dot == std::string::npos) return "";
  return a.substr(0, dot + 1);
}

std::map<std::string, TensorView> strip_prefix(const std::map<std::string, TensorView>& tensors,
                                               const std::string& prefix) {
  std::map<std::string, TensorView> out;
  for (const auto& [name, t] : tensors) {
    const bool has = !prefix.empty() && name.rfind(prefix, 0) == 0;
    TensorView v = t;
    v.name = has ? name.substr(prefix.size()) : name;
    const std::string key = v.name;
    if (!out.emplace(key, std::move(v)).second)
      throw FormatError(InputName("state_dict"), "tensor '" + key + "' appears twice once the prefix '" + prefix + "' is removed");
  }
  return out;
}

}  // namespace lipbench::io
