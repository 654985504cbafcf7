// Style adaptation: hand-derived gradients vs finite differences, hand-worked losses, the fast
// stage-1 path vs the plain one, PyTorch autograd agreement (fixtures from tools/reference_adapt.py),
// Adam state per stage, seeded order, thread determinism, settings errors, and `lipbench adapt` as
// the command line shows it (exit 2 with one line, nothing written, Ctrl-C, one run per protocol).
// The adaptation job from a dataset (pipeline::adapt_model) is tested in-process in
// tests/pipeline/adapt_test.cpp.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "io/npy.hpp"
#include "io/npz.hpp"
#include "io/safetensors.hpp"
#include "runner/adapt.hpp"
#include "test_errors.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using runner::AdaptSequence;
using runner::AdaptSettings;
using runner::MotionDecoder;

namespace {

struct Case {
  MotionDecoder m;
  std::vector<float> style0;
  std::vector<AdaptSequence> refs;
  std::vector<int32_t> lip;
  AdaptSettings s;
  std::map<std::string, io::NdArray> expected;
};

Case load_case(const std::string& name) {
  const std::string dir = test::fixture("adapt/" + name);
  auto in = io::read_npz(dir + "/inputs.npz");
  Case c;
  const auto& fw = in.at("vertice_map_r.final_out_layer.weight");
  c.m.vertice_dim = static_cast<int>(fw.shape[0]);
  c.m.feature_dim = static_cast<int>(fw.shape[1]);
  c.m.num_classes = 1;
  c.m.leaky_slope = in.at("leaky_slope").to_float()[0];
  c.m.obj_vector = in.at("style").to_float();
  for (int l = 0; l < 4; ++l) {
    c.m.weight[size_t(l)] = in.at("vertice_map_r.decoder." + std::to_string(2 * l) + ".weight").to_float();
    c.m.bias[size_t(l)] = in.at("vertice_map_r.decoder." + std::to_string(2 * l) + ".bias").to_float();
  }
  c.m.final_weight = fw.to_float();
  c.m.final_bias = in.at("vertice_map_r.final_out_layer.bias").to_float();
  c.style0 = in.at("style").to_float();
  for (int i = 0; in.count("features_" + std::to_string(i)); ++i) {
    AdaptSequence r;
    const auto& f = in.at("features_" + std::to_string(i));
    r.id = "seq" + std::to_string(i);
    r.frames = static_cast<int>(f.shape[0]);
    r.features = f.to_float();
    r.offsets = in.at("offsets_" + std::to_string(i)).to_float();
    c.refs.push_back(std::move(r));
  }
  if (in.count("lip"))
    for (int64_t v : in.at("lip").to_int64()) c.lip.push_back(static_cast<int32_t>(v));
  const nlohmann::json js = test::read_json(dir + "/settings.json");
  c.s.stages = js["stages"].get<std::vector<std::string>>();
  c.s.epochs = js["epochs"].get<std::vector<int>>();
  c.s.lr = js["lr"];
  c.s.lambda_mse = js["lambda_mse"];
  c.s.lambda_vel = js["lambda_vel"];
  c.s.lambda_lip = js["lambda_lip"];
  c.s.order = js["order"];
  c.s.seed = js["seed"];
  c.expected = io::read_npz(dir + "/expected.npz");
  return c;
}

// A random decoder and sequences generated here (property tests: no golden values needed).
Case random_case(int fd, int V, std::vector<int> frames, uint32_t seed) {
  std::mt19937 g(seed);
  std::normal_distribution<float> n(0.f, 1.f);
  Case c;
  c.m.feature_dim = fd;
  c.m.vertice_dim = 3 * V;
  c.m.num_classes = 1;
  const size_t D = size_t(3 * V);
  for (int l = 0; l < 4; ++l) {
    for (int k = 0; k < fd * fd; ++k) c.m.weight[size_t(l)].push_back(n(g) * 1.2f / std::sqrt(float(fd)));
    for (int k = 0; k < fd; ++k) c.m.bias[size_t(l)].push_back(0.1f * n(g));
  }
  for (size_t k = 0; k < D * size_t(fd); ++k) c.m.final_weight.push_back(1e-3f * n(g));
  for (size_t k = 0; k < D; ++k) c.m.final_bias.push_back(2e-4f * n(g));
  for (int k = 0; k < fd; ++k) c.style0.push_back(0.5f * n(g));
  c.m.obj_vector = c.style0;
  int i = 0;
  for (int T : frames) {
    AdaptSequence r;
    r.id = "r" + std::to_string(i++);
    r.frames = T;
    for (int k = 0; k < T * fd; ++k) r.features.push_back(0.8f * n(g));
    for (size_t k = 0; k < size_t(T) * D; ++k) r.offsets.push_back(1e-3f * n(g));
    c.refs.push_back(std::move(r));
  }
  c.lip = {1, 3};
  return c;
}

std::vector<double> to_d(const std::vector<float>& v) { return {v.begin(), v.end()}; }

double max_abs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

// max |a − b| / max |b|
double rel_diff(const std::vector<double>& a, const std::vector<double>& b) {
  REQUIRE(a.size() == b.size());
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(a[i] - b[i]));
  const double s = max_abs(b);
  return s > 0 ? d / s : d;
}

AdaptSettings only(double mse, double vel, double lip) {
  AdaptSettings s;
  s.lambda_mse = mse;
  s.lambda_vel = vel;
  s.lambda_lip = lip;
  return s;
}

}  // namespace

