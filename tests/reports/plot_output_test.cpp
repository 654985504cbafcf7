// `plot` outputs (issue #25, item 4): the format of each --out follows its extension and several
// formats combine; an unknown extension is refused; a write failure is lipbench's one line with
// the system's reason and no VTK log; VTK's warnings never reach stderr; a single .npy prediction
// (what `lipbench run --audio` writes) is drawn alone, against --gt, or against --data. Files are
// recognised by their format's magic bytes; curves are checked against numpy.
#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "reports/headless.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;
using test::slurp;

namespace {
const std::string kData = test::fixture("dataset/faceformer");
const std::string kSeq = "FaceTalk_170728_03272_TA_sentence23";
const std::string kPredFile = test::fixture("eval/pred/" + kSeq + ".npy");
const std::string kGtFile = kData + "/vertices_npy/" + kSeq + ".npy";
const std::string kPlot = "env -u DISPLAY " + std::string(LIPBENCH_BIN) + " plot lip-distance --data " + kData +
                          " --pred " + test::fixture("eval/pred") + " --sequence " + kSeq;

using test::is_png;
bool is_pdf(const std::string& path) { return slurp(path).rfind("%PDF-", 0) == 0; }
bool is_svg(const std::string& path) {
  const std::string s = slurp(path);
  return s.find("<svg") != std::string::npos && s.find("</svg>") != std::string::npos;
}

using test::count_lines;

/// No trace of VTK's or libpng's own logging in `err`.
void check_no_vtk_log(const std::string& err) {
  for (const char* t : {"vtk", "VTK", "ERR|", "WARN|", "Ran out of disk space", "libpng", "\x1b["}) {
    INFO(t);
    CHECK_THAT(err, !Contains(t));
  }
}

/// Files in `dir` (temporary files of a failed write would show here).
size_t file_count(const fs::path& dir) {
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.is_regular_file() ? 1 : 0;
  return n;
}

using test::EnvGuard;
}  // namespace

