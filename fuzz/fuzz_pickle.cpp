// libFuzzer target: the restricted unpickler (io/pickle.hpp), protocols 0–5 and Python-2
// pickles. The input is a pickle; the value that loads is walked completely (every accessor of
// its kind, arrays converted) and written back (pickle_bytes) and parsed again.
#include <cstdint>

#include "fuzz_util.hpp"
#include "io/pickle.hpp"

namespace {
void walk(const lipbench::io::PyValue& v, int depth) {
  using lipbench::fuzz::expect_lipbench_errors;
  (void)v.kind_name();
  if (depth > 200) return;
  if (v.is_bool()) (void)v.as_bool();
  if (v.is_int()) (void)v.as_int();
  if (v.is_float()) (void)v.as_float();
  if (v.is_str()) (void)v.as_str();
  if (v.is_bytes()) (void)v.as_bytes();
  if (v.is_list())
    for (const auto& x : v.as_list()) walk(x, depth + 1);
  if (v.is_tuple())
    for (const auto& x : v.as_tuple()) walk(x, depth + 1);
  if (v.is_dict()) {
    for (const auto& [k, x] : v.as_dict()) {
      walk(k, depth + 1);
      walk(x, depth + 1);
    }
    (void)v.get("lips");
  }
  if (v.is_array()) {
    const auto& a = v.as_array();
    expect_lipbench_errors([&] { (void)a.to_float(); });
    expect_lipbench_errors([&] { (void)a.to_int64(); });
  }
  // Wrong-kind accessors must be a FormatError, never anything else.
  expect_lipbench_errors([&] { (void)v.as_dict(); });
  expect_lipbench_errors([&] { (void)v.as_int(); });
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lipbench;
  io::PickleLimits limits;
  limits.max_depth = 200;  // keeps the recursive walk and the writer shallow
  fuzz::expect_errors_naming("fuzz.pkl", [&] {
    io::PyValue v = io::parse_pickle(data, size, "fuzz.pkl", limits);
    walk(v, 0);
    // Round trip: whatever loads and can be written must load again.
    std::string out;
    bool written = false;
    fuzz::expect_lipbench_errors([&] {
      out = io::pickle_bytes(v);
      written = true;
    });
    if (written)
      fuzz::expect_errors_naming("roundtrip.pkl", [&] {
        (void)io::parse_pickle(reinterpret_cast<const uint8_t*>(out.data()), out.size(), "roundtrip.pkl");
      });
  });
  return 0;
}