TEST_CASE("adapt: hand-worked loss of a one-vertex decoder", "[adapt]") {
  // fd 1, identity hidden layers (w 1, b 0): H = leaky⁴(x + s); final W = (1, 2, 3)ᵀ, b = 0.
  MotionDecoder m;
  m.feature_dim = 1;
  m.num_classes = 1;
  m.vertice_dim = 3;
  m.obj_vector = {0.f};
  for (int l = 0; l < 4; ++l) {
    m.weight[size_t(l)] = {1.f};
    m.bias[size_t(l)] = {0.f};
  }
  m.final_weight = {1.f, 2.f, 3.f};
  m.final_bias = {0.f, 0.f, 0.f};
  AdaptSequence r{"s", 2, {1.f, 2.f}, {0.f, 0.f, 0.f, 0.f, 0.f, 0.f}};
  const std::vector<int32_t> lip{0};
  const double style = 0;
  // P = [[1,2,3],[2,4,6]], Y = 0: mse = 70/6, Δ = (1,2,3): vel = 14/3, lip (the only vertex) = mse.
  AdaptSettings s = only(1, 10, 5);
  const double want = 70.0 / 6 + 10 * 14.0 / 3 + 5 * 70.0 / 6;
  auto ref = runner::adapt_loss_reference(m, &style, nullptr, nullptr, r, lip, s, nullptr);
  CHECK(ref.mse == Approx(70.0 / 6).epsilon(1e-14));
  CHECK(ref.vel == Approx(14.0 / 3).epsilon(1e-14));
  CHECK(ref.lip == Approx(70.0 / 6).epsilon(1e-14));
  CHECK(ref.total == Approx(want).epsilon(1e-14));
  CHECK(runner::adapt_loss_style_fast(m, &style, r, lip, s, nullptr).total == Approx(want).epsilon(1e-12));
  CHECK(runner::adapt_loss_basis(m, &style, r, lip, s, nullptr).total == Approx(want).epsilon(1e-6));
  // dL/ds: dP/ds = (1,2,3) for both frames; d mse/ds = 2/6·Σ P·w = 2/6·(14 + 28) = 14; vel: 0
  // (the shift moves both frames alike); lip: 5·14.
  std::vector<double> g;
  runner::adapt_loss_style_fast(m, &style, r, lip, s, &g);
  CHECK(g[0] == Approx(14 + 5 * 14).epsilon(1e-12));
  // A negative input goes through the slope four times: H0 = −0.01⁴.
  AdaptSequence neg{"n", 2, {-1.f, 2.f}, {0.f, 0.f, 0.f, 0.f, 0.f, 0.f}};
  auto n = runner::adapt_loss_reference(m, &style, nullptr, nullptr, neg, {}, only(1, 0, 0), nullptr);
  const double h0 = -1e-8;
  CHECK(n.mse == Approx((14 * h0 * h0 + 14 * 4.0) / 6).epsilon(1e-7));
}

TEST_CASE("adapt: gradients match central finite differences per loss term", "[adapt]") {
  Case c = random_case(5, 4, {6}, 3);
  const AdaptSequence& r = c.refs[0];
  const struct {
    const char* name;
    AdaptSettings s;
  } terms[] = {{"mse", only(1, 0, 0)}, {"vel", only(0, 1, 0)}, {"lip", only(0, 0, 1)}, {"all", only(1, 10, 5)}};
  for (const auto& term : terms) {
    INFO("term " << term.name);
    std::vector<double> st = to_d(c.style0), W = to_d(c.m.final_weight), b = to_d(c.m.final_bias);
    runner::AdaptGradient g;
    runner::adapt_loss_reference(c.m, st.data(), W.data(), b.data(), r, c.lip, term.s, &g);
    auto L = [&] { return runner::adapt_loss_reference(c.m, st.data(), W.data(), b.data(), r, c.lip, term.s, nullptr).total; };
    auto fd_check = [&](std::vector<double>& x, const std::vector<double>& grad, double h, const char* what) {
      double worst = 0;
      for (size_t i = 0; i < x.size(); ++i) {
        const double x0 = x[i];
        x[i] = x0 + h;
        const double lp = L();
        x[i] = x0 - h;
        const double lm = L();
        x[i] = x0;
        worst = std::max(worst, std::abs((lp - lm) / (2 * h) - grad[i]));
      }
      INFO(what << ": worst |fd − analytic| = " << worst << ", max |grad| = " << max_abs(grad));
      if (max_abs(grad) == 0 || max_abs(grad) < 1e-12 * max_abs(g.weight)) {
        CHECK(worst < 1e-6 * max_abs(g.weight));  // a term the parameter does not reach (vel ∌ b)
      } else {
        CHECK(worst <= 1e-6 * max_abs(grad));
      }
    };
    fd_check(st, g.style, 1e-5, "style");
    fd_check(W, g.weight, 1e-6, "final weight");
    fd_check(b, g.bias, 1e-6, "final bias");
  }
}

TEST_CASE("adapt: the fast stage-1 path and the basis path equal the plain path", "[adapt]") {
  Case c = random_case(7, 6, {9, 2}, 5);
  for (const AdaptSettings& s : {only(1, 10, 0), only(1, 10, 5), only(0, 1, 0), only(0, 0, 2)})
    for (const AdaptSequence& r : c.refs) {
      const std::vector<double> st = to_d(c.style0);
      runner::AdaptGradient ref;
      auto lr = runner::adapt_loss_reference(c.m, st.data(), nullptr, nullptr, r, c.lip, s, &ref);
      std::vector<double> gs;
      auto lf = runner::adapt_loss_style_fast(c.m, st.data(), r, c.lip, s, &gs);
      CHECK(lf.total == Approx(lr.total).epsilon(1e-10));
      CHECK(lf.mse == Approx(lr.mse).epsilon(1e-10));
      CHECK(lf.vel == Approx(lr.vel).epsilon(1e-10));
      CHECK(lf.lip == Approx(lr.lip).epsilon(1e-10));
      CHECK(rel_diff(gs, ref.style) < 1e-9);
      runner::AdaptGradient gb;
      auto lb = runner::adapt_loss_basis(c.m, st.data(), r, c.lip, s, &gb);
      CHECK(lb.total == Approx(lr.total).epsilon(1e-5));
      CHECK(rel_diff(gb.style, ref.style) < 1e-4);
      CHECK(rel_diff(gb.weight, ref.weight) < 1e-5);
      // The velocity term does not reach b (its gradient cancels to rounding): scale by W's.
      CHECK(rel_diff(gb.bias, ref.bias) * max_abs(ref.bias) < 1e-5 * std::max(max_abs(ref.bias), max_abs(ref.weight)));
    }
}

TEST_CASE("adapt: agrees with PyTorch autograd (tools/reference_adapt.py)", "[adapt]") {
  for (const char* name : {"basic", "fast_lr", "lip_shuffle", "basis_then_style"}) {
    INFO("case " << name);
    Case c = load_case(name);
    auto res = runner::adapt(c.m, c.style0, c.refs, c.lip, c.s);
    const auto want_style = c.expected.at("style").to_double();
    const auto want_w = c.expected.at("final_weight").to_double();
    const auto want_b = c.expected.at("final_bias").to_double();
    // The adapted tensors agree within 1e-4 relative (max error / max magnitude) ...
    CHECK(rel_diff(to_d(res.style), want_style) < 1e-4);
    CHECK(rel_diff(to_d(res.final_weight), want_w) < 1e-4);
    CHECK(rel_diff(to_d(res.final_bias), want_b) < 1e-4);
    // ... and so do the changes from the start, which are large against that tolerance.
    auto change = [](const std::vector<double>& a, const std::vector<float>& a0) {
      std::vector<double> d(a.size());
      for (size_t i = 0; i < a.size(); ++i) d[i] = a[i] - double(a0[i]);
      return d;
    };
    const auto dw_want = change(want_w, c.m.final_weight);
    CHECK(max_abs(change(want_style, c.style0)) > 1e-3 * max_abs(want_style));
    CHECK(rel_diff(change(to_d(res.final_weight), c.m.final_weight), dw_want) < 1e-3);
    CHECK(rel_diff(change(to_d(res.style), c.style0), change(want_style, c.style0)) < 1e-3);
    REQUIRE(res.stages.size() == c.s.stages.size());
    for (size_t k = 0; k < res.stages.size(); ++k) {
      const auto want = c.expected.at("losses_" + c.s.stages[k]).to_double();
      REQUIRE(res.stages[k].losses.size() == want.size());
      CHECK(res.stages[k].name == c.s.stages[k]);
      CHECK(rel_diff(res.stages[k].losses, want) < 1e-5);
    }
  }
}