TEST_CASE("plot lip-distance writes each --out in the format of its extension, several at once", "[reports][render][plot-out]") {
  test::ScratchDir dir("plot-formats");
  // --out x.pdf alone is a PDF (it used to be a PNG under that name)
  auto r = test::run(kPlot + " --out " + (dir / "only.pdf"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(is_pdf(dir / "only.pdf"));
  CHECK(file_count(dir.path) == 1);
  CHECK_THAT(r.out, Contains("wrote " + (dir / "only.pdf") + " ("));

  // --out repeated, any case of the extension, and --svg / --pdf together
  r = test::run(kPlot + " --out " + (dir / "a.png") + " --out " + (dir / "a.SVG") + " --pdf " + (dir / "a.pdf") + " --svg " +
                (dir / "b.svg"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.empty());
  CHECK(is_png(dir / "a.png"));
  CHECK(is_svg(dir / "a.SVG"));
  CHECK(is_pdf(dir / "a.pdf"));
  CHECK(is_svg(dir / "b.svg"));
  CHECK_THAT(slurp(dir / "a.SVG"), Contains("lip distance (mm)"));
  CHECK_THAT(r.out, Contains("wrote " + (dir / "a.png") + ", " + (dir / "a.SVG") + ", " + (dir / "b.svg") + " and " +
                             (dir / "a.pdf") + " (20 frames at 30 fps, 1 methods)"));
  CHECK(file_count(dir.path) == 5);
}

TEST_CASE("plot: an unknown or mismatched output extension exits 2 with one line and writes nothing", "[reports][render][plot-out]") {
  test::ScratchDir dir("plot-ext");
  struct Case {
    std::string args, expect;
  } cases[] = {
      {" --out " + (dir / "x.eps"), "x.eps: unknown image format '.eps': a chart is written as .png, .svg or .pdf"},
      {" --out " + (dir / "x"), "no file extension"},
      {" --out " + (dir / "x.png") + " --out " + (dir / "y.jpg"), "unknown image format '.jpg'"},
      {" --out " + (dir / "x.png") + " --svg " + (dir / "x.pdf"), "--svg: '" + (dir / "x.pdf") + "' does not end in .svg"},
      {" --out " + (dir / "x.png") + " --pdf " + (dir / "x.svg"), "--pdf: '" + (dir / "x.svg") + "' does not end in .pdf"},
      {" --out " + (dir / "x.png") + " --out " + (dir / "x.png"), "given twice"},
  };
  for (const auto& c : cases) {
    auto r = test::run(kPlot + c.args);
    INFO(c.args << "\n" << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(c.expect));
    CHECK(count_lines(r.err) == 1);
    CHECK(file_count(dir.path) == 0);
  }
  // a heat map is a PNG: any other extension is refused (it used to be written as PNG regardless)
  auto h = test::run("env -u DISPLAY " + std::string(LIPBENCH_BIN) + " plot heatmap --data " + kData + " --pred " +
                     test::fixture("eval/pred") + " --subject FaceTalk_170728_03272_TA --mesh " +
                     test::fixture("dataset/external/actor_a/template.obj") + " --out " + (dir / "h.pdf"));
  INFO(h.err);
  CHECK(h.exit_code == 2);
  CHECK_THAT(h.err, Contains("h.pdf: unknown image format '.pdf': a heat map is written as PNG"));
  CHECK(count_lines(h.err) == 1);
  CHECK(file_count(dir.path) == 0);
}

TEST_CASE("plot: a write failure is one line with the system's reason, no VTK log, nothing left", "[reports][render][plot-out]") {
  test::ScratchDir dir("plot-write");
  // a folder that does not exist (VTK used to log "Unable to open file" and a false "Ran out of disk space")
  auto r = test::run(kPlot + " --out " + (dir / "missing/x.png") + " --out " + (dir / "x.svg") + " --csv " + (dir / "x.csv"));
  INFO(r.err);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: " + (dir / "missing/x.png") + ": cannot create: No such file or directory\n");
  check_no_vtk_log(r.err);
  CHECK(file_count(dir.path) == 0);  // neither the SVG nor the CSV: the outputs are one set

  // a video into a missing folder: --out named, not the temporary audio file beside it
  auto v = test::run("env -u DISPLAY " + std::string(LIPBENCH_BIN) + " plot video --data " + kData + " --pred " +
                     test::fixture("eval/pred") + " --sequence " + kSeq + " --mesh " +
                     test::fixture("dataset/external/actor_a/template.obj") + " --out " + (dir / "missing/v.mp4"));
  INFO(v.err);
  CHECK(v.exit_code == 2);
  CHECK(v.err == "lipbench: " + (dir / "missing/v.mp4") + ": cannot create: No such file or directory\n");
  CHECK(file_count(dir.path) == 0);

  // Writes cut short by a file size limit (SIGXFSZ ignored: write() then fails with EFBIG), PNG,
  // SVG and PDF alike: VTK's exporters do not check their writes, lipbench does. The display is
  // started here, outside the limit (Xvfb does not start under it).
  EnvGuard env;
  ::unsetenv("DISPLAY");
  reports::HeadlessDisplay x;
  const std::string bin = std::string(LIPBENCH_BIN) + " plot lip-distance --data " + kData + " --pred " +
                          test::fixture("eval/pred") + " --sequence " + kSeq;
  struct Case {
    std::string file, expect;
  } cases[] = {
      {"big.png", "big.png: cannot write: File too large"},
      {"big.svg", "big.svg: the SVG file was cut short while writing (disk full, or a file size limit)"},
      {"big.pdf", "big.pdf: the PDF file was cut short while writing (disk full, or a file size limit)"},
  };
  for (const auto& c : cases) {
    // ulimit -f 1: 512 bytes (dash) or 1024 (bash); each file is larger
    auto w = test::run("DISPLAY=" + x.display() + " sh -c \"trap '' XFSZ; ulimit -f 1; exec " + bin + " --out " + (dir / c.file) +
                       "\"");
    INFO(c.file << "\n" << w.err);
    CHECK(w.exit_code == 2);
    CHECK_THAT(w.err, Contains(c.expect));
    CHECK(count_lines(w.err) == 1);
    check_no_vtk_log(w.err);
    CHECK(file_count(dir.path) == 0);
  }
}

TEST_CASE("plot: VTK's own warnings never reach stderr", "[reports][render][plot-out]") {
  test::ScratchDir dir("plot-quiet");
  // A legend name that is not UTF-8 makes VTK 9.1 log "vtkUnicodeString::from_utf8(): not a valid
  // UTF-8 string" (and an OpenGL texture error) for every text it draws; none of it may show.
  auto r = test::run(kPlot + " --out " + (dir / "q.png") + " --svg " + (dir / "q.svg") + " --names \"$(printf 'a\\377\\376b')\"");
  INFO(r.err);
  CHECK(r.exit_code == 0);
  CHECK(r.err.empty());
  CHECK(is_png(dir / "q.png"));
  CHECK(is_svg(dir / "q.svg"));
}

TEST_CASE("plot lip-distance --pred FILE.npy: alone, against --gt, against --data", "[reports][render][plot-out]") {
  test::ScratchDir dir("plot-file");
  const std::string bin = "env -u DISPLAY " + std::string(LIPBENCH_BIN) + " plot lip-distance --pred " + kPredFile;
  // alone: every frame of the file at --pred-fps (30), lip pair 4/6 given
  auto a = test::run(bin + " --lip-pair 4,6 --out " + (dir / "alone.png") + " --csv " + (dir / "alone.csv"));
  INFO(a.err);
  REQUIRE(a.exit_code == 0);
  CHECK(is_png(dir / "alone.png"));
  CHECK_THAT(a.out, Contains("(20 frames at 30 fps, 1 methods, no ground truth)"));
  // against a ground-truth .npy at 60 fps (strided [::2], as eval aligns), with the DTW lines
  auto g = test::run(bin + " --lip-pair 4,6 --gt " + kGtFile + " --data-fps 60 --dtw --out " + (dir / "gt.pdf") + " --csv " +
                     (dir / "gt.csv"));
  INFO(g.err);
  REQUIRE(g.exit_code == 0);
  CHECK(is_pdf(dir / "gt.pdf"));
  // against --data and --sequence: the lip pair from the data's regions.json
  auto d = test::run(bin + " --data " + kData + " --sequence " + kSeq + " --out " + (dir / "data.svg") + " --csv " +
                     (dir / "data.csv"));
  INFO(d.err);
  REQUIRE(d.exit_code == 0);
  CHECK(is_svg(dir / "data.svg"));

  // numpy: |x_4 − x_6|·1000 of the prediction, and of gt[::2] cut to the shorter
  const std::string script =
      "import numpy as np, sys\n"
      "g = np.load(sys.argv[1]).astype(np.float64).reshape(-1, 20, 3)[::2]\n"
      "p = np.load(sys.argv[2]).astype(np.float64).reshape(-1, 20, 3)\n"
      "d = lambda x: np.linalg.norm(x[:, 4] - x[:, 6], axis=1) * 1000\n"
      "a = np.loadtxt(sys.argv[3], delimiter=',', skiprows=1)\n"
      "assert open(sys.argv[3]).readline().strip() == 'time_s,' + sys.argv[6], open(sys.argv[3]).readline()\n"
      "assert a.shape == (len(p), 2), a.shape\n"
      "assert np.allclose(a[:, 0], np.arange(len(p)) / 30.0)\n"
      "assert np.allclose(a[:, 1], d(p), rtol=1e-6)\n"
      "T = min(len(g), len(p))\n"
      "for f in (sys.argv[4], sys.argv[5]):\n"
      "    c = np.loadtxt(f, delimiter=',', skiprows=1)\n"
      "    assert open(f).readline().strip() == 'time_s,ground_truth,' + sys.argv[6]\n"
      "    assert c.shape == (T, 3), c.shape\n"
      "    assert np.allclose(c[:, 1], d(g[:T]), rtol=1e-6)\n"
      "    assert np.allclose(c[:, 2], d(p[:T]), rtol=1e-6)\n"
      "print('ok', len(p), T)\n";
  test::run_python_check(dir, script,
                         kGtFile + " " + kPredFile + " " + (dir / "alone.csv") + " " + (dir / "gt.csv") + " " +
                             (dir / "data.csv") + " " + kSeq);
}

TEST_CASE("plot lip-distance draws what `lipbench run --audio` writes", "[reports][render][plot-out]") {
  test::ScratchDir dir("plot-run");
  const std::string data = dir / "mini";
  REQUIRE(test::lipbench("synth --preset mini --out " + data + " -q").exit_code == 0);
  auto run = test::lipbench("run --model " + std::string(LIPBENCH_SOURCE_DIR) + "/tools/models/imitator_tiny.safetensors" +
                            " --audio " + test::fixture("audio/mono16.wav") + " --template " + data +
                            "/template.ply --out " + (dir / "p.npy") + " --quiet");
  INFO(run.err);
  REQUIRE(run.exit_code == 0);
  auto r = test::run("env -u DISPLAY " + std::string(LIPBENCH_BIN) + " plot lip-distance --pred " + (dir / "p.npy") +
                     " --regions " + data + "/regions.json --out " + (dir / "p.png") + " --out " + (dir / "p.pdf") +
                     " --csv " + (dir / "p.csv"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(is_png(dir / "p.png"));
  CHECK(is_pdf(dir / "p.pdf"));
  // the curve with the regions file's lip_pair, read by Python
  test::run_python_check(dir,
                         "import json, numpy as np, sys\n"
                         "lp = json.load(open(sys.argv[1]))['lip_pair']\n"
                         "p = np.load(sys.argv[2]).astype(np.float64)\n"
                         "p = p.reshape(len(p), -1, 3)\n"
                         "c = np.loadtxt(sys.argv[3], delimiter=',', skiprows=1, ndmin=2)\n"
                         "d = np.linalg.norm(p[:, lp['upper']] - p[:, lp['lower']], axis=1) * 1000\n"
                         "assert c.shape == (len(p), 2), c.shape\n"
                         "assert np.allclose(c[:, 1], d, rtol=1e-6), (c[:, 1], d)\n",
                         data + "/regions.json " + (dir / "p.npy") + " " + (dir / "p.csv"));
  // without a lip pair for its 1000 vertices: one line naming the file
  auto n = test::run("env -u DISPLAY " + std::string(LIPBENCH_BIN) + " plot lip-distance --pred " + (dir / "p.npy") +
                     " --out " + (dir / "n.png"));
  CHECK(n.exit_code == 2);
  CHECK_THAT(n.err, Contains((dir / "p.npy") + ": no lip pair"));
  CHECK(count_lines(n.err) == 1);
  CHECK_FALSE(fs::exists(dir / "n.png"));
}

TEST_CASE("plot lip-distance with single files: bad combinations exit 2 with one line", "[reports][render][plot-out]") {
  test::ScratchDir dir("plot-file-bad");
  const std::string bin = "env -u DISPLAY " + std::string(LIPBENCH_BIN) + " plot lip-distance";
  struct Case {
    std::string args, expect;
  } cases[] = {
      {" --pred " + test::fixture("eval/pred") + " --sequence " + kSeq, "--data: a prediction folder or store needs the ground truth"},
      {" --pred " + kPredFile + " --lip-pair 4,6 --dtw", "--dtw: needs the ground truth"},
      {" --pred " + kPredFile + " --lip-pair 4,6 --pred-offsets", "--pred-offsets: needs the subject's template"},
      {" --pred " + kPredFile + " --lip-pair 4,6 --gt " + kGtFile + " --data " + kData, "--gt: give --gt FILE.npy or --data, not both"},
      {" --pred " + kPredFile + " --data " + kData, "--sequence: give the sequence to draw"},
      {" --pred " + (dir / "nope.npy") + " --lip-pair 4,6", "nope.npy: prediction not found (--pred)"},
      {" --pred " + kPredFile + " --lip-pair 4,6 --gt " + (dir / "nogt.npy"), "nogt.npy: ground truth not found (--gt)"},
  };
  for (const auto& c : cases) {
    auto r = test::run(bin + c.args + " --out " + (dir / "x.png"));
    INFO(c.args << "\n" << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(c.expect));
    CHECK(count_lines(r.err) == 1);
    CHECK_FALSE(fs::exists(dir / "x.png"));
  }
}

}  // namespace LIPBENCH_UNITY_ID
