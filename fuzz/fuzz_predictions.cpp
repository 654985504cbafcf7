// libFuzzer target: eval's prediction matching (io/predictions.hpp): scanning a folder of
// `<subject>_<sentence>[_condition_<name>].npy` files and choosing one file per sequence id.
// The input is text: the first line is the --condition to select ("" = none), every further line
// a directory entry to create (a line starting with "d:" makes a sub-folder, anything else a file
// holding a small valid (2, 3) float32 .npy). '/' and NUL, which no file name can hold, become '_'.
// The folder is scanned, predictions selected, and the first chosen one loaded.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "fuzz_util.hpp"
#include "io/npy.hpp"
#include "io/predictions.hpp"

namespace fs = std::filesystem;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lipbench;
  static const std::string npy = [] {
    const float v[6] = {0, 0, 0, 1, 1, 1};
    return io::npy_bytes(io::DType{'<', 'f', 4}, {2, 3}, v);
  }();
  std::vector<std::string> lines(1);
  for (size_t i = 0; i < size; ++i) {
    char ch = static_cast<char>(data[i]);
    if (ch == '\n') {
      lines.emplace_back();
      continue;
    }
    lines.back() += (ch == '/' || ch == '\0') ? '_' : ch;
  }
  const fs::path dir = fuzz::scratch_dir() / "preds";
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directory(dir);
  size_t made = 0;
  for (size_t i = 1; i < lines.size() && made < 64; ++i) {
    std::string name = lines[i];
    bool is_dir = name.rfind("d:", 0) == 0;
    if (is_dir) name = name.substr(2);
    if (name.size() > 200) name.resize(200);
    if (name.empty() || name == "." || name == "..") continue;
    const fs::path p = dir / name;
    if (fs::exists(p, ec)) continue;
    if (is_dir) {
      fs::create_directory(p, ec);
    } else {
      fuzz::write_file("preds/" + name, reinterpret_cast<const uint8_t*>(npy.data()), npy.size());
    }
    ++made;
  }
  const std::string& condition = lines[0];
  fuzz::expect_errors_naming(dir.string(), [&] {
    io::PredictionSet ps = io::scan_predictions(dir.string());
    for (const auto& [id, files] : ps.by_id)
      for (const auto& f : files) (void)(f.id == id);
    for (const std::string& c : {condition, std::string()}) {
      fuzz::expect_errors_naming(dir.string(), [&] {
        std::vector<io::PredictionFile> chosen = io::select_predictions(ps, c);
        if (!chosen.empty()) (void)io::load_prediction(ps, chosen.front(), 1);
      });
    }
  });
  return 0;
}
