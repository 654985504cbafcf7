// libFuzzer target: PyTorch checkpoints (io/torch_checkpoint.hpp): the zip archive, data.pkl in the
// unpickler's PyTorch mode, storages, sizes, strides and offsets. The input is read twice: as a
// whole .pth file (every tensor that loads is converted), and as a data.pkl for parse_torch_pickle.
#include <cstdint>

#include "fuzz_util.hpp"
#include "io/pickle.hpp"
#include "io/torch_checkpoint.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lipbench;
  const std::string path = fuzz::write_file("fuzz.pth", data, size);
  fuzz::expect_errors_naming(path, [&] {
    const io::TorchCheckpoint ck = io::TorchCheckpoint::open(path);
    for (const auto& [name, t] : ck.tensors()) (void)t.to_float();
    (void)io::strip_prefix(ck.tensors(), io::common_name_prefix(ck.tensors()));
  });
  io::PickleLimits limits;
  limits.max_depth = 200;
  fuzz::expect_errors_naming("data.pkl", [&] { (void)io::parse_torch_pickle(data, size, "data.pkl", limits); });
  return 0;
}
