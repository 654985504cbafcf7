// `plot video`: the side-by-side video of one sequence (reports/video.hpp). The files are read back
// independently of lipbench: frames decoded with OpenCV, streams probed with FFmpeg's libavformat
// (what ffprobe prints), expected frame counts from numpy and audio lengths from Python's `wave`.
#include <catch2/catch.hpp>

extern "C" {
#include <libavformat/avformat.h>
}

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "reports/headless.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {
const std::string kData = test::fixture("dataset/faceformer");
const std::string kSeq = "FaceTalk_170728_03272_TA_sentence23";
const std::string kArgs = " --pred " + test::fixture("eval/pred") + " --sequence " + kSeq + " --mesh " +
                          test::fixture("dataset/external/actor_a/template.obj");

/// Frames of the aligned pair of kSeq by numpy: min(len(gt[::2]), len(pred)) (60 fps → 30 fps).
int numpy_aligned_frames() {
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " -c \"import numpy as np,sys\n"
                     "g=np.load(sys.argv[1]); p=np.load(sys.argv[2]); print(min(len(g[::2]), len(p)))\n\" " + kData +
                     "/vertices_npy/" + kSeq + ".npy " + test::fixture("eval/pred/" + kSeq + ".npy"));
  REQUIRE(r.exit_code == 0);
  return std::stoi(r.out);
}

/// Length of a wav in seconds by Python's wave module.
double wav_seconds(const std::string& wav) {
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " -c \"import wave,sys\nw=wave.open(sys.argv[1])\n"
                     "print(repr(w.getnframes()/w.getframerate()))\n\" " + wav);
  REQUIRE(r.exit_code == 0);
  return std::stod(r.out);
}

/// lip_max and lip_sync of kSeq by numpy, from the fixture's regions.json (lips [3, 4, 5, 5, 6]
/// de-duplicated, lip pair 4, 6): mean over t of max over the lips of |P - G| * 1000, and the
/// DTW (|a - b|, steps (1,1), (1,0), (0,1)) of the lip distance curves divided by T.
std::pair<double, double> numpy_title_metrics() {
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " -c \"import numpy as np,sys,json\n"
                     "g=np.load(sys.argv[1]); p=np.load(sys.argv[2]); reg=json.load(open(sys.argv[3]))\n"
                     "g=g.reshape(len(g),-1,3)[::2]; p=p.reshape(len(p),-1,3); T=min(len(g),len(p))\n"
                     "g=g[:T].astype(np.float64); p=p[:T].astype(np.float64)\n"
                     "L=sorted(set(reg['regions']['lips'])); u=reg['lip_pair']['upper']; lo=reg['lip_pair']['lower']\n"
                     "lm=(np.linalg.norm(p[:,L]-g[:,L],axis=2).max(axis=1)*1000).mean()\n"
                     "a=np.linalg.norm(g[:,u]-g[:,lo],axis=1)*1000; b=np.linalg.norm(p[:,u]-p[:,lo],axis=1)*1000\n"
                     "D=np.full((T+1,T+1),np.inf); D[0,0]=0\n"
                     "for i in range(1,T+1):\n"
                     "  for j in range(1,T+1): D[i,j]=abs(a[i-1]-b[j-1])+min(D[i-1,j-1],D[i-1,j],D[i,j-1])\n"
                     "print(repr(lm), repr(D[T,T]/T))\n\" " + kData + "/vertices_npy/" + kSeq + ".npy " +
                     test::fixture("eval/pred/" + kSeq + ".npy") + " " + kData + "/regions.json");
  REQUIRE(r.exit_code == 0);
  std::istringstream in(r.out);
  double lm = 0, ls = 0;
  in >> lm >> ls;
  return {lm, ls};
}

/// The number after `key` in `text` (e.g. "lip_max 4.24331 mm").
double value_after(const std::string& text, const std::string& key) {
  const size_t p = text.find(key);
  REQUIRE(p != std::string::npos);
  return std::stod(text.substr(p + key.size()));
}

struct Stream {
  std::string type, codec;
  double duration = 0, start = 0;  ///< seconds
  int64_t frames = 0;              ///< nb_frames as the container says
};

