// Rendering tests: the headless X display (Xvfb started and stopped by lipbench), the lip-distance
// plot and the heat map (the video's tests: video_test.cpp). Images are decoded with OpenCV and checked for size and content; the
// plotted curves are checked against numpy.
#include <catch2/catch.hpp>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/core.hpp>
#include <sstream>
#include <stdexcept>

#include "reports/headless.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

using test::read_json;
using test::slurp;

namespace {
const std::string kData = test::fixture("dataset/faceformer");
const std::string kSeq = "FaceTalk_170728_03272_TA_sentence23";

/// Pixels within ±tol of an RGB colour.
int count_colour(const cv::Mat& bgr, int r, int g, int b, int tol = 30) {
  int n = 0;
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) {
      const auto& p = bgr.at<cv::Vec3b>(y, x);
      if (std::abs(p[2] - r) <= tol && std::abs(p[1] - g) <= tol && std::abs(p[0] - b) <= tol) ++n;
    }
  return n;
}

/// Saturated (coloured, not white/grey/black) pixels.
int count_saturated(const cv::Mat& bgr) {
  int n = 0;
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) {
      const auto& p = bgr.at<cv::Vec3b>(y, x);
      int mx = std::max({p[0], p[1], p[2]}), mn = std::min({p[0], p[1], p[2]});
      if (mx - mn > 80) ++n;
    }
  return n;
}

bool alive(pid_t pid) { return ::kill(pid, 0) == 0; }

using test::EnvGuard;

const std::string kPlotArgs = "plot lip-distance --data " + kData + " --pred " + test::fixture("eval/pred") +
                              " --sequence " + kSeq;
}  // namespace

TEST_CASE("HeadlessDisplay starts Xvfb without DISPLAY and stops it, also on exceptions", "[reports][render][headless]") {
  EnvGuard g;
  ::unsetenv("DISPLAY");
  pid_t pid = -1;
  {
    reports::HeadlessDisplay x;
    REQUIRE(x.started_xvfb());
    pid = x.xvfb_pid();
    CHECK(alive(pid));
    REQUIRE(std::getenv("DISPLAY") != nullptr);
    CHECK(std::string(std::getenv("DISPLAY")) == x.display());
    CHECK(reports::display_usable(x.display()));
    CHECK(fs::exists("/tmp/.X11-unix/X" + x.display().substr(1)));
  }
  CHECK_FALSE(alive(pid));  // stopped and reaped
  CHECK(std::getenv("DISPLAY") == nullptr);

  // an exception while rendering still stops the server
  pid = -1;
  try {
    reports::HeadlessDisplay x;
    pid = x.xvfb_pid();
    throw std::runtime_error("render failed");
  } catch (const std::runtime_error&) {
  }
  REQUIRE(pid > 0);
  CHECK_FALSE(alive(pid));
  CHECK(std::getenv("DISPLAY") == nullptr);

  // a DISPLAY that does not answer is replaced by an Xvfb, and restored afterwards
  ::setenv("DISPLAY", ":4711", 1);
  CHECK_FALSE(reports::display_usable(":4711"));
  {
    reports::HeadlessDisplay x;
    CHECK(x.started_xvfb());
    CHECK(x.display() != ":4711");
  }
  CHECK(std::string(std::getenv("DISPLAY")) == ":4711");
  CHECK_FALSE(reports::display_usable(""));
}

TEST_CASE("HeadlessDisplay without Xvfb on PATH throws DisplayError saying so", "[reports][render][headless]") {
  EnvGuard g;
  ::unsetenv("DISPLAY");
  std::string old_path = std::getenv("PATH") ? std::getenv("PATH") : "";
  ::setenv("PATH", "/nonexistent-lipbench", 1);
  CHECK(reports::find_on_path("Xvfb").empty());
  CHECK_THROWS_AS(reports::HeadlessDisplay(), reports::DisplayError);
  try {
    reports::HeadlessDisplay x;
  } catch (const reports::DisplayError& e) {
    CHECK_THAT(e.what(), Contains("Xvfb") && Contains("not found on PATH") && Contains("xvfb"));
  }
  ::setenv("PATH", old_path.c_str(), 1);
  CHECK_FALSE(reports::find_on_path("Xvfb").empty());
}

