// report.html's interactive viewer (reports/viewer.hpp, pipeline/report_viewer.hpp; issue #27): the
// packing's quantisation and layout decoded here by hand with zlib, the size formulas, the budget,
// the wav bytes, and the report's notes: no three.js, over the size limit, bad --viewer values.
// The page itself is checked in a browser: tests/browser/viewer_test.py.
#include <catch2/catch.hpp>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "reports/viewer.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

std::string inflate(const std::string& z, size_t n) {
  std::string out(n, '\0');
  uLongf got = static_cast<uLongf>(n);
  REQUIRE(uncompress(reinterpret_cast<Bytef*>(out.data()), &got, reinterpret_cast<const Bytef*>(z.data()),
                     static_cast<uLong>(z.size())) == Z_OK);
  REQUIRE(got == n);
  return out;
}

float f32_at(const std::string& s, size_t byte) {
  float v;
  std::memcpy(&v, s.data() + byte, 4);
  return v;
}

}  // namespace

TEST_CASE("viewer quantisation: the step from the largest offset, a round trip within step / 2", "[reports][viewer]") {
  // 0.65534 m / 32767 = 2e-5 m; 0.01 m / 32767 = 3.05e-7 m is below the floor of 1e-5 m
  CHECK(reports::quantisation_step(0.65534) == Approx(2e-5).epsilon(1e-12));
  CHECK(reports::quantisation_step(0.01) == 1e-5);
  CHECK(reports::quantisation_step(0.0) == 1e-5);
  const double step = 2e-5;
  // by hand: 1.23456e-3 / 2e-5 = 61.728 -> 62, error 0.272 steps; -0.65534 -> -32767; 3e-5 -> 1.5 -> 2 (half away from zero)
  CHECK(reports::quantise(1.23456e-3, step) == 62);
  CHECK(reports::quantise(-0.65534, step) == -32767);
  CHECK(reports::quantise(0.65534, step) == 32767);
  CHECK(reports::quantise(3e-5, step) == 2);
  CHECK(reports::quantise(1.0, step) == 32767);  // beyond the range: clamped
  for (double o : {0.0, 1.23456e-3, -4.4444e-2, 0.65534, -0.65534, 1.1e-5, -9.99e-6, 0.123456789}) {
    const double back = reports::quantise(o, step) * step;
    INFO(o);
    CHECK(std::abs(back - o) <= step / 2 + 1e-15);
  }
}

