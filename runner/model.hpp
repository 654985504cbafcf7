#pragma once
/// \file model.hpp
/// One interface for every model family the runner computes (docs/RUNNER.md "Model families"):
/// Imitator, FaceFormer and CodeTalker, for the VOCASET (30 fps) and BIWI (25 fps) set-ups. A family
/// is one file of its own (runner/imitator.cpp, runner/faceformer.cpp, runner/codetalker.cpp); the
/// wav2vec 2.0 audio encoder they share is runner/wav2vec2.*.
///
///   runner::LoadOptions o;            // o.arch = "faceformer"; o.dataset = "biwi"  (override detection)
///   std::unique_ptr<runner::Model> m = runner::load_model("biwi.pth", o);
///   std::vector<float> v = m->predict(audio.data(), audio.size(), template_xyz.data(), 2);  // T × vertice_dim
///
/// A family's tensor table (name → shape, derived from its hyper-parameters) drives both the
/// validation of a checkpoint (whisper-style: the first missing, unknown or mis-shaped tensor is
/// named with the shape it has and the shape expected) and the binding of the weights
/// (runner/weight_binder.hpp).
///
/// What was loaded travels with the model (`Model::loaded()`, docs/RUNNER.md "What loading
/// returns"): the family and set-up, and per weights file its path, identity, metadata and - with
/// `LoadOptions::hash` - its SHA-256, hashed in the background from the file that was mapped, so
/// that the run record never opens a weights file again:
///
///   o.hash = default_hash_cache();                       // core/file_hash.hpp
///   auto m = runner::load_model("m.safetensors", o);
///   ... predict ...
///   std::string sha = m->loaded().files[0].sha256.get();  // waits for the hash, if still under way
#include <cstddef>
#include <cstdint>
#include <future>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/file_hash.hpp"  // FileIdentity, HashCacheOptions, FileHashTask
#include "io/safetensors.hpp"  // io::TensorView

namespace lipbench::io {
class MappedFile;
}