TEST_CASE("adapt: a fresh Adam state at the start of every stage", "[adapt]") {
  Case c = random_case(6, 5, {7}, 9);
  AdaptSettings s;
  s.epochs = {3, 1};
  auto both = runner::adapt(c.m, c.style0, c.refs, {}, s);
  // Stage by stage from the intermediate result gives the very same numbers only when the second
  // stage starts from zero moments and step 1.
  AdaptSettings s1 = s, s2 = s;
  s1.stages = {"style"};
  s1.epochs = {3};
  s2.stages = {"basis"};
  s2.epochs = {1};
  auto a = runner::adapt(c.m, c.style0, c.refs, {}, s1);
  auto b = runner::adapt(c.m, a.style, c.refs, {}, s2);
  CHECK(b.style == both.style);
  CHECK(b.final_weight == both.final_weight);
  CHECK(b.final_bias == both.final_bias);
  CHECK(b.stages[0].losses == both.stages[1].losses);
  // Adam's first bias-corrected step is lr·g/(|g| + eps): about lr·sign(g) for every weight.
  runner::AdaptGradient g;
  const std::vector<double> st = to_d(a.style);
  runner::adapt_loss_reference(c.m, st.data(), nullptr, nullptr, c.refs[0], {}, s, &g);
  int checked = 0;
  for (size_t i = 0; i < g.weight.size(); ++i) {
    if (std::abs(g.weight[i]) < 1e-6) continue;
    const double step = double(both.final_weight[i]) - double(c.m.final_weight[i]);
    CHECK(step == Approx(-1e-4 * g.weight[i] / (std::abs(g.weight[i]) + 1e-8)).epsilon(1e-4));
    ++checked;
  }
  CHECK(checked > 0);
}

TEST_CASE("adapt: shuffled order is seeded and deterministic", "[adapt]") {
  AdaptSettings s;
  s.order = "shuffle";
  s.seed = 7;
  s.epochs = {5, 5};
  auto o1 = runner::epoch_orders(s, 6), o2 = runner::epoch_orders(s, 6);
  CHECK(o1 == o2);
  REQUIRE(o1.size() == 10);
  bool varies = false;
  for (const auto& p : o1) {
    std::vector<int> q = p;
    std::sort(q.begin(), q.end());
    CHECK(q == std::vector<int>{0, 1, 2, 3, 4, 5});
    varies = varies || p != o1[0];
  }
  CHECK(varies);
  s.seed = 8;
  CHECK(runner::epoch_orders(s, 6) != o1);
  s.order = "given";
  for (const auto& p : runner::epoch_orders(s, 3)) CHECK(p == std::vector<int>{0, 1, 2});
  // The order matters and is reproduced: same seed, same result; another seed, another result.
  Case c = random_case(4, 3, {4, 5, 6}, 2);
  AdaptSettings sh;
  sh.order = "shuffle";
  sh.seed = 3;
  sh.epochs = {4, 4};
  sh.lr = 1e-3;
  auto r1 = runner::adapt(c.m, c.style0, c.refs, {}, sh);
  auto r2 = runner::adapt(c.m, c.style0, c.refs, {}, sh);
  CHECK(r1.final_weight == r2.final_weight);
  sh.seed = 4;
  CHECK(runner::adapt(c.m, c.style0, c.refs, {}, sh).final_weight != r1.final_weight);
}

TEST_CASE("adapt: bit-identical results for 1 and 2 threads", "[adapt]") {
  Case c = random_case(64, 1500, {30, 25}, 4);
  AdaptSettings s;
  s.epochs = {2, 3};
  s.lambda_lip = 1;
  s.threads = 1;
  auto a = runner::adapt(c.m, c.style0, c.refs, c.lip, s);
  s.threads = 2;
  auto b = runner::adapt(c.m, c.style0, c.refs, c.lip, s);
  CHECK(a.style == b.style);
  CHECK(a.final_weight == b.final_weight);
  CHECK(a.final_bias == b.final_bias);
  CHECK(a.stages[1].losses == b.stages[1].losses);
}

TEST_CASE("adapt: bad settings and inputs give clear errors", "[adapt]") {
  auto err = [](AdaptSettings s) { return test::catch_error([&] { s.validate(); }); };
  AdaptSettings s;
  s.epochs = {300, 300, 300};
  auto e = err(s);
  CHECK(e.kind == "InputError");
  CHECK(e.what == "epochs: 3 epoch counts for 2 stages (style,basis): give one per stage");
  s = {};
  s.lr = 0;
  CHECK(err(s).what.rfind("lr: learning rate must be > 0", 0) == 0);
  s.lr = -1e-4;
  CHECK(err(s).kind == "InputError");
  s = {};
  s.stages = {"style", "colour"};
  CHECK(err(s).what == "stages: unknown stage 'colour' (valid: style, basis)");
  s.stages = {"style", "style"};
  CHECK(err(s).what == "stages: stage 'style' given twice");
  s = {};
  s.order = "random";
  CHECK(err(s).what == "order: unknown order 'random' (valid: given, shuffle)");
  s = {};
  s.lambda_vel = -1;
  CHECK(err(s).what.rfind("lambda_vel:", 0) == 0);
  s = {};
  s.epochs = {-1, 3};
  CHECK(err(s).what.rfind("epochs: epoch count -1", 0) == 0);
  s = {};
  s.threads = 0;
  CHECK(err(s).what.rfind("threads:", 0) == 0);

  Case c = random_case(4, 3, {5}, 1);
  auto run = [&](std::vector<AdaptSequence> refs, std::vector<int32_t> lip, AdaptSettings st) {
    return test::catch_error([&] { runner::adapt(c.m, c.style0, refs, lip, st); });
  };
  auto r = c.refs;
  r[0].frames = 1;
  r[0].features.resize(4);
  r[0].offsets.resize(9);
  CHECK(run(r, {}, {}).what == "r0: needs at least 2 aligned frames for the velocity loss, has 1");
  r = c.refs;
  r[0].offsets.pop_back();
  CHECK(run(r, {}, {}).what == "r0: ground-truth offsets hold 44 values, expected 5 × 9");
  r = c.refs;
  r[0].features[3] = std::nanf("");
  CHECK(run(r, {}, {}).what == "r0: NaN/Inf in the viseme features");
  CHECK(run({}, {}, {}).what == "reference sequences: none given (adaptation needs at least one)");
  CHECK(run(c.refs, {3}, {}).what == "lips: lip vertex 3 is outside [0, 3)");
  AdaptSettings lipset;
  lipset.lambda_lip = 1;
  CHECK(run(c.refs, {}, lipset).what == "lambda_lip: > 0 needs the lip vertices (a lips region)");
}

