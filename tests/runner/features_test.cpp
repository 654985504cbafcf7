// runner::FeatureOptions (the official adaptation protocol's viseme features, docs/MODEL.md
// "Feature options"): `frames` against the PyTorch reference's output_len path (fixtures by
// tools/fixtures/imitator_feature_fixtures.py), `dropout` against PyTorch's train-mode
// nn.TransformerDecoderLayer replaying the very masks lipbench drew (tools/reference_imitator.py
// features --keep, run here), and the bit-identity of the defaults with the option-less call.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "io/npy.hpp"
#include "runner/imitator.hpp"
#include "test_errors.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using runner::FeatureOptions;
using runner::ImitatorModel;

namespace {

std::vector<float> npy(const std::string& path) { return io::read_npy(path).to_float(); }

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(double(a[i]) - b[i]));
  return d;
}
double max_abs(const std::vector<float>& a) {
  double m = 0;
  for (float v : a) m = std::max(m, std::abs(double(v)));
  return m;
}

struct Case {
  ImitatorModel model;
  std::vector<float> audio, style;
  int condition, t30;
  std::string dir;
};

Case load_case(const std::string& name) {
  const std::string dir = test::fixture("imitator/" + name);
  test::require_fixture(dir + "/case.json");
  auto meta = test::read_json(dir + "/case.json");
  Case c{ImitatorModel::load(dir + "/model.safetensors"), npy(dir + "/audio.npy"), {}, meta["condition"].get<int>(),
         meta["t30"].get<int>(), dir};
  c.style = c.model.motion().style_for_condition(c.condition);
  return c;
}

FeatureOptions options(const Case& c) {
  FeatureOptions o;
  o.style_token = c.style.data();
  return o;
}

/// lipbench's features with dropout p and seed, and PyTorch's with the masks lipbench drew.
std::pair<std::vector<float>, std::vector<float>> dropout_pair(const Case& c, int frames, double p, uint64_t seed) {
  FeatureOptions o = options(c);
  o.frames = frames;
  o.dropout = p;
  o.seed = seed;
  runner::Trace tr;
  tr.record_dropout = true;
  std::vector<float> got = c.model.viseme_features(c.audio.data(), c.audio.size(), o, &tr);
  REQUIRE(!tr.dropout_keep.empty());
  test::ScratchDir tmp("features");
  {
    std::ofstream f(tmp / "keep.u8", std::ios::binary);
    f.write(reinterpret_cast<const char*>(tr.dropout_keep.data()), static_cast<std::streamsize>(tr.dropout_keep.size()));
  }
  char pbuf[32];
  std::snprintf(pbuf, sizeof pbuf, "%.17g", p);
  std::string cmd = std::string(LIPBENCH_PYTHON) + " " + LIPBENCH_SOURCE_DIR + "/tools/reference_imitator.py features --model " +
                    c.dir + "/model.safetensors --audio " + c.dir + "/audio.npy --condition " +
                    std::to_string(c.condition) + " --dropout " + pbuf + " --keep " + (tmp / "keep.u8") + " --out " +
                    (tmp / "f.npy") + (frames > 0 ? " --frames " + std::to_string(frames) : std::string());
  auto r = test::run(cmd);
  INFO(cmd << "\n" << r.err);
  REQUIRE(r.exit_code == 0);
  return {got, npy(tmp / "f.npy")};
}

}  // namespace

TEST_CASE("features: frames = T30 - 3, T30, T30 + 4 match PyTorch's output_len path", "[runner][features]") {
  for (const char* name : {"const_c2_1s", "sin_c7_t205", "style_token_c5"}) {
    CAPTURE(name);
    Case c = load_case(name);
    auto meta = test::read_json(test::fixture(std::string("imitator_features/") + name + "/case.json"));
    REQUIRE(meta["t30"].get<int>() == c.t30);
    const int D = c.model.config().feature_dim;
    for (int frames : meta["frames"].get<std::vector<int>>()) {
      CAPTURE(frames);
      FeatureOptions o = options(c);
      o.frames = frames;
      runner::Trace tr;
      std::vector<float> got = c.model.viseme_features(c.audio.data(), c.audio.size(), o, &tr);
      CHECK(got.size() == static_cast<size_t>(frames) * static_cast<size_t>(D));
      CHECK(tr.t30 == frames);
      std::vector<float> want = npy(test::fixture(std::string("imitator_features/") + name + "/viseme_f" +
                                                  std::to_string(frames) + ".npy"));
      const double d = max_abs_diff(got, want), ref = max_abs(want);
      INFO("max |Δ| " << d << " (max |ref| " << ref << ")");
      CHECK(d <= 3e-5 * std::max(1.0, ref));  // the parity tolerance of imitator_test.cpp's viseme stage
    }
  }
}

TEST_CASE("features: default options and frames = T30 are bit-identical to the option-less call", "[runner][features]") {
  for (const char* name : {"const_c2_1s", "style_token_c5"}) {
    CAPTURE(name);
    Case c = load_case(name);
    const float* style = c.model.features_depend_on_style() ? c.style.data() : nullptr;
    const std::vector<float> base = c.model.viseme_features(c.audio.data(), c.audio.size(), nullptr, style);
    FeatureOptions o = options(c);
    CHECK(c.model.viseme_features(c.audio.data(), c.audio.size(), o) == base);
    o.frames = c.model.output_frames(c.audio.size());
    REQUIRE(o.frames == c.t30);
    CHECK(c.model.viseme_features(c.audio.data(), c.audio.size(), o) == base);
    o.frames = 0;
    o.seed = 12345;  // unused without dropout
    CHECK(c.model.viseme_features(c.audio.data(), c.audio.size(), o) == base);
    // The option-less call still equals the committed PyTorch features (so "base" is today's output).
    CHECK(max_abs_diff(base, npy(c.dir + "/viseme.npy")) <= 3e-5 * std::max(1.0, max_abs(base)));
  }
}