TEST_CASE("viewer packing: reference, 16-bit time differences in two byte planes, deflated, sizes by formula", "[reports][viewer]") {
  reports::ViewerSequence s;
  s.id = "S_sentence01";
  s.fps = 30;
  s.frames = 3;
  s.vertices = 2;
  s.reference = {0.f, 0.1f, 0.2f, 1.f, 1.1f, 1.2f};
  s.names = {"ground truth", "m"};
  // offsets (m) of track 0 / track 1, largest |offset| 0.01 -> step 1e-5 (the floor)
  const std::vector<double> off0 = {0, 0, 0, 0.001, -0.002, 0.003, 0.01, 0, -0.01, 0.0012345, 0, 0, 0, 0, 0, 0, 0, 0};
  const std::vector<double> off1 = {0.00000449, 0, 0, 0, 0, 0, -0.00000551, 0, 0, 0, 0, 0, 0.005, 0.005, 0.005, 0, 0, 0};
  for (const auto* off : {&off0, &off1}) {
    std::vector<float> tr(18);
    for (size_t i = 0; i < 18; ++i) tr[i] = static_cast<float>(static_cast<double>(s.reference[i % 6]) + (*off)[i]);
    s.tracks.push_back(tr);
  }
  s.lip_gt = {1, 2, 3};
  s.lip_methods = {{1.5, 2.5, 3.5}};
  const reports::PackedViewerSequence p = reports::pack_viewer_sequence(s);
  CHECK(p.step == 1e-5);
  // 12 V + tracks · 6 T V = 24 + 2 · 36 = 96 bytes before deflate
  CHECK(reports::viewer_raw_bytes(3, 2, 2) == 96);
  CHECK(p.raw_bytes == 96);
  const std::string raw = inflate(p.blob, 96);
  for (size_t i = 0; i < 6; ++i) CHECK(f32_at(raw, 4 * i) == s.reference[i]);
  for (size_t k = 0; k < 2; ++k) {
    const size_t lo = 24 + k * 36, hi = lo + 18;
    int prev[6] = {0, 0, 0, 0, 0, 0};
    for (size_t i = 0; i < 18; ++i) {
      const auto d = static_cast<uint16_t>(static_cast<unsigned char>(raw[lo + i]) | (static_cast<unsigned char>(raw[hi + i]) << 8));
      const int q = static_cast<int16_t>(static_cast<uint16_t>(prev[i % 6] + d));
      prev[i % 6] = q;
      // decoded as the page does: reference + q · step; within step / 2 of the input float
      const double decoded = static_cast<double>(s.reference[i % 6]) + q * p.step;
      INFO("track " << k << " value " << i);
      CHECK(std::abs(decoded - static_cast<double>(s.tracks[k][i])) <= p.step / 2 + 1e-9);
    }
  }
  // a few by hand: track 0, frame 1, vertex 0, x: 0.01 / 1e-5 = 1000; track 1, frame 0, x: 0.449 steps -> 0
  {
    const size_t i = 6;  // frame 1, vertex 0, x
    const int d = static_cast<unsigned char>(raw[24 + i]) | (static_cast<unsigned char>(raw[24 + 18 + i]) << 8);
    CHECK(d == 1000);  // frame 0 held 0
  }
  CHECK(static_cast<unsigned char>(raw[24 + 36]) == 0);
  // frame 1 of track 1, x: -0.551 steps -> -1, a difference of -1 = 0xffff mod 2^16
  CHECK(static_cast<unsigned char>(raw[24 + 36 + 6]) == 0xff);
  CHECK(static_cast<unsigned char>(raw[24 + 36 + 18 + 6]) == 0xff);
  // what the sequence adds to the page: base64 of the blob and the wav, and its description
  CHECK(reports::base64_chars(0) == 0);
  CHECK(reports::base64_chars(1) == 4);
  CHECK(reports::base64_chars(3) == 4);
  CHECK(reports::base64_chars(4) == 8);
  CHECK(p.page_bytes() == 4 * ((p.blob.size() + 2) / 3) + p.meta_json.size());
  CHECK_THAT(p.meta_json, Contains("\"step\":1e-05") && Contains("\"names\":[\"ground truth\",\"m\"]"));

  s.tracks[1].pop_back();
  CHECK_THROWS_AS(reports::pack_viewer_sequence(s), InputError);
}

TEST_CASE("viewer budget: sequences kept in order while the total with the faces stays within the limit", "[reports][viewer]") {
  // faces 30 counted with the first kept: 130 <= 200 kept, 130 + 200 > 200 dropped, 130 + 50 = 180 kept
  reports::ViewerBudget b = reports::fit_viewer_budget({100, 200, 50}, 30, 200);
  CHECK(b.kept == std::vector<size_t>{0, 2});
  CHECK(b.dropped == std::vector<size_t>{1});
  CHECK(b.bytes == 180);
  b = reports::fit_viewer_budget({100, 200}, 30, 129);
  CHECK(b.kept.empty());
  CHECK(b.dropped == std::vector<size_t>{0, 1});
  CHECK(b.bytes == 0);
  b = reports::fit_viewer_budget({100}, 30, 130);
  CHECK(b.kept == std::vector<size_t>{0});
}

TEST_CASE("viewer audio: 16-bit PCM wav bytes", "[reports][viewer]") {
  const std::string w = reports::wav_bytes({0.5f, -1.f, 1.f}, 16000);
  REQUIRE(w.size() == 44 + 6);
  CHECK(w.substr(0, 4) == "RIFF");
  CHECK(w.substr(8, 8) == "WAVEfmt ");
  CHECK(w.substr(36, 4) == "data");
  auto i16 = [&](size_t at) { return static_cast<int16_t>(static_cast<unsigned char>(w[at]) | (static_cast<unsigned char>(w[at + 1]) << 8)); };
  CHECK(i16(44) == 16384);   // round(0.5 · 32768)
  CHECK(i16(46) == -32768);
  CHECK(i16(48) == 32767);   // 32768 clipped
  uint32_t rate;
  std::memcpy(&rate, w.data() + 24, 4);
  CHECK(rate == 16000);
}

