#pragma once
/// \file safetensors.hpp
/// safetensors model weights: 8-byte little-endian header length N, N bytes of JSON header of
/// name → {dtype, shape, data_offsets: [begin, end]} (plus optional "__metadata__": string → string),
/// then raw little-endian row-major data; offsets are relative to the byte after the header.
/// Read memory-mapped; validated as the reference implementation does: N ≤ 100 MB and ≤ file size − 8,
/// header valid JSON, offsets inside the data region, begin ≤ end, end − begin = numel × itemsize,
/// tensors non-overlapping and covering the data region without holes.
///
///   SafeTensors st = SafeTensors::open("model.safetensors");
///   const TensorView& w = st.at("audio_encoder.feature_projection.projection.weight");
///   std::vector<float> f = w.to_float();            // any dtype → float
///   st.validate({{"a.weight", {768, 512}}, ...});   // unknown / missing / mis-shaped → FormatError
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace lipbench::io {

class MappedFile;

/// Limits of a header (a lying header fails before anything is allocated for it).
inline constexpr uint64_t kSafetensorsMaxHeader = 100'000'000;  ///< bytes, as the reference reader

struct TensorView {
  std::string name;
  std::string dtype;            ///< "F32", "F16", "BF16", "F64", "I64", "I32", "I16", "I8", "U8", "BOOL"
  std::vector<int64_t> shape;   ///< row-major; empty for a scalar
  const uint8_t* data = nullptr;
  size_t nbytes = 0;
  int64_t numel() const noexcept;
  /// Bytes per element of `dtype` (F32 → 4, BOOL → 1), 0 for an unknown dtype.
  static size_t itemsize(const std::string& dtype) noexcept;
  /// Zero-copy pointer when dtype is F32 and the data is 4-byte aligned in the map, else nullptr.
  const float* f32() const noexcept;
  /// Converts every element to float (F16/BF16 exactly, F64 and integers rounded to nearest).
  std::vector<float> to_float() const;
};

class SafeTensors {
 public:
  /// \throw InputError when the file cannot be opened, FormatError(path, ...) for a malformed file.
  static SafeTensors open(const std::string& path);
  /// Parses `n` bytes at `p` (kept alive by `owner`); `file` names the source in errors.
  static SafeTensors parse(std::shared_ptr<const void> owner, const uint8_t* p, size_t n, const std::string& file);
  bool contains(const std::string& name) const { return tensors_.count(name) != 0; }
  /// \throw FormatError("tensor 'x' is missing")
  const TensorView& at(const std::string& name) const;
  const std::map<std::string, TensorView>& tensors() const noexcept { return tensors_; }
  const std::map<std::string, std::string>& metadata() const noexcept { return metadata_; }
  const std::string& path() const noexcept { return path_; }
  /// Faults the whole mapped file in at once (MADV_POPULATE_READ) — much cheaper than page by page
  /// when every tensor is about to be read. No-op for parsed buffers.
  void prefetch() const noexcept;
  /// whisper-style validation against the expected table (name → shape): first problem found, in
  /// name order, as "tensor 'x' has wrong shape: got [2, 3], expected [3, 2]",
  /// "tensor 'x' is missing", "unknown tensor 'x'". \throw FormatError(path, ...)
  /// Tensors for which `ignored(name)` is true are skipped (neither unknown nor checked).
  void validate(const std::map<std::string, std::vector<int64_t>>& expected,
                const std::function<bool(const std::string&)>& ignored = {}) const;

 private:
  std::shared_ptr<const void> owner_;
  std::shared_ptr<const MappedFile> file_;
  std::map<std::string, TensorView> tensors_;
  std::map<std::string, std::string> metadata_;
  std::string path_;
};

/// SafeTensors::validate over any table of tensors (a PyTorch checkpoint's too): the first problem in
/// name order, as "unknown tensor 'x'", "tensor 'x' is missing" or "tensor 'x' has wrong shape: got
/// [2, 3], expected [3, 2]". \throw FormatError(file, ...)
void validate_tensors(const std::map<std::string, TensorView>& tensors,
                      const std::map<std::string, std::vector<int64_t>>& expected,
                      const std::function<bool(const std::string&)>& ignored, const std::string& file);

struct TensorToWrite {
  std::string name;
  std::vector<int64_t> shape;
  std::vector<float> data;  ///< written as F32, row-major
};
/// Writes F32 tensors (data sorted by name, header padded with spaces to 8-byte alignment,
/// "__metadata__" first when given), atomically.
/// \throw InputError (empty / duplicate / reserved name, data size ≠ shape), IOError (cannot write)
void write_safetensors(const std::string& path, const std::vector<TensorToWrite>& tensors,
                       const std::map<std::string, std::string>& metadata = {});

}  // namespace lipbench::io