// ---- `lipbench adapt` ----

namespace {
std::vector<float> tensor(const io::SafeTensors& st, const std::string& name) { return st.at(name).to_float(); }
}  // namespace

TEST_CASE("lipbench adapt --features-npz writes the PyTorch-agreeing model and the log", "[adapt][cli]") {
  test::ScratchDir tmp("adapt-cli");
  const std::string dir = test::fixture("adapt/basic");
  Case c = load_case("basic");
  const std::string out = tmp / "adapted.safetensors";
  auto r = test::lipbench("adapt --model " + dir + "/model.safetensors --features-npz " + dir +
                          "/features.npz --protocol lipbench --stages style,basis --epochs 20,20 --lr 1e-4 --threads 2 --out " + out);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const io::SafeTensors in = io::SafeTensors::open(dir + "/model.safetensors");
  const io::SafeTensors st = io::SafeTensors::open(out);
  CHECK(st.tensors().size() == in.tensors().size());
  CHECK(tensor(st, "audio_feature_map.weight") == tensor(in, "audio_feature_map.weight"));
  CHECK(tensor(st, "vertice_map_r.decoder.2.weight") == tensor(in, "vertice_map_r.decoder.2.weight"));
  const auto obj = tensor(st, "obj_vector.weight"), obj0 = tensor(in, "obj_vector.weight");
  const auto want_style = c.expected.at("style").to_double();
  std::vector<double> style;
  const size_t fd = size_t(c.m.feature_dim);
  for (size_t i = 0; i < fd; ++i) {
    style.push_back(obj[i * 8 + 2]);
    for (size_t k = 0; k < 8; ++k)
      if (k != 2) CHECK(obj[i * 8 + k] == obj0[i * 8 + k]);
  }
  CHECK(rel_diff(style, want_style) < 1e-4);
  CHECK(rel_diff(to_d(tensor(st, "vertice_map_r.final_out_layer.weight")), c.expected.at("final_weight").to_double()) < 1e-4);
  CHECK(rel_diff(to_d(tensor(st, "vertice_map_r.final_out_layer.bias")), c.expected.at("final_bias").to_double()) < 1e-4);
  CHECK(st.metadata().at("format") == "lipbench-imitator-v1");
  CHECK(st.metadata().at("note") == "adapt fixture");
  CHECK(st.metadata().at("adapted_from") == dir + "/model.safetensors");
  const nlohmann::json log = test::read_json(out + ".log.json");
  REQUIRE(log["stages"].size() == 2);
  CHECK(log["stages"][0]["name"] == "style");
  CHECK(log["stages"][1]["name"] == "basis");
  const auto ls = log["stages"][1]["losses"].get<std::vector<double>>();
  CHECK(rel_diff(ls, c.expected.at("losses_basis").to_double()) < 1e-5);
  CHECK(log["references"].size() == 3);
  CHECK(log["settings"]["epochs"] == nlohmann::json({20, 20}));
  CHECK(log["settings"]["lambda_vel"] == 10.0);
  CHECK(log["settings"]["order"] == "given");
  CHECK(log["lipbench"]["command"].get<std::string>().find("adapt") != std::string::npos);
}

TEST_CASE("lipbench adapt: bad arguments exit 2 with one line naming the problem", "[adapt][cli]") {
  // A few of the refusals; every one is checked in-process (tests/pipeline/adapt_test.cpp).
  test::ScratchDir tmp("adapt-bad");
  const std::string dir = test::fixture("adapt/basic");
  const std::string base = "adapt --protocol lipbench --model " + dir + "/model.safetensors --features-npz " + dir + "/features.npz --out " +
                           (tmp / "a.safetensors");
  auto r = test::lipbench(base + " --epochs 1,2,3");
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: --epochs: 3 epoch counts for 2 stages (style,basis): give one per stage\n");
  r = test::lipbench("adapt --model " + (tmp / "missing.safetensors") + " --features-npz " + dir + "/features.npz --out " +
                     (tmp / "a.safetensors"));
  CHECK(r.exit_code == 2);
  CHECK(r.err.find(tmp / "missing.safetensors") != std::string::npos);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  r = test::lipbench("adapt --model " + dir + "/model.safetensors --data " + dir + " --subject S --out " +
                     (tmp / "a.safetensors"));
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: --refs: give exactly one of --refs N and --ref-sentences a,b,..\n");
  // Nothing was written by any failed run.
  CHECK(std::filesystem::is_empty(tmp.path));
}

namespace {

// The adapted model file `out` against the replay's style / final_weight / final_bias (max
// relative difference below `tol`); the style is obj_vector's column `condition`.
void check_adapted_model(const std::string& out, const std::map<std::string, io::NdArray>& want, int64_t condition,
                         double tol) {
  const io::SafeTensors st = io::SafeTensors::open(out);
  const auto obj = tensor(st, "obj_vector.weight");
  const int64_t fd = st.at("obj_vector.weight").shape[0], nc = st.at("obj_vector.weight").shape[1];
  std::vector<double> style;
  for (int64_t i = 0; i < fd; ++i) style.push_back(obj[size_t(i * nc + condition)]);
  CHECK(rel_diff(style, want.at("style").to_double()) < tol);
  CHECK(rel_diff(to_d(tensor(st, "vertice_map_r.final_out_layer.weight")), want.at("final_weight").to_double()) < tol);
  CHECK(rel_diff(to_d(tensor(st, "vertice_map_r.final_out_layer.bias")), want.at("final_bias").to_double()) < tol);
}

}  // namespace