/// The streams of a media file as libavformat reads them (ffprobe -show_streams).
std::vector<Stream> probe(const std::string& path) {
  AVFormatContext* fc = nullptr;
  REQUIRE(avformat_open_input(&fc, path.c_str(), nullptr, nullptr) == 0);
  REQUIRE(avformat_find_stream_info(fc, nullptr) >= 0);
  std::vector<Stream> out;
  for (unsigned i = 0; i < fc->nb_streams; ++i) {
    const AVStream* st = fc->streams[i];
    Stream s;
    const char* t = av_get_media_type_string(st->codecpar->codec_type);
    s.type = t ? t : "?";
    s.codec = avcodec_get_name(st->codecpar->codec_id);
    const double tb = av_q2d(st->time_base);
    if (st->duration != AV_NOPTS_VALUE) s.duration = static_cast<double>(st->duration) * tb;
    if (st->start_time != AV_NOPTS_VALUE) s.start = static_cast<double>(st->start_time) * tb;
    s.frames = st->nb_frames;
    out.push_back(s);
  }
  avformat_close_input(&fc);
  return out;
}

const Stream* find_stream(const std::vector<Stream>& s, const std::string& type) {
  for (const auto& x : s)
    if (x.type == type) return &x;
  return nullptr;
}

/// Every frame of a video, decoded with OpenCV.
std::vector<cv::Mat> decode(const std::string& path) {
  cv::VideoCapture cap(path);
  REQUIRE(cap.isOpened());
  std::vector<cv::Mat> f;
  cv::Mat m;
  while (cap.read(m)) f.push_back(m.clone());
  return f;
}

/// Pixels that are not (near) white.
int count_non_white(const cv::Mat& bgr) {
  int n = 0;
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) {
      const auto& p = bgr.at<cv::Vec3b>(y, x);
      if (std::min({p[0], p[1], p[2]}) < 235) ++n;
    }
  return n;
}

/// Saturated (coloured, not white/grey/black) pixels.
int count_saturated(const cv::Mat& bgr) {
  int n = 0;
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) {
      const auto& p = bgr.at<cv::Vec3b>(y, x);
      if (std::max({p[0], p[1], p[2]}) - std::min({p[0], p[1], p[2]}) > 80) ++n;
    }
  return n;
}

/// The column with the most dark (near-black) pixels: the cursor of the strip.
int darkest_column(const cv::Mat& bgr) {
  int best = -1, most = -1;
  for (int x = 0; x < bgr.cols; ++x) {
    int n = 0;
    for (int y = 0; y < bgr.rows; ++y) {
      const auto& p = bgr.at<cv::Vec3b>(y, x);
      if (std::max({p[0], p[1], p[2]}) < 90) ++n;
    }
    if (n > most) {
      most = n;
      best = x;
    }
  }
  return best;
}

std::string video_cmd(const std::string& data, const std::string& extra) {
  return "env -u DISPLAY " + std::string(LIPBENCH_BIN) + " plot video --data " + data + kArgs + " " + extra;
}
}  // namespace

TEST_CASE("plot video: the sentence's audio in sync, T frames at the prediction's rate, the title's metrics", "[reports][render][video]") {
  test::ScratchDir dir("video-audio");
  const int T = numpy_aligned_frames();
  REQUIRE(T > 2);
  auto r = test::run(video_cmd(kData, "--out " + (dir / "v.mp4") + " --size 320x240"));
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Contains("with audio"));
  CHECK_THAT(r.out, Contains(std::to_string(T) + " frames"));
  // the title's metric values (also in the summary line, in full) are eval's, here by numpy
  const auto [lip_max, lip_sync] = numpy_title_metrics();
  CHECK(value_after(r.out, "lip_max ") == Approx(lip_max).epsilon(1e-5));
  CHECK(value_after(r.out, "lip_sync ") == Approx(lip_sync).epsilon(1e-5));
  const std::vector<Stream> s = probe(dir / "v.mp4");
  const Stream* video = find_stream(s, "video");
  const Stream* audio = find_stream(s, "audio");
  REQUIRE(video);
  REQUIRE(audio);
  CHECK(video->codec == "h264");
  CHECK(audio->codec == "aac");
  // frame count = duration × fps: T frames at the prediction's 30 fps
  CHECK(video->frames == T);
  CHECK(video->duration == Approx(T / 30.0).margin(1e-3));
  // the audio: the sentence (its wav's length) cut to the video, starting with it
  const double expect = std::min(wav_seconds(kData + "/wav/" + kSeq + ".wav"), T / 30.0);
  CHECK(audio->duration == Approx(expect).margin(0.03));  // AAC frames are 1024 samples
  CHECK(std::abs(audio->start - video->start) < 0.03);
  CHECK(static_cast<int>(decode(dir / "v.mp4").size()) == T);
  // no temporaries left next to the output
  for (const auto& e : fs::directory_iterator(dir.path)) CHECK(e.path().filename().string() == "v.mp4");

  // --fps 60: twice the frames over the same duration, the same audio
  auto f = test::run(video_cmd(kData, "--out " + (dir / "f.mp4") + " --fps 60 --size 320x240"));
  INFO(f.err);
  REQUIRE(f.exit_code == 0);
  const std::vector<Stream> s60 = probe(dir / "f.mp4");
  REQUIRE(find_stream(s60, "video"));
  CHECK(find_stream(s60, "video")->frames == 2 * T);
  REQUIRE(find_stream(s60, "audio"));
  CHECK(find_stream(s60, "audio")->duration == Approx(expect).margin(0.03));
  const std::vector<cv::Mat> fr = decode(dir / "f.mp4");
  REQUIRE(fr.size() == static_cast<size_t>(2 * T));
  CHECK(fr[0].cols == 320);
  CHECK(fr[0].rows == 240);
}