TEST_CASE("plot lip-distance without DISPLAY writes a readable PNG, SVG and the curves", "[reports][render][cli]") {
  test::ScratchDir dir("plot");
  auto r = test::run("env -u DISPLAY " + std::string(LIPBENCH_BIN) + " " + kPlotArgs + " --out " + (dir / "lip.png") +
                     " --svg " + (dir / "lip.svg") + " --csv " + (dir / "lip.csv") + " --dtw");
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  cv::Mat img = cv::imread(dir / "lip.png", cv::IMREAD_COLOR);
  REQUIRE_FALSE(img.empty());
  CHECK(img.cols == 1200);
  CHECK(img.rows == 600);
  cv::Scalar mean, sd;
  cv::meanStdDev(img, mean, sd);
  CHECK(sd[0] > 10);  // not blank
  CHECK(count_colour(img, 214, 39, 40) > 300);   // ground truth red
  CHECK(count_colour(img, 31, 119, 180) > 300);  // first method blue
  const std::string svg = slurp(dir / "lip.svg");
  CHECK_THAT(svg, Contains("<svg") && Contains("lip distance (mm)") && Contains("time (s)") && Contains("ground truth"));

  // the curves against numpy: gt[::2] and the prediction cut to the shorter, |x_4 − x_6| · 1000 (lip
  // pair 4/6 from the fixture's regions.json)
  std::string py = std::string(LIPBENCH_PYTHON) + " -c \"import numpy as np,sys\n"
                   "g=np.load(sys.argv[1]).astype(np.float64).reshape(-1,20,3)[::2]\n"
                   "p=np.load(sys.argv[2]).astype(np.float64).reshape(-1,20,3)\n"
                   "T=min(len(g),len(p))\n"
                   "d=lambda x: np.linalg.norm(x[:T,4]-x[:T,6],axis=1)*1000\n"
                   "c=np.loadtxt(sys.argv[3],delimiter=',',skiprows=1)\n"
                   "assert c.shape==(T,3),c.shape\n"
                   "assert np.allclose(c[:,0],np.arange(T)/30.0)\n"
                   "assert np.allclose(c[:,1],d(g),rtol=1e-6),(c[:,1],d(g))\n"
                   "assert np.allclose(c[:,2],d(p),rtol=1e-6),(c[:,2],d(p))\n"
                   "print('ok',T)\n\" " +
                   kData + "/vertices_npy/" + kSeq + ".npy " + test::fixture("eval/pred/" + kSeq + ".npy") + " " +
                   (dir / "lip.csv");
  auto p = test::run(py);
  INFO(p.out << p.err);
  CHECK(p.exit_code == 0);
  CHECK_THAT(p.out, Contains("ok 20"));
}