TEST_CASE("lipbench adapt on a dataset: --refs and --seed reach the draw, an unknown sentence exits 2", "[adapt][cli]") {
  // adapt/dataset: a tiny Imitator model and a FaceFormer-layout folder (tools/fixtures/adapt_fixtures.py);
  // the adaptation against PyTorch's is tested in-process (tests/pipeline/adapt_test.cpp).
  const std::string dir = test::fixture("adapt/dataset");
  test::require_fixture(dir + "/model.safetensors");
  test::ScratchDir tmp("adapt-data");
  const std::string out = tmp / "a.safetensors";
  // --refs N draws from the subject's sequences with the seed (preprocess/references.hpp).
  auto r = test::lipbench("adapt --model " + dir + "/model.safetensors --data " + dir +
                          "/data --subject FaceTalk_170731_00024_TA --refs 2 --seed 3 --epochs 1,1 --protocol lipbench --quiet --out " + out);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.empty());  // --quiet
  const nlohmann::json log2 = test::read_json(out + ".log.json");
  CHECK(log2["references"].size() == 2);
  CHECK(log2["selection"]["seed"] == 3);
  CHECK(io::SafeTensors::open(out).metadata().at("subject") == "FaceTalk_170731_00024_TA");
  // An unknown subject / sentence names the data folder.
  r = test::lipbench("adapt --model " + dir + "/model.safetensors --data " + dir +
                     "/data --subject FaceTalk_170731_00024_TA --ref-sentences sentence09 --out " + (tmp / "b.safetensors"));
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: " + dir + "/data: no sequence 'FaceTalk_170731_00024_TA_sentence09'\n");
}

TEST_CASE("lipbench adapt: Ctrl-C leaves no model and no log", "[adapt][cli]") {
  test::ScratchDir tmp("adapt-int");
  const std::string dir = test::fixture("adapt/basic");
  const std::string out = tmp / "a.safetensors";
  auto r = test::run("timeout --preserve-status -s INT 1 " + std::string(LIPBENCH_BIN) + " adapt --model " + dir +
                     "/model.safetensors --features-npz " + dir + "/features.npz --epochs 10000000,0 --out " + out);
  CHECK(r.exit_code == 130);
  CHECK(r.err.find("interrupted") != std::string::npos);
  CHECK(std::filesystem::is_empty(tmp.path));
}

// ---- Validation, best-validation selection, early stopping, the stage hook ----

namespace {

// The validation loss of a state, by the plain double-precision path (independent of the fast
// stage-1 path and of the basis stage's sgemm blocks): mean over the sequences.
double reference_val_loss(const MotionDecoder& m, const std::vector<float>& style, const std::vector<float>& W,
                          const std::vector<float>& b, const std::vector<AdaptSequence>& val, const AdaptSettings& s) {
  const std::vector<double> sd = to_d(style), Wd = to_d(W), bd = to_d(b);
  double sum = 0;
  for (const AdaptSequence& q : val) sum += runner::adapt_loss_reference(m, sd.data(), Wd.data(), bd.data(), q, {}, s, nullptr).total;
  return sum / double(val.size());
}

std::vector<AdaptSequence> validation_set(const Case& like, uint32_t seed) {
  Case v = random_case(like.m.feature_dim, like.m.vertice_dim / 3, {6, 8}, seed);
  for (auto& q : v.refs) q.id = "val_" + q.id;
  return v.refs;
}

}  // namespace

TEST_CASE("adapt: validation losses per epoch equal the plain loss of each epoch's state", "[adapt][select]") {
  Case c = random_case(5, 4, {6, 7}, 21);
  const std::vector<AdaptSequence> val = validation_set(c, 22);
  AdaptSettings s;
  s.lr = 3e-2;  // large steps: a validation curve that is not monotone
  s.stages = {"style", "basis"};
  s.epochs = {8, 6};
  const auto r = runner::adapt(c.m, c.style0, c.refs, {}, s, {}, val);
  REQUIRE(r.stages.size() == 2);
  // The states after k epochs, from runs that stop there (select "last"): stage 1 alone with k
  // epochs, then stage 2 with k epochs after the full stage 1.
  for (size_t st = 0; st < 2; ++st) {
    const AdaptSettings& base = s;
    REQUIRE(r.stages[st].val_losses.size() == size_t(s.epochs[st]));
    for (int k = 0; k <= s.epochs[st]; ++k) {
      AdaptSettings sk = base;
      sk.epochs[st] = k;
      if (st == 0) {
        sk.stages = {"style"};
        sk.epochs = {k};
      }
      const auto rk = runner::adapt(c.m, c.style0, c.refs, {}, sk);
      const double want = reference_val_loss(c.m, rk.style, rk.final_weight, rk.final_bias, val, s);
      const double got = k == 0 ? r.stages[st].val_start : r.stages[st].val_losses[size_t(k - 1)];
      INFO("stage " << st << " epoch " << k);
      // Stage 1 evaluates in double throughout; stage 2's prediction goes through float sgemm.
      CHECK(got == Approx(want).epsilon(st == 0 ? 1e-9 : 1e-5));
    }
  }
}

TEST_CASE("adapt: best-val keeps the state of the lowest validation loss, the next stage starts from it", "[adapt][select]") {
  Case c = random_case(5, 4, {6, 7, 5}, 31);
  const std::vector<AdaptSequence> val = validation_set(c, 32);
  AdaptSettings s;
  s.lr = 3e-2;
  s.epochs = {10, 10};
  s.select = "best-val";
  const auto r = runner::adapt(c.m, c.style0, c.refs, {}, s, {}, val);
  // Expected selection from the logged curve, worked independently: argmin over the start and the
  // epochs, the earliest on ties.
  const auto argmin = [](const runner::AdaptStage& st) {
    int best = 0;
    double v = st.val_start;
    for (size_t k = 0; k < st.val_losses.size(); ++k)
      if (st.val_losses[k] < v) {
        v = st.val_losses[k];
        best = int(k) + 1;
      }
    return best;
  };
  const int e1 = argmin(r.stages[0]), e2 = argmin(r.stages[1]);
  CHECK(r.stages[0].selected_epoch == e1);
  CHECK(r.stages[1].selected_epoch == e2);
  // The same result from "last" runs stopped at the selected epochs (given order: the epochs of a
  // stage do not depend on where the previous one stopped).
  AdaptSettings s1 = s;
  s1.select = "last";
  s1.stages = {"style"};
  s1.epochs = {e1};
  const auto a = runner::adapt(c.m, c.style0, c.refs, {}, s1);
  CHECK(r.stages[0].state.style == a.style);
  AdaptSettings s2 = s1;
  s2.stages = {"basis"};
  s2.epochs = {e2};
  const auto b = runner::adapt(c.m, a.style, c.refs, {}, s2);
  CHECK(r.style == b.style);
  CHECK(r.final_weight == b.final_weight);
  CHECK(r.final_bias == b.final_bias);
  // The run is meaningful: some epoch beat the start in at least one stage, and the selected
  // state is not simply the last one in at least one stage of this curve.
  CHECK((e1 > 0 || e2 > 0));
  CHECK((e1 != 10 || e2 != 10));
}