namespace lipbench::runner {

/// The named tensors of one weights file (a lipbench safetensors model or a PyTorch checkpoint),
/// names as the family's official state_dict spells them (a Lightning or wrapper prefix such as
/// `model.` or `nn_model.` already removed). `owner` keeps the data the views point into alive.
struct TensorTable {
  std::map<std::string, io::TensorView> tensors;
  std::map<std::string, std::string> metadata;  ///< safetensors __metadata__; empty for torch files
  std::shared_ptr<const void> owner;
  std::string path;  ///< the file, for error messages
  /// The file as read_tensor_table mapped it (nullptr for a table made in memory): its identity
  /// (fstat of the open file) and, when asked, its SHA-256 from that same open file.
  std::shared_ptr<const io::MappedFile> file;
  FileIdentity identity;
  std::shared_ptr<FileHashTask> hash;  ///< nullptr unless read with a hash cache option
};

/// One weights file as the model was loaded from it.
struct LoadedFile {
  std::string path;   ///< as given (the model) or found (CodeTalker's VQ-VAE beside it)
  std::string role;   ///< "model" or "vqvae"
  FileIdentity identity;  ///< device, inode, size, mtime, ctime of the file mapped
  std::map<std::string, std::string> metadata;  ///< safetensors __metadata__ (empty for a PyTorch checkpoint)
  /// Hex SHA-256 of the file mapped (LoadOptions::hash; from the hash cache or computed by a
  /// background thread while the model runs); not valid() without the option. get() waits.
  std::shared_future<std::string> sha256;
  std::shared_ptr<FileHashTask> hash_task;  ///< keeps sha256 computable while the model lives
};

/// What `load_model` read and decided: the provenance a run record needs.
struct LoadInfo {
  std::string arch;     ///< the family loaded
  std::string dataset;  ///< the set-up
  std::string recognised_by;  ///< Recognition::reason: the tensors and shapes that decided, or the flags
  std::vector<LoadedFile> files;  ///< the weights files, in the order loaded (the model first)
  std::vector<std::string> configs;  ///< LoadOptions::config's files that were read (Imitator .ckpt)
};

/// How `load_model` reads a file. Empty strings: detect / not given.
struct LoadOptions {
  std::string arch;     ///< "imitator", "faceformer" or "codetalker" ("" = recognised from the tensors)
  std::string dataset;  ///< "vocaset" or "biwi" ("" = recognised from the tensor shapes)
  std::string vqvae;    ///< CodeTalker: the stage-1 VQ-VAE checkpoint ("" = looked for beside the model)
  std::string config;   ///< Imitator .ckpt: its yaml, when sizes cannot be inferred from the tensors
  /// Hash every weights file read, in the background, with this cache (core/file_hash.hpp;
  /// default_hash_cache() for the user's, HashCacheOptions{} for none); nullopt: no hash.
  std::optional<HashCacheOptions> hash;
};

/// One loaded model of any family.
class Model {
 public:
  virtual ~Model() = default;
  /// "imitator", "faceformer" or "codetalker".
  virtual std::string arch() const = 0;
  /// "vocaset" or "biwi": the set-up the weights were trained for (frame rate, audio alignment).
  virtual std::string dataset() const = 0;
  /// Output frame rate (30 for vocaset, 25 for biwi).
  virtual double fps() const = 0;
  /// V·3 of the template and of every output frame.
  virtual int vertice_dim() const = 0;
  /// Number of speaking-style conditions (the one-hot's length: the training subjects).
  virtual int num_conditions() const = 0;
  /// The training subjects in one-hot order, when the file says (else empty).
  virtual std::vector<std::string> train_subjects() const = 0;
  /// Output frames for `n` samples of 16 kHz audio, as the official predict() computes them
  /// (0 when the audio is too short).
  virtual int output_frames(size_t n) const = 0;
  /// Vertices, meters: output_frames(n) × vertice_dim, row-major = template + predicted offsets,
  /// exactly what the official predict() returns for one-hot `condition`.
  /// @param audio  mono float32 at 16 kHz, not normalised (normalised per utterance inside)
  /// @param template_xyz  vertice_dim floats, meters
  /// \throw InputError for too-short audio or a condition outside [0, num_conditions())
  virtual std::vector<float> predict(const float* audio, size_t n, const float* template_xyz, int condition) const = 0;
  /// The weights files read (the model, and CodeTalker's VQ-VAE), in the order loaded.
  virtual std::vector<std::string> files() const = 0;
  /// What was loaded (set by load_model; empty for a model made by a family loader directly).
  const LoadInfo& loaded() const noexcept { return loaded_; }

 private:
  friend std::unique_ptr<Model> load_model(const std::string& path, const LoadOptions& o);
  LoadInfo loaded_;
};

/// The tensors of a weights file. A lipbench safetensors model (its metadata kept), or a PyTorch
/// checkpoint (.pth, .pt, .pth.tar, Lightning .ckpt; io/torch_checkpoint.hpp). A wrapper prefix is
/// removed when the network sits under it (docs/RUNNER.md "Weights files"): `nn_model.` (Imitator's
/// Lightning module), `model.`, `module.` (DataParallel); tensors outside the prefix are then dropped.
/// The file is opened and mapped once; `hash` given, its SHA-256 is computed in the background
/// from that open file (TensorTable::hash).
/// \throw InputError / NotFoundError / FormatError naming the file
TensorTable read_tensor_table(const std::string& path, const std::optional<HashCacheOptions>& hash = std::nullopt);

/// A table of the tensors of an open safetensors file (kept alive by the table's owner).
TensorTable tensor_table(io::SafeTensors st);

/// Faults the pages of every tensor in at once (MADV_POPULATE_READ over the mapped ranges), before
/// a pass that reads all weights. No-op where unsupported.
void prefetch_tensors(const TensorTable& t) noexcept;

/// Reads `path`, recognises its family and dataset (runner/families.hpp; `o.arch` / `o.dataset`
/// override) and loads it. \throw InputError naming the file for an unknown architecture (the
/// nearest family and the tensors that do not fit), whisper-style FormatError for a missing or
/// mis-shaped tensor of the family, and the family loader's errors.
std::unique_ptr<Model> load_model(const std::string& path, const LoadOptions& o = {});

}  // namespace lipbench::runner