TEST_CASE("plot video: three panels that differ, and a cursor that moves along the curves", "[reports][render][video]") {
  test::ScratchDir dir("video-panels");
  const int T = numpy_aligned_frames();
  auto r = test::run(video_cmd(kData, "--out " + (dir / "v.mp4") + " --size 640x320"));
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  const std::vector<cv::Mat> f = decode(dir / "v.mp4");
  REQUIRE(f.size() == static_cast<size_t>(T));
  const int W = 640, H = 320;
  // the three mesh panels: thirds of the band between the title (top 10 %) and the strip (bottom 24 %)
  const int y0 = H / 10 + 30, y1 = H - H * 24 / 100 - 4;  // below the labels
  std::vector<cv::Mat> panel;
  for (int k = 0; k < 3; ++k) panel.push_back(f[T / 2](cv::Rect(k * W / 3 + 4, y0, W / 3 - 8, y1 - y0)));
  for (int k = 0; k < 3; ++k) {
    INFO("panel " << k);
    CHECK(count_non_white(panel[static_cast<size_t>(k)]) > 2000);  // a mesh on the white background
  }
  // the heat map is coloured, the meshes are skin-grey
  CHECK(count_saturated(panel[2]) > 2000);
  CHECK(count_saturated(panel[0]) < 200);
  CHECK(count_saturated(panel[1]) < 200);
  // the panels differ from each other: ground truth vs prediction, prediction vs heat map
  auto diff = [](const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_L1) / static_cast<double>(a.total()); };
  CHECK(diff(panel[0], panel[1]) > 0.05);
  CHECK(diff(panel[1], panel[2]) > 5.0);
  // the strip: a dark cursor at the left end in the first frame and at the right end in the last
  const cv::Mat first = f.front()(cv::Rect(0, H - H * 24 / 100, W, H * 24 / 100));
  const cv::Mat last = f.back()(cv::Rect(0, H - H * 24 / 100, W, H * 24 / 100));
  const int c0 = darkest_column(first), c1 = darkest_column(last);
  CHECK(c0 < W / 8);
  CHECK(c1 > W * 7 / 8);
  const int cm = darkest_column(f[T / 2](cv::Rect(0, H - H * 24 / 100, W, H * 24 / 100)));
  CHECK(cm > W / 3);
  CHECK(cm < W * 2 / 3);

  // --panels gt,pred without the strip: two panels (a mesh in the middle), nothing coloured
  auto two = test::run(video_cmd(kData, "--out " + (dir / "two.mp4") + " --size 640x320 --panels gt,pred"));
  INFO(two.err);
  REQUIRE(two.exit_code == 0);
  const std::vector<cv::Mat> g = decode(dir / "two.mp4");
  REQUIRE(!g.empty());
  CHECK(count_saturated(g[0](cv::Rect(0, y0, W, y1 - y0))) < 400);
  CHECK(count_non_white(g[0](cv::Rect(W / 4, y0, W / 2, y1 - y0))) > 2000);
}

