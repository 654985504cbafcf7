// libFuzzer target: numpy .npy (io/npy.hpp). The input is an .npy file; it is parsed in memory
// (parse_npy), read and memory-mapped from a file (read_npy, map_npy) and loaded as vertices
// (load_vertices_npy), and every array that loads is converted to float, double and int64.
#include <cstdint>
#include <memory>

#include "fuzz_util.hpp"
#include "io/npy.hpp"

namespace {
void consume(const lipbench::io::NdArray& a) {
  lipbench::fuzz::expect_lipbench_errors([&] { (void)a.to_float(); });
  lipbench::fuzz::expect_lipbench_errors([&] { (void)a.to_double(); });
  lipbench::fuzz::expect_lipbench_errors([&] { (void)a.to_int64(); });
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lipbench;
  fuzz::expect_errors_naming("fuzz.npy", [&] { consume(io::parse_npy(data, size, nullptr, "fuzz.npy")); });
  // Only the header is at hand (a large file read piece by piece).
  fuzz::expect_errors_naming("fuzz.npy", [&] { (void)io::parse_npy_header(data, size / 2, size, "fuzz.npy"); });
  const std::string path = fuzz::write_file("fuzz.npy", data, size);
  fuzz::expect_errors_naming(path, [&] { consume(io::read_npy(path)); });
  fuzz::expect_errors_naming(path, [&] { consume(io::map_npy(path)); });
  fuzz::expect_errors_naming(path, [&] { (void)io::load_vertices_npy(path); });
  fuzz::expect_errors_naming(path, [&] { (void)io::load_vertices_npy(path, 2); });
  return 0;
}