namespace {
const std::string kData = test::fixture("dataset/faceformer");
const std::string kBin = std::string(LIPBENCH_BIN);
const std::string kMesh = test::fixture("dataset/external/actor_a/template.obj");  // the fixture's data has no faces

/// A result JSON of the fixture's predictions, in `dir`.
std::string eval_result(const test::ScratchDir& dir) {
  const std::string res = dir / "r.json";
  auto e = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --json " + res + " --quiet");
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  return res;
}
}  // namespace

TEST_CASE("report --data: a method scored over every condition is drawn with its first one beside single-condition ones", "[reports][viewer][cli]") {
  // As the demo's FaceFormer and CodeTalker rows: eval --condition all over <seq>_condition_<s>.npy
  // files (the official test rule), reported with methods of one prediction per sequence.
  test::ScratchDir dir("viewer-conditions");
  const std::string single = eval_result(dir);
  const std::string multi = dir / "multi";
  std::filesystem::create_directories(multi);
  for (const auto& e : std::filesystem::directory_iterator(test::fixture("eval/pred"))) {
    if (e.path().extension() != ".npy") continue;
    for (const char* c : {"SubjectA", "SubjectB"})
      std::filesystem::copy_file(e.path(), std::filesystem::path(multi) / (e.path().stem().string() + "_condition_" + c + ".npy"));
  }
  const std::string mres = dir / "m.json";
  auto e = test::lipbench("eval --data " + kData + " --pred " + multi + " --condition all --json " + mres + " --quiet");
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  REQUIRE(test::read_json(mres)["pred"]["condition"] == "all");
  auto r = test::run("env -u DISPLAY " + kBin + " report --results " + single + " " + mres + " --data " + kData + " --mesh " + kMesh +
                     " --plots 0 --out " + (dir / "out"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);  // was: exit 2, "has predictions for several conditions"
  CHECK_THAT(r.err, Contains("note: multi was scored over 2 conditions; its plots and viewer show condition SubjectA"));
  CHECK_THAT(test::slurp(dir / "out/report.html"), Contains("id=\"lbv-meta\""));
  // --condition names one for every method: no such note (and the single-condition folder has none)
  r = test::run("env -u DISPLAY " + kBin + " report --results " + mres + " --data " + kData + " --mesh " + kMesh +
                " --plots 0 --condition SubjectB --out " + (dir / "out_b"));
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, !Contains("was scored over"));
}

