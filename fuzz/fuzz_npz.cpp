// libFuzzer target: numpy .npz archives (io/npz.hpp): zip central directory, zip64 records,
// stored and deflated members, CRC-32, the npy inside. Every member that loads is converted.
#include <cstdint>

#include "fuzz_util.hpp"
#include "io/npz.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lipbench;
  const std::string path = fuzz::write_file("fuzz.npz", data, size);
  fuzz::expect_errors_naming(path, [&] { (void)io::list_npz(path); });
  fuzz::expect_errors_naming(path, [&] {
    for (const auto& member : io::read_npz(path)) {
      const io::NdArray& a = member.second;
      fuzz::expect_lipbench_errors([&] { (void)a.to_float(); });
      fuzz::expect_lipbench_errors([&] { (void)a.to_int64(); });
    }
  });
  return 0;
}
