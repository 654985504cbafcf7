#pragma once
/// \file torch_checkpoint.hpp
/// PyTorch checkpoints read directly (docs/FORMATS.md, "PyTorch checkpoints"): `.pth`, `.pt`,
/// `.pth.tar` and Lightning `.ckpt` files in torch.save's zip format (torch ≥ 1.6), without
/// Python and without executing anything.
///
///   TorchCheckpoint ck = TorchCheckpoint::open("biwi.pth");
///   const TensorView& w = ck.at("audio_encoder.feature_projection.projection.weight");
///   std::vector<float> f = w.to_float();                      // any dtype → float
///   auto sd = strip_prefix(ck.tensors(), "model.");            // Lightning: "model.x" → "x"
///   for (const auto& [key, value] : ck.entries()) ...         // epoch, hyper_parameters, ...
///
/// The archive: `<archive>/data.pkl` (the pickled object), `<archive>/data/<key>` (one member per
/// storage, raw little-endian elements), `<archive>/version`, optionally `<archive>/byteorder`
/// ("little"; "big" is refused) and `<archive>/.data/...`. The top folder's name varies (torch
/// takes the file's stem); exactly one `*/data.pkl` must exist.
///
/// The state dict, in this order of preference:
///  1. the root, when it is a dict whose values are all tensors (torch.save(model.state_dict()));
///  2. root["state_dict"] (CodeTalker's .pth.tar {'epoch', 'state_dict', 'optimizer'}, Lightning's
///     .ckpt {'state_dict', 'hyper_parameters', 'optimizer_states', ...}), else
///     root["model_state_dict"], root["model"], root["module"] when that is a dict;
///  3. otherwise the tensor-valued entries of the root dict.
/// The names are kept as stored (`model.` and similar prefixes are the caller's: strip_prefix).
/// The root's other entries are `entries()`, as plain values (tensors elsewhere, in optimizer
/// states say, appear there as TorchTensorRef and are never read).
///
/// The pickle is read by io/pickle.hpp's `parse_torch_pickle`. Allow-list, on top of the plain
/// reader's numpy globals: collections.OrderedDict; torch._utils._rebuild_tensor_v2,
/// _rebuild_tensor, _rebuild_parameter, _rebuild_parameter_with_state; torch.Size; the storage
/// types torch.FloatStorage (F32), DoubleStorage (F64), HalfStorage (F16), BFloat16Storage (BF16),
/// LongStorage (I64), IntStorage (I32), ShortStorage (I16), CharStorage (I8), ByteStorage (U8),
/// BoolStorage (BOOL), in persistent IDs ('storage', type, key, location, numel) — what torch 1.6
/// to 2.x writes (checked against Debian's python3-torch 1.13); copyreg._reconstructor; builtins.set
/// and frozenset, read as lists (a pickled module's _non_persistent_buffers_set);
/// collections.defaultdict, read as a dict; pathlib.PosixPath / WindowsPath / PurePosixPath /
/// PureWindowsPath, datetime.datetime / date / timedelta and torch.device, whose calls are recorded
/// (class and arguments), not made. Any other
/// global (argparse.Namespace, Lightning's AttributeDict, omegaconf's classes, torch.float32) is
/// an opaque name (io::OpaqueObject): it may be named, instantiated without a call (NEWOBJ) and
/// given a state, and is never imported or called; a pickle that calls one (REDUCE) is refused
/// naming it ("pickle calls 'os.system', which is not allowed ..."). Such an object inside the
/// state dict is an error naming the tensor and the class; a root that is one is an error
/// naming the class ("a whole pickled module, not a state_dict" when its state has `_modules`).
///
/// \note Zero-copy: a tensor whose storage member is stored uncompressed (torch never compresses)
/// and which is contiguous (row-major strides) points into the memory map of the file, 64-byte
/// aligned as torch writes it. Non-contiguous tensors (a saved transpose), and tensors of a
/// deflated member, are gathered into owned buffers, exactly (element by element, strides and
/// storage offset applied). Several tensors may share one storage at different offsets.
/// Every member read is checked against its CRC-32 unless `TorchOpenOptions::verify_crc` is off.
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "io/pickle.hpp"
#include "io/safetensors.hpp"  // TensorView