TEST_CASE("plot with an unusable DISPLAY falls back to Xvfb, and without Xvfb on PATH exits 2", "[reports][render][cli]") {
  test::ScratchDir dir("plot-x");
  auto r = test::run("env DISPLAY=:4712 " + std::string(LIPBENCH_BIN) + " " + kPlotArgs + " --out " + (dir / "a.png"));
  INFO(r.err);
  CHECK(r.exit_code == 0);
  CHECK_FALSE(cv::imread(dir / "a.png").empty());

  auto m = test::run("env -u DISPLAY PATH=/nonexistent-lipbench " + std::string(LIPBENCH_BIN) + " " + kPlotArgs +
                     " --out " + (dir / "b.png"));
  INFO(m.err);
  CHECK(m.exit_code == 2);
  CHECK_THAT(m.err, Contains("Xvfb") && Contains("not found on PATH"));
  CHECK(std::count(m.err.begin(), m.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(dir / "b.png"));
}

TEST_CASE("plot and report without the rendering plugin exit 2 naming it, and write nothing", "[reports][render][cli]") {
  test::ScratchDir dir("plot-noplugin");
  const std::string missing = (fs::path(dir / "lib") / "liblipbench_render.so").string();
  auto r = test::run("env -u DISPLAY LIPBENCH_RENDER_PLUGIN=" + missing + " " + std::string(LIPBENCH_BIN) + " " +
                     kPlotArgs + " --out " + (dir / "a.png"));
  INFO(r.err);
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(missing) && Contains("rendering plugin not found") && Contains("LIPBENCH_RENDER_PLUGIN"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(dir / "a.png"));

  // a file that is not a shared library
  fs::create_directories(dir / "lib");
  std::ofstream(missing) << "not an ELF file";
  auto b = test::run("env -u DISPLAY LIPBENCH_RENDER_PLUGIN=" + missing + " " + std::string(LIPBENCH_BIN) + " " +
                     kPlotArgs + " --out " + (dir / "b.png"));
  INFO(b.err);
  CHECK(b.exit_code == 2);
  CHECK_THAT(b.err, Contains(missing) && Contains("cannot load the rendering plugin"));
  CHECK(std::count(b.err.begin(), b.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(dir / "b.png"));
}

TEST_CASE("eval starts without the rendering and the lazily loaded libraries", "[reports][render][cli]") {
  // The point of the plugin (render_plugin.hpp) and of lazy/: commands that draw nothing start
  // without VTK / OpenGL / MPI, HDF5, OpenCV, OpenBLAS, eSpeak, libsndfile.
  auto r = test::run("ldd " + std::string(LIPBENCH_BIN));
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Contains("libc.so"));  // ldd did list the libraries
  for (const char* lib : {"libvtk", "libmpi", "libopencv", "libhdf5", "libopenblas", "libespeak", "libsndfile",
                          "libsamplerate", "libX11"}) {
    INFO(lib);
    CHECK_THAT(r.out, !Contains(lib));
  }
  // ... and eval on npy data loads none of them later either (LD_DEBUG lists dlopen'ed files).
  test::ScratchDir dir("eval-libs");
  auto e = test::run("env LD_DEBUG=files LD_DEBUG_OUTPUT=" + (dir / "ld") + " " + std::string(LIPBENCH_BIN) +
                     " eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --quiet --json " +
                     (dir / "r.json"));
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  std::string log;
  for (const auto& f : fs::directory_iterator(dir.path)) {
    if (f.path().filename().string().rfind("ld.", 0) == 0) log += slurp(f.path().string());
  }
  CHECK_THAT(log, Contains("libc.so"));
  CHECK_THAT(log, !Contains("dynamically loaded"));
}

TEST_CASE("plot: bad arguments exit 2 with one line", "[reports][render][cli]") {
  test::ScratchDir dir("plot-bad");
  struct Case {
    std::string args, expect;
  } cases[] = {
      {"plot lip-distance --data " + kData + " --pred " + test::fixture("eval/pred") + " --sequence nope --out " + (dir / "x.png"),
       "--sequence: no sequence 'nope'"},
      {kPlotArgs + " --out " + (dir / "x.png") + " --svg " + (dir / "x.eps"), "unknown image format '.eps'"},
      {kPlotArgs + " --out " + (dir / "x.png") + " --names a,b", "--names"},
      {kPlotArgs + " --out " + (dir / "x.png") + " --lip-pair 4,99", "outside [0, 20)"},
      {"plot heatmap --data " + kData + " --pred " + test::fixture("eval/pred") + " --subject nobody --out " + (dir / "x.png"),
       "no template for subject 'nobody'"},
  };
  for (const auto& c : cases) {
    auto r = test::run("env -u DISPLAY " + std::string(LIPBENCH_BIN) + " " + c.args);
    INFO(c.args << "\n" << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(c.expect));
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK_FALSE(fs::exists(dir / "x.png"));
  }
}

TEST_CASE("plot heatmap renders the per-vertex error on the template with a colour bar", "[reports][render][cli]") {
  test::ScratchDir dir("heat");
  auto r = test::run("env -u DISPLAY " + std::string(LIPBENCH_BIN) + " plot heatmap --data " + kData + " --pred " +
                     test::fixture("eval/pred") + " --subject FaceTalk_170728_03272_TA --mesh " +
                     test::fixture("dataset/external/actor_a/template.obj") + " --out " + (dir / "h.png"));
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  cv::Mat img = cv::imread(dir / "h.png", cv::IMREAD_COLOR);
  REQUIRE_FALSE(img.empty());
  CHECK(img.cols == 1000);
  CHECK(img.rows == 1000);
  CHECK(count_saturated(img) > 5000);                 // coloured mesh + colour bar
  CHECK(count_colour(img, 255, 255, 255, 5) > 100000);  // white background
  CHECK_THAT(r.out, Contains("mm"));
}

TEST_CASE("report with --data draws the lip-distance plots and embeds them", "[reports][render][cli]") {
  test::ScratchDir dir("report-plots");
  const std::string res = dir / "r.json";
  REQUIRE(test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --json " + res + " --quiet")
              .exit_code == 0);
  const std::string out = dir / "out";
  auto r = test::run("env -u DISPLAY " + std::string(LIPBENCH_BIN) + " report --results " + res + " --out " + out +
                     " --data " + kData + " --plots 2");
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  int pngs = 0;
  for (const auto& e : fs::directory_iterator(out))
    if (e.path().extension() == ".png") {
      ++pngs;
      cv::Mat img = cv::imread(e.path().string());
      CHECK(img.cols == 1200);
      CHECK(count_colour(img, 214, 39, 40) > 100);
    }
  CHECK(pngs == 2);
  const std::string html = slurp(out + "/report.html");
  size_t n = 0;
  for (size_t p = html.find("data:image/png;base64,"); p != std::string::npos; p = html.find("data:image/png;base64,", p + 1)) ++n;
  CHECK(n == 2);
  CHECK(html.find("http://") == std::string::npos);
  CHECK(html.find("src=\"file") == std::string::npos);
  CHECK_THAT(slurp(out + "/report.md"), Contains("](lip_distance_"));
}

}  // namespace LIPBENCH_UNITY_ID