TEST_CASE("adapt: early stopping after patience validations without a new best, every val_every epochs", "[adapt][select]") {
  Case c = random_case(5, 4, {6, 7}, 41);
  const std::vector<AdaptSequence> val = validation_set(c, 42);
  AdaptSettings s;
  s.lr = 3e-2;
  s.stages = {"style"};
  s.epochs = {40};
  s.val_every = 2;
  const auto full = runner::adapt(c.m, c.style0, c.refs, {}, s, {}, val);
  const auto& v = full.stages[0].val_losses;
  for (size_t k = 0; k < v.size(); ++k) CHECK(std::isnan(v[k]) == ((k + 1) % 2 != 0));
  for (int patience : {1, 2, 3}) {
    // Lightning's EarlyStopping, worked on the logged curve: count validations since the best.
    double best = full.stages[0].val_start;
    int wait = 0, stop_at = 40;
    for (int e = 2; e <= 40; e += 2) {
      const double x = v[size_t(e - 1)];
      if (x < best) {
        best = x;
        wait = 0;
      } else if (++wait >= patience) {
        stop_at = e;
        break;
      }
    }
    AdaptSettings sp = s;
    sp.patience = patience;
    sp.select = "best-val";
    const auto r = runner::adapt(c.m, c.style0, c.refs, {}, sp, {}, val);
    INFO("patience " << patience);
    CHECK(r.stages[0].epochs_run == stop_at);
    CHECK(r.stages[0].losses.size() == size_t(stop_at));
  }
}

TEST_CASE("adapt: the stage hook sees the previous stage's state and its features are used", "[adapt][select]") {
  Case c = random_case(5, 4, {6, 7}, 51);
  AdaptSettings s;
  s.lr = 1e-2;
  s.epochs = {3, 3};
  int calls = 0;
  std::vector<float> seen_style;
  const Case other = random_case(5, 4, {6, 7}, 52);  // replacement features, same frame counts
  const auto r = runner::adapt(c.m, c.style0, c.refs, {}, s, {}, {},
                               [&](size_t stage, const runner::AdaptState& st, std::vector<AdaptSequence>& refs,
                                   std::vector<AdaptSequence>&) {
                                 ++calls;
                                 CHECK(stage == 1);
                                 seen_style = st.style;
                                 for (size_t k = 0; k < refs.size(); ++k) refs[k].features = other.refs[k].features;
                               });
  CHECK(calls == 1);
  AdaptSettings s1 = s, s2 = s;
  s1.stages = {"style"};
  s1.epochs = {3};
  s2.stages = {"basis"};
  s2.epochs = {3};
  const auto a = runner::adapt(c.m, c.style0, c.refs, {}, s1);
  CHECK(seen_style == a.style);
  std::vector<AdaptSequence> swapped = c.refs;
  for (size_t k = 0; k < swapped.size(); ++k) swapped[k].features = other.refs[k].features;
  const auto b = runner::adapt(c.m, a.style, swapped, {}, s2);
  CHECK(r.final_weight == b.final_weight);
  CHECK(r.style == b.style);
  // A hook that changes a frame count is refused.
  CHECK_THROWS_AS(runner::adapt(c.m, c.style0, c.refs, {}, s, {}, {},
                                [&](size_t, const runner::AdaptState&, std::vector<AdaptSequence>& refs,
                                    std::vector<AdaptSequence>&) { refs[0].frames = 5; }),
                  InputError);
}

TEST_CASE("adapt: selection settings are checked", "[adapt][select]") {
  Case c = random_case(4, 3, {5}, 61);
  AdaptSettings s;
  s.select = "best-val";
  CHECK_THAT(test::catch_error([&] { runner::adapt(c.m, c.style0, c.refs, {}, s); }).what,
             Catch::Contains("val_sentences") && Catch::Contains("select last"));
  s.select = "best";
  CHECK_THAT(test::catch_error([&] { s.validate(); }).what, Catch::Contains("select") && Catch::Contains("best-val, last"));
  s.select = "last";
  s.val_every = 0;
  CHECK_THAT(test::catch_error([&] { s.validate(); }).what, Catch::Contains("val_every"));
  s.val_every = 1;
  s.patience = -1;
  CHECK_THAT(test::catch_error([&] { s.validate(); }).what, Catch::Contains("patience"));
}