namespace lipbench::io {

class MappedFile;

/// Largest data.pkl accepted (bytes) and largest deflated storage inflated.
inline constexpr size_t kMaxTorchPickleBytes = size_t{1} << 31;
inline constexpr size_t kMaxTorchStorageBytes = size_t{16} << 30;

struct TorchOpenOptions {
  /// Check the CRC-32 of data.pkl and of every storage a state-dict tensor uses (about 1 GB/s).
  bool verify_crc = true;
};

class TorchCheckpoint {
 public:
  /// \throw NotFoundError / InputError when the file cannot be opened; UnsupportedFormatError for
  /// the legacy (pre-1.6) format; FormatError(path, ...) for anything malformed: not a zip archive,
  /// a truncated or corrupt member ("member 'm/data/3': CRC-32 mismatch ..."), a missing storage
  /// ("storage 'm/data/3' ... is missing"), a storage too small for a tensor's size, stride and
  /// offset, a refused global, a root or state-dict entry that is not a tensor, a TorchScript
  /// archive (torch.jit.save: it has `<archive>/constants.pkl`).
  static TorchCheckpoint open(const std::string& path, const TorchOpenOptions& options = {});
  /// The same from a file already mapped (MappedFile::open(path, true)), errors naming map->path().
  static TorchCheckpoint open(std::shared_ptr<const MappedFile> map, const TorchOpenOptions& options = {});

  /// The state dict: name → tensor, names as stored. Every view is contiguous, row-major.
  const std::map<std::string, TensorView>& tensors() const noexcept { return tensors_; }
  bool contains(const std::string& name) const { return tensors_.count(name) != 0; }
  /// \throw FormatError(path, "tensor 'x' is missing")
  const TensorView& at(const std::string& name) const;
  /// Where the state dict was found: "" (the root), "state_dict", "model_state_dict", "model", ...
  const std::string& state_dict_key() const noexcept { return state_dict_key_; }
  /// The root dict's other entries in file order (epoch, hyper_parameters, optimizer, ...).
  const PyValue::Dict& entries() const noexcept { return entries_; }
  /// The archive's top folder ("biwi" for biwi.pth) and the `version` record (3 for torch 1.13).
  const std::string& archive_name() const noexcept { return archive_; }
  int64_t version() const noexcept { return version_; }
  /// Tensors that point into the memory map (the others were copied: strided or deflated).
  size_t zero_copy_count() const noexcept { return zero_copy_; }
  const std::string& path() const noexcept { return path_; }
  /// Keeps the map and every owned buffer alive (for runner::TensorTable::owner).
  std::shared_ptr<const void> owner() const noexcept { return owner_; }
  const std::shared_ptr<const MappedFile>& map() const noexcept { return map_; }

 private:
  std::map<std::string, TensorView> tensors_;
  PyValue::Dict entries_;
  std::string state_dict_key_, archive_, path_;
  int64_t version_ = 0;
  size_t zero_copy_ = 0;
  std::shared_ptr<const void> owner_;
  std::shared_ptr<const MappedFile> map_;
};

/// True when the file starts like a torch.save file: a zip archive with a `*/data.pkl` member, or
/// a legacy pickle (torch's magic number). Reads only the first bytes and the zip directory.
bool is_torch_checkpoint(const std::string& path);

/// The longest prefix ending in '.' that every name shares ("model." for a Lightning module whose
/// network is `self.model`), "" when there is none or only one tensor.
std::string common_name_prefix(const std::map<std::string, TensorView>& tensors);

/// The tensors with `prefix` removed from the names that start with it (the others unchanged);
/// each view's `name` follows. \throw FormatError(InputName("state_dict"), "tensor 'x' ... twice") when removing it makes
/// two names equal.
std::map<std::string, TensorView> strip_prefix(const std::map<std::string, TensorView>& tensors,
                                               const std::string& prefix);

}  // namespace lipbench::io