TEST_CASE("features: dropout masks replayed in PyTorch's train-mode decoder give the same features", "[runner][features]") {
  // Zeros and style token 0, constant and sinusoidal positional terms, default and exact lengths.
  struct Run {
    const char* name;
    int frames_delta;  // frames = T30 + delta, or 0 for the default length when delta == 0
    double p;
    uint64_t seed;
  };
  for (const Run& run : {Run{"const_c2_1s", 0, 0.1, 1}, Run{"style_token_c5", 4, 0.1, 2}, Run{"sin_c7_t205", -3, 0.3, 3}}) {
    CAPTURE(run.name, run.p, run.seed);
    Case c = load_case(run.name);
    const int frames = run.frames_delta ? c.t30 + run.frames_delta : 0;
    auto [got, want] = dropout_pair(c, frames, run.p, run.seed);
    const double d = max_abs_diff(got, want), ref = max_abs(want);
    INFO("max |Δ| " << d << " (max |ref| " << ref << ")");
    CHECK(d <= 3e-5 * std::max(1.0, ref));
    // Dropout did something: the features are not the eval-mode ones.
    FeatureOptions o = options(c);
    o.frames = frames;
    CHECK(max_abs_diff(got, c.model.viseme_features(c.audio.data(), c.audio.size(), o)) > 1e-3);
  }
}

TEST_CASE("features: dropout is deterministic per seed and thread count, and seeds differ", "[runner][features]") {
  Case c = load_case("style_token_c5");
  FeatureOptions o = options(c);
  o.dropout = 0.1;
  o.seed = 7;
  runner::set_runner_threads(1);
  runner::Trace t1;
  t1.record_dropout = true;
  const std::vector<float> a = c.model.viseme_features(c.audio.data(), c.audio.size(), o, &t1);
  runner::set_runner_threads(2);
  runner::Trace t2;
  t2.record_dropout = true;
  const std::vector<float> b = c.model.viseme_features(c.audio.data(), c.audio.size(), o, &t2);
  runner::set_runner_threads(1);
  CHECK(a == b);
  CHECK(t1.dropout_keep == t2.dropout_keep);
  CHECK(c.model.viseme_features(c.audio.data(), c.audio.size(), o) == a);  // not recording changes nothing
  o.seed = 8;
  const std::vector<float> other = c.model.viseme_features(c.audio.data(), c.audio.size(), o);
  CHECK(max_abs_diff(a, other) > 1e-3);
  // The flag count follows the documented draw order: per step (n = 1..T) n·F (positional) +
  // per layer heads·n(n+1)/2 (self-attention) + 3·n·F (dropout1/2/3) + heads·n (cross) + n·ffn.
  const auto& cfg = c.model.config();
  size_t want = 0;
  for (size_t n = 1; n <= static_cast<size_t>(c.t30); ++n)
    want += n * size_t(cfg.feature_dim) +
            size_t(cfg.decoder_layers) * (size_t(cfg.decoder_heads) * n * (n + 1) / 2 + 3 * n * size_t(cfg.feature_dim) +
                                          size_t(cfg.decoder_heads) * n + n * size_t(cfg.decoder_ffn));
  CHECK(t1.dropout_keep.size() == want);
  // The share of dropped flags is p within 5 standard deviations.
  size_t dropped = 0;
  for (uint8_t k : t1.dropout_keep) dropped += k == 0;
  const double N = double(t1.dropout_keep.size()), sd = std::sqrt(N * 0.1 * 0.9);
  CHECK(std::abs(double(dropped) - 0.1 * N) <= 5 * sd);
  // dropout = 0 is the eval-mode path whatever the seed, and records nothing.
  o.dropout = 0;
  runner::Trace t0;
  t0.record_dropout = true;
  CHECK(c.model.viseme_features(c.audio.data(), c.audio.size(), o, &t0) ==
        c.model.viseme_features(c.audio.data(), c.audio.size(), nullptr, c.style.data()));
  CHECK(t0.dropout_keep.empty());
}

TEST_CASE("features: bad options are input errors naming the option", "[runner][features][errors]") {
  Case c = load_case("const_c2_1s");
  auto err = [&](FeatureOptions o) {
    return test::catch_error([&] { c.model.viseme_features(c.audio.data(), c.audio.size(), o); });
  };
  FeatureOptions o = options(c);
  o.frames = -1;
  auto e = err(o);
  CHECK(e.kind == "InputError");
  CHECK_THAT(e.what, Catch::Contains("frames") && Catch::Contains("-1") && Catch::Contains("model.safetensors"));
  for (double p : {-0.1, 1.0, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    CAPTURE(p);
    o = options(c);
    o.dropout = p;
    e = err(o);
    CHECK(e.kind == "InputError");
    CHECK_THAT(e.what, Catch::Contains("dropout") && Catch::Contains("[0, 1)"));
  }
  o = options(c);
  o.dropout = 0.999;  // the edge of the range is accepted
  CHECK(err(o).kind == "none");
}

}  // namespace LIPBENCH_UNITY_ID