TEST_CASE("lipbench adapt --cache-dropout: the flag reaches the job, refused outside --protocol official", "[adapt][cli][official]") {
  // Seeded masks, the log's record and the refusals are tested in-process (tests/pipeline/adapt_test.cpp).
  const std::string dir = test::fixture("adapt/dataset_official");
  test::require_fixture(dir + "/model.safetensors");
  test::ScratchDir tmp("adapt-dropout");
  auto r = test::lipbench("adapt --model " + dir + "/model.safetensors --data " + dir +
                          "/data --subject FaceTalk_170731_00024_TA --ref-sentences sentence01,sentence03 --epochs 1,1 "
                          "--protocol lipbench --cache-dropout 0.1 --quiet --out " + (tmp / "x.safetensors"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Catch::Contains("--cache-dropout") && Catch::Contains("--protocol official"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(std::filesystem::exists(tmp / "x.safetensors"));
}

// ---- The official callbacks (Lightning 1.0.8) and the first-visit feature cache ----

TEST_CASE("adapt: which validation a stage keeps and when it stops, lipbench vs official, on scripted losses", "[adapt][select][official]") {
  using runner::SelectionTracker;
  // The case: start 1.0, then epochs 1 and 2 at 2.0 and 1.5. lipbench's start is the first
  // candidate and neither epoch beats it; the official best starts at +inf: epoch 1 is kept (the
  // first validation), then epoch 2 (1.5 < 2.0).
  SelectionTracker lb(false, 0, 1.0), of(true, 0, 1.0);
  CHECK_FALSE(lb.observe(1, 2.0).kept);
  CHECK_FALSE(lb.observe(2, 1.5).kept);
  CHECK(lb.kept_epoch() == 0);
  CHECK(lb.best() == 1.0);
  CHECK(of.kept_epoch() == -1);  // nothing validated yet: no checkpoint
  CHECK(of.observe(1, 2.0).kept);
  CHECK(of.observe(2, 1.5).kept);
  CHECK(of.kept_epoch() == 2);
  CHECK(of.best() == 1.5);

  // Patience 2, start 0.5, losses 1.0, 1.2, 1.1, 0.9: lipbench counts from the start (1.0 and 1.2
  // do not beat 0.5: stop after epoch 2); official counts from the first validation (1.0 is the
  // best, 1.2 and 1.1 do not improve: stop after epoch 3, keeping epoch 1).
  SelectionTracker lp(false, 2, 0.5), op(true, 2, 0.5);
  CHECK_FALSE(lp.observe(1, 1.0).stop);
  CHECK(lp.observe(2, 1.2).stop);
  CHECK(lp.kept_epoch() == 0);
  auto v = op.observe(1, 1.0);
  CHECK((v.kept && !v.stop));
  v = op.observe(2, 1.2);
  CHECK((!v.kept && !v.stop && op.wait() == 1));
  v = op.observe(3, 1.1);
  CHECK((!v.kept && v.stop && op.wait() == 2));
  CHECK(op.kept_epoch() == 1);
  // An improvement resets the count: 1.0, 1.2 (wait 1), 0.9 (kept, wait 0), 0.95, 0.95 (stop).
  SelectionTracker oq(true, 2, 0.0);
  oq.observe(1, 1.0);
  CHECK(oq.observe(2, 1.2).stop == false);
  v = oq.observe(3, 0.9);
  CHECK((v.kept && oq.wait() == 0));
  CHECK_FALSE(oq.observe(4, 0.95).stop);
  CHECK(oq.observe(5, 0.95).stop);
  CHECK(oq.kept_epoch() == 3);

  // Strictly lower only (torch.lt): an equal loss is neither kept nor an improvement.
  SelectionTracker eq(true, 0, 9.0);
  eq.observe(1, 1.0);
  v = eq.observe(2, 1.0);
  CHECK((!v.kept && eq.wait() == 1 && eq.kept_epoch() == 1));
  // A NaN first validation: ModelCheckpoint still saves it (scored +inf), EarlyStopping counts it
  // as no improvement; the next finite loss replaces it and resets the count.
  SelectionTracker nn(true, 3, 0.0);
  v = nn.observe(2, std::nan(""));
  CHECK((v.kept && nn.kept_epoch() == 2 && nn.wait() == 1));
  v = nn.observe(4, 3.0);
  CHECK((v.kept && nn.kept_epoch() == 4 && nn.wait() == 0));
  // min_delta 0.1 (EarlyStopping: current < best − 0.1): 0.95 after 1.0 is kept by the
  // checkpoint (strictly lower) but is no improvement for early stopping; 0.85 is both.
  SelectionTracker md(true, 5, 0.0, 0.1);
  md.observe(1, 1.0);
  v = md.observe(2, 0.95);
  CHECK((v.kept && md.wait() == 1));
  v = md.observe(3, 0.85);
  CHECK((v.kept && md.wait() == 0 && md.kept_epoch() == 3));
}

namespace {
// features(style) = float32(X + 1·(style @ M)) in double, as tools/fixtures/adapt_fixtures.py's
// first_visit_features.
std::vector<float> shifted_features(const io::NdArray& X, const std::vector<float>& M, const std::vector<float>& style) {
  const std::vector<double> x = X.to_double();
  const size_t fd = style.size(), T = x.size() / fd;
  std::vector<double> shift(fd, 0.0);
  for (size_t i = 0; i < fd; ++i)
    for (size_t j = 0; j < fd; ++j) shift[j] += double(style[i]) * double(M[i * fd + j]);
  std::vector<float> out(x.size());
  for (size_t t = 0; t < T; ++t)
    for (size_t j = 0; j < fd; ++j) out[t * fd + j] = static_cast<float>(x[t * fd + j] + shift[j]);
  return out;
}
}  // namespace

TEST_CASE("adapt: official callbacks and first-visit features equal the PyTorch reference", "[adapt][select][official]") {
  // adapt/official_first_visit (tools/fixtures/adapt_fixtures.py): the reference's callbacks
  // "official" (Lightning 1.0.8's ModelCheckpoint / EarlyStopping written in Python) and its
  // first-visit cache with a style-dependent feature function, 3 references, 3 validation
  // sequences (the sanity check caches the first 2), shuffled, validation every 2nd epoch, patience 2.
  const std::string dir = test::fixture("adapt/official_first_visit");
  test::require_fixture(dir + "/expected.json");
  Case c = load_case("official_first_visit");
  auto in = io::read_npz(dir + "/inputs.npz");
  const nlohmann::json js = test::read_json(dir + "/settings.json");
  c.s.select = js["select"];
  c.s.val_every = js["val_every"];
  c.s.patience = js["patience"];
  c.s.official_callbacks = true;
  const std::vector<float> M = in.at("M").to_float();
  std::vector<AdaptSequence> val;
  for (int i = 0; in.count("val_features_" + std::to_string(i)); ++i) {
    AdaptSequence q;
    const auto& f = in.at("val_features_" + std::to_string(i));
    q.id = "val" + std::to_string(i);
    q.frames = static_cast<int>(f.shape[0]);
    q.features = f.to_float();
    q.offsets = in.at("val_offsets_" + std::to_string(i)).to_float();
    val.push_back(std::move(q));
  }
  REQUIRE(val.size() == 3);
  struct Call {
    size_t stage;
    bool validation;
    size_t index;
    std::vector<float> style;
  };
  std::vector<Call> calls;
  const runner::FirstVisitFeatures provider = [&](size_t stage, bool validation, size_t index, const std::vector<float>& style) {
    calls.push_back({stage, validation, index, style});
    return shifted_features(in.at((validation ? "val_features_" : "features_") + std::to_string(index)), M, style);
  };
  const auto r = runner::adapt(c.m, c.style0, c.refs, {}, c.s, {}, val, {}, provider);
  const nlohmann::json want = test::read_json(dir + "/expected.json");
  REQUIRE(r.stages.size() == 2);
  for (size_t k = 0; k < 2; ++k) {
    INFO("stage " << k);
    const auto& ws = want["stages"][k];
    CHECK(r.stages[k].selected_epoch == ws["selected_epoch"].get<int>());
    CHECK(r.stages[k].epochs_run == ws["epochs_run"].get<int>());
    // Measured: losses ≤ 1.4e-7 of the largest, validation losses ≤ 1.2e-6 each, the tensors ≤ 3.3e-6
    // (float32 against float64).
    CHECK(rel_diff(r.stages[k].losses, ws["losses"].get<std::vector<double>>()) < 1e-6);
    REQUIRE(r.stages[k].val_losses.size() == ws["val_losses"].size());
    for (size_t e = 0; e < ws["val_losses"].size(); ++e) {
      CHECK(std::isnan(r.stages[k].val_losses[e]) == ws["val_losses"][e].is_null());
      if (!ws["val_losses"][e].is_null())
        CHECK(r.stages[k].val_losses[e] == Approx(ws["val_losses"][e].get<double>()).epsilon(1e-5));
    }
    CHECK(r.stages[k].val_start == Approx(ws["val_start"].get<double>()).epsilon(1e-6));
  }
  CHECK(rel_diff(to_d(r.style), c.expected.at("style").to_double()) < 1e-5);
  CHECK(rel_diff(to_d(r.final_weight), c.expected.at("final_weight").to_double()) < 1e-5);
  CHECK(rel_diff(to_d(r.final_bias), c.expected.at("final_bias").to_double()) < 1e-5);
  // The predictions of the two adapted models on the validation sequences (features at each
  // one's final style), in meters.
  {
    MotionDecoder mine = c.m, ref = c.m;
    mine.final_weight = r.final_weight;
    mine.final_bias = r.final_bias;
    auto to_f = [](const std::vector<double>& v) { return std::vector<float>(v.begin(), v.end()); };
    ref.final_weight = to_f(c.expected.at("final_weight").to_double());
    ref.final_bias = to_f(c.expected.at("final_bias").to_double());
    const std::vector<float> ref_style = to_f(c.expected.at("style").to_double());
    double worst = 0, scale = 0;
    for (size_t k = 0; k < val.size(); ++k) {
      const auto& X = in.at("val_features_" + std::to_string(k));
      const int T = val[k].frames;
      std::vector<float> a(size_t(T) * size_t(c.m.vertice_dim)), b(a.size());
      mine.forward(shifted_features(X, M, r.style).data(), T, r.style.data(), a.data());
      ref.forward(shifted_features(X, M, ref_style).data(), T, ref_style.data(), b.data());
      for (size_t i = 0; i < a.size(); ++i) {
        worst = std::max(worst, std::abs(double(a[i]) - double(b[i])));
        scale = std::max(scale, std::abs(double(b[i])));
      }
    }
    INFO("max |Δ prediction| = " << worst << " m of " << scale << " m");
    CHECK(scale > 1e-4);
    CHECK(worst < 1e-7);  // measured 6.3e-8 m of 4.6e-2 m
  }

  // Who was asked for features, when: per stage, validation 0 and 1 before training (the sanity
  // check), validation 2 once for the start's log-only loss and once, cached, at the first
  // validation; each reference once, before its first step, with the style of that moment.
  for (size_t st = 0; st < 2; ++st) {
    std::vector<const Call*> vc, rc;
    for (const Call& x : calls)
      if (x.stage == st) (x.validation ? vc : rc).push_back(&x);
    REQUIRE(vc.size() == 4);
    CHECK((vc[0]->index == 0 && vc[1]->index == 1 && vc[2]->index == 2 && vc[3]->index == 2));
    CHECK(vc[0]->style == vc[2]->style);  // both at the stage's start
    CHECK(vc[3]->style != vc[2]->style);  // after 2 epochs
    REQUIRE(rc.size() == 3);
    std::vector<size_t> idx{rc[0]->index, rc[1]->index, rc[2]->index};
    std::sort(idx.begin(), idx.end());
    CHECK(idx == std::vector<size_t>{0, 1, 2});
    CHECK(rc[0]->style == vc[0]->style);  // the first reference at the start's style
    CHECK(rc[1]->style != rc[0]->style);  // the next after one step
  }
  CHECK(calls.front().style == c.style0);

  // The same run with lipbench's rule (the start a candidate) stops or keeps elsewhere: the
  // fixture discriminates the two rules.
  AdaptSettings lb = c.s;
  lb.official_callbacks = false;
  const auto rl = runner::adapt(c.m, c.style0, c.refs, {}, lb, {}, val, {}, provider);
  CHECK((rl.stages[0].selected_epoch != r.stages[0].selected_epoch || rl.stages[0].epochs_run != r.stages[0].epochs_run));
}

TEST_CASE("adapt: official callbacks without a validated epoch keep the stage's last state", "[adapt][select][official]") {
  Case c = random_case(5, 4, {6, 7}, 71);
  const std::vector<AdaptSequence> val = validation_set(c, 72);
  AdaptSettings s;
  s.lr = 1e-2;
  s.epochs = {3, 1};
  s.val_every = 4;  // no epoch of either stage is validated
  s.select = "best-val";
  s.official_callbacks = true;
  const auto r = runner::adapt(c.m, c.style0, c.refs, {}, s, {}, val);
  AdaptSettings last = s;
  last.select = "last";
  last.official_callbacks = false;
  const auto l = runner::adapt(c.m, c.style0, c.refs, {}, last, {}, val);
  CHECK(r.stages[0].selected_epoch == 3);
  CHECK(r.stages[1].selected_epoch == 1);
  CHECK(r.final_weight == l.final_weight);
  CHECK(r.style == l.style);
  // lipbench's rule keeps the start there.
  last.select = "best-val";
  CHECK(runner::adapt(c.m, c.style0, c.refs, {}, last, {}, val).stages[0].selected_epoch == 0);
}

TEST_CASE("lipbench adapt --protocol official --epochs 2,2 keeps epoch 2 of each stage, as the official code", "[adapt][cli][official]") {
  // The configs' own 2 + 2 epochs with validation every 2nd epoch: one validation per stage, at
  // epoch 2, which the official callbacks (best from +inf) always keep; expected_2x2 = the
  // PyTorch replay with callbacks "official" and the first-visit cache.
  const std::string dir = test::fixture("adapt/dataset_official");
  test::require_fixture(dir + "/expected_2x2.json");
  const nlohmann::json want = test::read_json(dir + "/expected_2x2.json");
  test::ScratchDir tmp("adapt-official-2x2");
  const std::string out = tmp / "a.safetensors";
  auto r = test::lipbench("adapt --protocol official --model " + dir + "/model.safetensors --data " + dir +
                          "/data --subject FaceTalk_170731_00024_TA --ref-sentences sentence01,sentence03,sentence04"
                          " --val-sentences sentence02 --epochs 2,2 --lr 1e-3 --seed 5 --condition 2 --quiet --out " + out);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const nlohmann::json log = test::read_json(out + ".log.json");
  for (size_t k = 0; k < 2; ++k) {
    CHECK(log["stages"][k]["selected_epoch"] == 2);
    CHECK(want["stages"][k]["selected_epoch"] == 2);
    CHECK(log["stages"][k]["val_losses"][1].get<double>() ==
          Approx(want["stages"][k]["val_losses"][1].get<double>()).epsilon(1e-3));
  }
  CHECK(log["settings"]["callbacks"] == "official");
  CHECK(log["settings"]["feature_cache"] == "first visit");
  check_adapted_model(out, io::read_npz(dir + "/expected_2x2.npz"), 2, 1e-3);
}

}  // namespace LIPBENCH_UNITY_ID
