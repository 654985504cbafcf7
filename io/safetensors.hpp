#pragma once
/// \file safetensors.hpp
/// safetensors model weights: 8-byte little-endian header length, a JSON header of
/// name → {dtype, shape, data_offsets} (plus optional "__metadata__"), then raw little-endian data.
/// Read memory-mapped; validated (offsets inside the file, contiguous, non-overlapping, shape ×
/// itemsize = byte length).
///
///   SafeTensors st = SafeTensors::open("model.safetensors");
///   const TensorView& w = st.at("audio_encoder.feature_projection.projection.weight");
///   std::vector<float> f = w.to_float();            // F32/F16/BF16/F64 → float
///   st.validate({{"a.weight", {768, 512}}, ...});   // unknown / missing / mis-shaped → FormatError
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace lipbench::io {

class MappedFile;

struct TensorView {
  std::string name;
  std::string dtype;            ///< "F32", "F16", "BF16", "F64", "I64", "I32", "I16", "I8", "U8", "BOOL"
  std::vector<int64_t> shape;
  const uint8_t* data = nullptr;
  size_t nbytes = 0;
  int64_t numel() const noexcept;
  /// Zero-copy pointer when dtype is F32 (aligned to 4 in the map), else nullptr.
  const float* f32() const noexcept;
  std::vector<float> to_float() const;
};

class SafeTensors {
 public:
  /// \throw FormatError(path, ...) for a malformed file.
  static SafeTensors open(const std::string& path);
  static SafeTensors parse(std::shared_ptr<const void> owner, const uint8_t* p, size_t n, const std::string& file);
  bool contains(const std::string& name) const { return tensors_.count(name) != 0; }
  /// \throw FormatError("tensor 'x' is missing")
  const TensorView& at(const std::string& name) const;
  const std::map<std::string, TensorView>& tensors() const noexcept { return tensors_; }
  const std::map<std::string, std::string>& metadata() const noexcept { return metadata_; }
  const std::string& path() const noexcept { return path_; }
  /// whisper-style validation against the expected table: first problem found, in name order, as
  /// "tensor 'x' has wrong shape: got [..], expected [..]", "tensor 'x' is missing",
  /// "unknown tensor 'x'". \throw FormatError(path, ...)
  void validate(const std::map<std::string, std::vector<int64_t>>& expected) const;

 private:
  std::shared_ptr<const void> owner_;
  std::map<std::string, TensorView> tensors_;
  std::map<std::string, std::string> metadata_;
  std::string path_;
};

struct TensorToWrite {
  std::string name;
  std::vector<int64_t> shape;
  std::vector<float> data;  ///< written as F32
};
/// Writes F32 tensors (sorted by name, 8-byte aligned header), atomically. \throw IOError
void write_safetensors(const std::string& path, const std::vector<TensorToWrite>& tensors,
                       const std::map<std::string, std::string>& metadata = {});

}  // namespace lipbench::io
