// Reading weights files into tensor tables and loading any family's model (runner/model.hpp).
#include "runner/model.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <cstdio>
#include <filesystem>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "io/mapped_file.hpp"
#include "io/torch_checkpoint.hpp"
#include "runner/codetalker.hpp"
#include "runner/families.hpp"

namespace lipbench::runner {
namespace fs = std::filesystem;

namespace {

/// Removes a wrapper prefix under which the network sits (its wav2vec 2.0 encoder, which every
/// family has, is under the prefix); tensors outside it (a Lightning module's other parts) are dropped.
void strip_wrapper_prefix(TensorTable& t) {
  for (bool again = true; again;) {
    again = false;
    for (const std::string pre : {"nn_model.", "model.", "module."}) {
      bool under = false;
      for (const auto& [name, v] : t.tensors) under = under || name.rfind(pre + "audio_encoder.", 0) == 0;
      if (!under) continue;
      std::map<std::string, io::TensorView> out;
      for (auto& [name, v] : t.tensors)
        if (name.rfind(pre, 0) == 0) {
          io::TensorView w = v;
          w.name = name.substr(pre.size());
          out.emplace(w.name, std::move(w));
        }
      t.tensors = std::move(out);
      again = true;
      break;
    }
  }
}

}  // namespace

TensorTable tensor_table(io::SafeTensors st) {
  auto owner = std::make_shared<io::SafeTensors>(std::move(st));
  TensorTable t;
  t.tensors = owner->tensors();
  t.metadata = owner->metadata();
  t.path = owner->path();
  t.owner = owner;
  return t;
}

TensorTable read_tensor_table(const std::string& path, const std::optional<HashCacheOptions>& hash) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw NotFoundError(path, "no such file");
  if (fs::is_directory(path, ec)) throw InputError(path, "is a folder, not a weights file");
  // The file is opened once: its kind told from the map's first bytes, its tensors viewed in the
  // map, its identity and its hash taken from the same open file (not from the path again, which
  // may name another file by the time the run record is written).
  std::shared_ptr<const io::MappedFile> map = io::MappedFile::open(path, /*huge_pages=*/true);
  const uint8_t* p = map->data();
  const size_t n = map->size();
  const FileIdentity id = file_identity(map->fd(), path);
  std::shared_ptr<FileHashTask> task;
  if (hash) task = std::make_shared<FileHashTask>(map->fd(), path, *hash);  // overlaps parsing, loading and predicting
  TensorTable t;
  if (n >= 9 && p[8] == '{') {
    t = tensor_table(io::SafeTensors::parse(map, p, n, path));
  } else if ((n >= 4 && std::memcmp(p, "PK\x03\x04", 4) == 0) || io::is_torch_checkpoint(path)) {
    // A zip archive is opened as a checkpoint even when damaged, so that the error says what is wrong.
    // .pth, .pt, .pth.tar, Lightning .ckpt: the state dict (io/torch_checkpoint.hpp), read in place.
    // (is_torch_checkpoint reads the path's first bytes again, for a file that is no zip: a legacy
    // checkpoint, which is refused, or no weights file at all.)
    auto ck = std::make_shared<io::TorchCheckpoint>(io::TorchCheckpoint::open(map));
    t.tensors = ck->tensors();
    t.path = path;
    t.owner = ck;
  } else {
    throw UnsupportedFormatError(path, "is not a weights file lipbench reads (a safetensors file, or a PyTorch "
                                       "checkpoint .pth/.pt/.pth.tar/.ckpt)");
  }
  t.file = std::move(map);
  t.identity = id;
  t.hash = std::move(task);
  strip_wrapper_prefix(t);
  return t;
}

void prefetch_tensors(const TensorTable& t) noexcept {
#ifdef MADV_POPULATE_READ
  std::vector<std::pair<uintptr_t, uintptr_t>> r;
  for (const auto& [name, v] : t.tensors)
    if (v.data && v.nbytes) r.emplace_back(reinterpret_cast<uintptr_t>(v.data), reinterpret_cast<uintptr_t>(v.data) + v.nbytes);
  std::sort(r.begin(), r.end());
  const uintptr_t page = static_cast<uintptr_t>(::sysconf(_SC_PAGESIZE));
  // Tensors stored one after the other (every format lipbench reads) merge into one range; a gap of
  // more than a megabyte (another allocation) starts a new one.
  for (size_t i = 0; i < r.size();) {
    uintptr_t b = r[i].first / page * page, e = r[i].second;
    size_t j = i + 1;
    for (; j < r.size() && r[j].first <= e + (1u << 20); ++j) e = std::max(e, r[j].second);
    ::madvise(reinterpret_cast<void*>(b), e - b, MADV_POPULATE_READ);
    i = j;
  }
#else
  (void)t;
#endif
}


namespace {

LoadedFile loaded_file(const TensorTable& t, const std::string& role) {
  LoadedFile f;
  f.path = t.path;
  f.role = role;
  f.identity = t.identity;
  f.metadata = t.metadata;
  f.hash_task = t.hash;
  if (t.hash) f.sha256 = t.hash->result();
  return f;
}

}  // namespace

std::unique_ptr<Model> load_model(const std::string& path, const LoadOptions& o) {
  TensorTable t = read_tensor_table(path, o.hash);
  const Recognition r = recognise(t, o);
  if (r.arch.empty()) throw InputError(path, r.reason);
  const Family& f = *find_family(r.arch);
  if (!f.load && !f.load_two)
    throw InputError(path, "is a " + r.arch + " model (" + r.reason + "), but this build of lipbench has no " + r.arch +
                               " runner");
  if (r.dataset.empty())
    throw InputError(path, "the tensor shapes do not say which dataset set-up the " + r.arch +
                               " model is for: give " + option_ref("dataset") + " vocaset or " + option_ref("dataset") + " biwi");
  LoadOptions lo = o;
  lo.arch = r.arch;
  lo.dataset = r.dataset;
  // One table per family drives validation (whisper-style: the first missing, unknown or
  // mis-shaped tensor named with the shape it has and the shape expected) and binding.
  // Tensors no family computes with (PPE.pe, the periodic positional encoding's buffer, rebuilt
  // from the period; wav2vec 2.0's masked_spec_embed and lm_head.*) are not "unknown" unless the
  // family's table lists them.
  if (f.expected) io::validate_tensors(t.tensors, f.expected(t, r.dataset), ImitatorConfig::ignored_tensor, path);
  LoadInfo info;
  info.arch = r.arch;
  info.dataset = r.dataset;
  info.recognised_by = r.reason;
  info.files.push_back(loaded_file(t, "model"));
  if (f.load_two) {
    const std::string vq = o.vqvae.empty() ? find_codetalker_vqvae(path) : o.vqvae;
    lo.vqvae = vq;
    TensorTable second = read_tensor_table(vq, o.hash);
    info.files.push_back(loaded_file(second, "vqvae"));
    std::unique_ptr<Model> m = f.load_two(t, second, lo);
    m->loaded_ = std::move(info);
    return m;
  }
  if (!o.vqvae.empty())
    throw OptionError("vqvae", "is for CodeTalker's stage-1 VQ-VAE; " + path + " is a " + r.arch + " model");
  std::unique_ptr<Model> m = f.load(t, lo);
  if (r.arch == "imitator") info.configs = split_commas(o.config);  // read by imitator_config
  m->loaded_ = std::move(info);
  return m;
}

}  // namespace lipbench::runner