TEST_CASE("report --data: the viewer by default, without three.js a note and a page, over the limit a note", "[reports][render][viewer][cli]") {
  test::ScratchDir dir("viewer-report");
  const std::string res = eval_result(dir);
  const std::string base = "env -u DISPLAY " + kBin + " report --results " + res + " --data " + kData + " --mesh " + kMesh +
                           " --plots 0 --out ";

  auto r = test::run(base + (dir / "a"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("note: viewer: ") && Contains("(worst and best by lip_max)") && Contains("three.js r"));
  const std::string page = test::slurp(dir / "a/report.html");
  CHECK_THAT(page, Contains("<h2 id=\"viewer\">Viewer</h2>") && Contains("id=\"lbv-meta\"") && Contains("id=\"lbv-blob-0\""));
  // the default: the result's worst and best sequence by lip_max, found here from the JSON
  const auto seqs = test::read_json(res)["sequences"];
  REQUIRE(seqs.size() >= 3);
  std::string worst, best, other;
  double hi = -1, lo = 1e300;
  for (const auto& q : seqs) {
    const double v = q["metrics"]["lip_max"].get<double>();
    if (v > hi) hi = v, worst = q["id"].get<std::string>();
    if (v < lo) lo = v, best = q["id"].get<std::string>();
  }
  for (const auto& q : seqs)
    if (q["id"] != worst && q["id"] != best) other = q["id"].get<std::string>();
  CHECK_THAT(r.err, Contains("note: viewer: " + worst + ", " + best + " (worst and best by lip_max)"));
  CHECK_THAT(page, Contains("\"id\":\"" + worst + "\"") && Contains("\"id\":\"" + best + "\"") && !Contains("\"id\":\"" + other + "\""));
  // --viewer: the sequences given, in that order
  r = test::run(base + (dir / "g") + " --viewer " + other + "," + best);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("note: viewer: " + other + ", " + best + ", "));
  const std::string g = test::slurp(dir / "g/report.html");
  CHECK(g.find("\"id\":\"" + other + "\"") < g.find("\"id\":\"" + best + "\""));
  CHECK_THAT(g, !Contains("\"id\":\"" + worst + "\""));

  // --no-viewer: the page as before; every other file byte-identical with and without the viewer
  r = test::run(base + (dir / "b") + " --no-viewer");
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, !Contains("viewer"));
  CHECK_THAT(test::slurp(dir / "b/report.html"), !Contains("lbv"));
  CHECK(test::slurp(dir / "a/report.md") == test::slurp(dir / "b/report.md"));
  CHECK(test::slurp(dir / "a/metrics.json") == test::slurp(dir / "b/metrics.json"));

  // no three.js: the report is written, the page says why, a note on stderr, exit 0
  r = test::run("LIPBENCH_THREE_DIR=" + (dir / "none") + " " + base + (dir / "c"));
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("note: no viewer in report.html: three.js is not installed (" + (dir / "none") + "/three.min.js is missing"));
  const std::string c = test::slurp(dir / "c/report.html");
  CHECK_THAT(c, Contains("No interactive viewer: three.js is not installed") && !Contains("lbv-meta"));
  CHECK(test::slurp(dir / "c/report.md") == test::slurp(dir / "b/report.md"));

  // no faces to draw: a note, no viewer
  r = test::run("env -u DISPLAY " + kBin + " report --results " + res + " --data " + kData + " --plots 0 --out " + (dir / "e"));
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("note: no viewer in report.html: the data has no mesh faces (pass --mesh)"));
  CHECK_THAT(test::slurp(dir / "e/report.html"), Contains("No interactive viewer: the data has no mesh faces") && !Contains("lbv-meta"));

  // over the limit: each sequence that does not fit is left out with a note, the page says so
  r = test::run(base + (dir / "d") + " --viewer-limit 0.001");
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains(" left out: its ") && Contains("over its limit of 0.00 MB (--viewer-limit MB raises it)") &&
                        Contains("note: no viewer in report.html: no requested sequence fits its limit"));
  CHECK_THAT(test::slurp(dir / "d/report.html"), Contains("No interactive viewer: no sequence fits the size limit.") &&
                                                     Contains("Left out of the viewer: ") && !Contains("lbv-meta"));
}

TEST_CASE("report --viewer: the sequences given, an unknown one, no --data or a bad limit is exit 2 with no folder", "[reports][render][viewer][cli]") {
  test::ScratchDir dir("viewer-flags");
  const std::string res = eval_result(dir);
  const std::string base = "env -u DISPLAY " + kBin + " report --results " + res + " --out " + (dir / "o");
  auto r = test::run(base + " --data " + kData + " --plots 0 --viewer nope");
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: --viewer: no sequence 'nope' in " + kData + "\n");
  r = test::run(base + " --viewer nope");
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: --viewer: the viewer needs the ground truth: give --data\n");
  r = test::run(base + " --data " + kData + " --plots 0 --viewer-limit 0");
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: --viewer-limit: must be a positive number of MB\n");
  r = test::run(base + " --data " + kData + " --plots 0 --viewer a --no-viewer");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--viewer excludes --no-viewer"));
  CHECK_FALSE(fs::exists(dir.path / "o"));
}

}  // namespace LIPBENCH_UNITY_ID