TEST_CASE("plot video: no audio, no lip pair and no lip region are notes, not failures", "[reports][render][video]") {
  test::ScratchDir dir("video-noaudio");
  const std::string data = dir / "data";
  fs::copy(kData, data, fs::copy_options::recursive);
  fs::remove(fs::path(data) / "wav" / (kSeq + ".wav"));
  const int T = numpy_aligned_frames();
  auto r = test::run(video_cmd(data, "--out " + (dir / "v.mp4") + " --size 320x240"));
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("note: the data has no audio for '" + kSeq + "'") && Contains("has no sound"));
  CHECK_THAT(r.out, Contains("no audio"));
  const std::vector<Stream> s = probe(dir / "v.mp4");
  CHECK(find_stream(s, "audio") == nullptr);
  REQUIRE(find_stream(s, "video"));
  CHECK(find_stream(s, "video")->frames == T);

  // without regions.json: no lip pair (20 vertices, not FLAME's) and no lip region; the video is
  // still written, without the strip, and the notes say what is missing
  fs::remove(fs::path(data) / "regions.json");
  auto n = test::run(video_cmd(data, "--out " + (dir / "n.mp4") + " --size 320x240"));
  INFO(n.out << n.err);
  REQUIRE(n.exit_code == 0);
  CHECK_THAT(n.err, Contains("note: no lip distance strip and no lip_sync") && Contains("--lip-pair"));
  CHECK_THAT(n.err, Contains("note: no lip_max (no region 'lips'") && Contains("--regions"));
  CHECK_THAT(n.out, !Contains("lip_max") && !Contains("lip_sync"));
  REQUIRE(find_stream(probe(dir / "n.mp4"), "video"));
  CHECK(find_stream(probe(dir / "n.mp4"), "video")->frames == T);
}

TEST_CASE("plot video: Motion JPEG .avi fallback with PCM audio", "[reports][render][video]") {
  test::ScratchDir dir("video-fb");
  const int T = numpy_aligned_frames();
  auto r = test::run("LIPBENCH_VIDEO_NO_MP4=1 " + video_cmd(kData, "--out " + (dir / "v.mp4") + " --size 320x240"));
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("Motion JPEG") && Contains(".avi"));
  CHECK_FALSE(fs::exists(dir / "v.mp4"));
  REQUIRE(fs::exists(dir / "v.avi"));
  const std::vector<Stream> s = probe(dir / "v.avi");
  REQUIRE(find_stream(s, "video"));
  CHECK(find_stream(s, "video")->codec == "mjpeg");
  REQUIRE(find_stream(s, "audio"));
  CHECK(find_stream(s, "audio")->codec == "pcm_s16le");
  CHECK(static_cast<int>(decode(dir / "v.avi").size()) == T);
}

TEST_CASE("plot video: MPEG-4 Part 2 when there is no H.264 encoder, still with AAC audio", "[reports][render][video]") {
  test::ScratchDir dir("video-mp4v");
  const int T = numpy_aligned_frames();
  auto r = test::run("LIPBENCH_VIDEO_NO_H264=1 " + video_cmd(kData, "--out " + (dir / "v.mp4") + " --size 320x240"));
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Contains("mp4v") && Contains("with audio"));
  const std::vector<Stream> s = probe(dir / "v.mp4");
  REQUIRE(find_stream(s, "video"));
  CHECK(find_stream(s, "video")->codec == "mpeg4");
  CHECK(find_stream(s, "video")->frames == T);
  REQUIRE(find_stream(s, "audio"));
  CHECK(find_stream(s, "audio")->codec == "aac");
}

TEST_CASE("plot video: bad arguments exit 2 with one line and write nothing", "[reports][render][video]") {
  test::ScratchDir dir("video-bad");
  const std::string base = "plot video --data " + kData + " --pred " + test::fixture("eval/pred") + " --mesh " +
                           test::fixture("dataset/external/actor_a/template.obj");
  const std::string good = "plot video --data " + kData + kArgs;
  struct Case {
    std::string args, expect;
  } cases[] = {
      {base + " --sequence nope --out " + (dir / "x.mp4"), "--sequence: no sequence 'nope'"},
      {good + " --out " + (dir / "x.mp4") + " --size 321x240", "--size: 321x240"},
      {good + " --out " + (dir / "x.mp4") + " --size big", "not WIDTHxHEIGHT"},
      {good + " --out " + (dir / "x.mov"), "must end in .mp4 or .avi"},
      {good + " --out " + (dir / "x.mp4") + " --panels gt,face", "--panels: 'face' is not one of gt, pred, error, curves"},
      {good + " --out " + (dir / "x.mp4") + " --panels curves", "--panels: 'curves' has no mesh panel"},
      {good + " --out " + (dir / "x.mp4") + " --range-max -1", "--range-max"},
      {"plot video --data " + kData + " --pred " + test::fixture("eval/pred") + " --sequence " + kSeq + " --out " +
           (dir / "x.mp4"),
       "needs mesh faces"},
  };
  for (const auto& c : cases) {
    auto r = test::run("env -u DISPLAY " + std::string(LIPBENCH_BIN) + " " + c.args);
    INFO(c.args << "\n" << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(c.expect));
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  }
  CHECK(fs::is_empty(dir.path));
}

}  // namespace LIPBENCH_UNITY_ID
