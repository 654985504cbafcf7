// libFuzzer target: safetensors (io/safetensors.hpp): header length, JSON header, dtypes,
// shapes, data offsets. Every tensor that loads is converted and the file validated against a
// small expected table.
#include <cstdint>
#include <memory>

#include "fuzz_util.hpp"
#include "io/safetensors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lipbench;
  fuzz::expect_errors_naming("fuzz.safetensors", [&] {
    io::SafeTensors st = io::SafeTensors::parse(nullptr, data, size, "fuzz.safetensors");
    for (const auto& entry : st.tensors()) {
      const io::TensorView& t = entry.second;
      (void)t.numel();
      (void)t.f32();
      fuzz::expect_lipbench_errors([&] { (void)t.to_float(); });
    }
    fuzz::expect_errors_naming("fuzz.safetensors", [&] { st.validate({{"w", {2, 3}}}); });
    fuzz::expect_lipbench_errors([&] { (void)st.at("w"); });
  });
  const std::string path = fuzz::write_file("fuzz.safetensors", data, size);
  fuzz::expect_errors_naming(path, [&] {
    io::SafeTensors st = io::SafeTensors::open(path);
    st.prefetch();
    for (const auto& entry : st.tensors()) {
      const io::TensorView& t = entry.second;
      fuzz::expect_lipbench_errors([&] { (void)t.to_float(); });
    }
  });
  return 0;
}
