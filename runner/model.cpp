// Reading weights files into tensor tables and loading any family's model (runner/model.hpp).
#include "runner/model.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "io/torch_checkpoint.hpp"
#include "runner/codetalker.hpp"
#include "runner/families.hpp"

namespace lipbench::runner {
namespace fs = std::filesystem;

namespace {

/// The first bytes of a file (fewer for a short file).
std::string head_bytes(const std::string& path, size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string s(n, '\0');
  in.read(s.data(), static_cast<std::streamsize>(n));
  s.resize(static_cast<size_t>(std::max<std::streamsize>(0, in.gcount())));
  return s;
}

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

TensorTable read_tensor_table(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw NotFoundError(path, "no such file");
  if (fs::is_directory(path, ec)) throw InputError(path, "is a folder, not a weights file");
  const std::string head = head_bytes(path, 9);
  TensorTable t;
  if (head.size() == 9 && head[8] == '{') {
    t = tensor_table(io::SafeTensors::open(path));
  } else if (head.rfind("PK\x03\x04", 0) == 0 || io::is_torch_checkpoint(path)) {
    // A zip archive is opened as a checkpoint even when damaged, so that the error says what is wrong.
    // .pth, .pt, .pth.tar, Lightning .ckpt: the state dict (io/torch_checkpoint.hpp), read in place.
    auto ck = std::make_shared<io::TorchCheckpoint>(io::TorchCheckpoint::open(path));
    t.tensors = ck->tensors();
    t.path = path;
    t.owner = ck;
  } else {
    throw UnsupportedFormatError(path, "is not a weights file lipbench reads (a safetensors file, or a PyTorch "
                                       "checkpoint .pth/.pt/.pth.tar/.ckpt)");
  }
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


std::unique_ptr<Model> load_model(const std::string& path, const LoadOptions& o) {
  TensorTable t = read_tensor_table(path);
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
  if (f.load_two) {
    const std::string vq = o.vqvae.empty() ? find_codetalker_vqvae(path) : o.vqvae;
    lo.vqvae = vq;
    return f.load_two(t, read_tensor_table(vq), lo);
  }
  if (!o.vqvae.empty())
    throw OptionError("vqvae", "is for CodeTalker's stage-1 VQ-VAE; " + path + " is a " + r.arch + " model");
  return f.load(t, lo);
}

}  // namespace lipbench::runner
