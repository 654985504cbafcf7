// Audio I/O against wavs written by Python's `wave` module / by hand (tools/fixtures/audio_fixtures.py),
// resampling checked against the analytic sine, writes read back by Python's `wave`.
#include "io/audio.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::io;

namespace {

std::string afix(const std::string& name) { return test::fixture("audio/" + name); }

/// Minimal reader for the fixture .npy files (version 1.0, C order, '<f8' or '<i2', any shape):
/// returns the values flattened as double. Kept here so these tests do not depend on io/npy.
std::vector<double> load_npy(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  REQUIRE(f.good());
  std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  REQUIRE(bytes.size() >= 10);
  REQUIRE(bytes.compare(0, 6, "\x93NUMPY") == 0);
  REQUIRE(bytes[6] == 1);
  size_t hlen = static_cast<unsigned char>(bytes[8]) | (static_cast<size_t>(static_cast<unsigned char>(bytes[9])) << 8);
  std::string header = bytes.substr(10, hlen);
  const char* data = bytes.data() + 10 + hlen;
  size_t nbytes = bytes.size() - 10 - hlen;
  std::vector<double> r;
  if (header.find("'<f8'") != std::string::npos) {
    r.resize(nbytes / 8);
    std::memcpy(r.data(), data, r.size() * 8);
  } else if (header.find("'<i2'") != std::string::npos) {
    r.resize(nbytes / 2);
    for (size_t i = 0; i < r.size(); ++i) {
      int16_t v;
      std::memcpy(&v, data + 2 * i, 2);
      r[i] = v;
    }
  } else {
    FAIL("unexpected dtype in " << path << ": " << header);
  }
  return r;
}

void require_equal_samples(const std::vector<float>& got, const std::vector<double>& want) {
  REQUIRE(got.size() == want.size());
  for (size_t i = 0; i < got.size(); ++i) {
    INFO("sample " << i);
    REQUIRE(got[i] == static_cast<float>(want[i]));
  }
}

/// |DFT| at frequency f (Hz) over x[begin, begin+n), scaled to the amplitude of a sine.
double sine_amplitude_at(const std::vector<float>& x, int rate, double f, size_t begin, size_t n) {
  double re = 0, im = 0;
  for (size_t i = 0; i < n; ++i) {
    double ph = 2 * M_PI * f * static_cast<double>(i) / rate;
    re += x[begin + i] * std::cos(ph);
    im += x[begin + i] * std::sin(ph);
  }
  return 2.0 * std::hypot(re, im) / static_cast<double>(n);
}

Audio make_sine(int rate, size_t n, double freq, double amp) {
  Audio a;
  a.sample_rate = rate;
  a.samples.resize(n);
  for (size_t i = 0; i < n; ++i)
    a.samples[i] = static_cast<float>(amp * std::sin(2 * M_PI * freq * static_cast<double>(i) / rate));
  return a;
}

template <class F>
void require_error(F&& f, const std::string& path, const std::string& needle, bool format_error) {
  try {
    f();
    FAIL("no exception for " << path);
  } catch (const FormatError& e) {
    CHECK(format_error);
    CHECK(e.file() == path);
    CHECK_THAT(e.what(), Catch::Contains(path) && Catch::Contains(needle, Catch::CaseSensitive::No));
  } catch (const InputError& e) {
    CHECK_FALSE(format_error);
    CHECK(e.file() == path);
    CHECK_THAT(e.what(), Catch::Contains(path) && Catch::Contains(needle, Catch::CaseSensitive::No));
  }
}

}  // namespace

TEST_CASE("PCM16 mono wav from Python's wave decodes to int16/32768 exactly", "[io][audio]") {
  Audio a = read_audio(afix("mono16.wav"));
  CHECK(a.sample_rate == 22050);
  require_equal_samples(a.samples, load_npy(afix("mono16.npy")));
  CHECK(a.samples[0] == -1.0f);
  CHECK(a.samples[1] == 32767.0f / 32768.0f);
  AudioInfo info = audio_info(afix("mono16.wav"));
  CHECK(info.channels == 1);
  CHECK(info.sample_rate == 22050);
  CHECK(info.frames == 22050 / 4);
  CHECK_THAT(info.format, Catch::Contains("WAV") && Catch::Contains("16 bit PCM"));
}

TEST_CASE("stereo wav is mixed to the mean of its channels", "[io][audio]") {
  Audio a = read_audio(afix("stereo16.wav"));
  CHECK(a.sample_rate == 16000);
  CHECK(audio_info(afix("stereo16.wav")).channels == 2);
  require_equal_samples(a.samples, load_npy(afix("stereo16_mono.npy")));
  // Independent check from the per-channel values.
  std::vector<double> lr = load_npy(afix("stereo16_channels.npy"));
  REQUIRE(lr.size() == 2 * a.samples.size());
  for (size_t i = 0; i < a.samples.size(); i += 97) CHECK(a.samples[i] == static_cast<float>((lr[2 * i] + lr[2 * i + 1]) / 2));
}

TEST_CASE("8-bit, 24-bit and float32 wavs decode to numpy's values", "[io][audio]") {
  Audio a8 = read_audio(afix("pcm8.wav"));
  CHECK(a8.sample_rate == 8000);
  require_equal_samples(a8.samples, load_npy(afix("pcm8.npy")));
  Audio a24 = read_audio(afix("pcm24.wav"));
  CHECK(a24.sample_rate == 48000);
  require_equal_samples(a24.samples, load_npy(afix("pcm24.npy")));
  Audio af = read_audio(afix("float32.wav"));
  CHECK(af.sample_rate == 44100);
  require_equal_samples(af.samples, load_npy(afix("float32.npy")));
  CHECK_THAT(audio_info(afix("float32.wav")).format, Catch::Contains("32 bit float"));
}

TEST_CASE("int16_to_float scales by 1/32768", "[io][audio]") {
  std::vector<double> k = load_npy(afix("mono16_int16.npy"));
  std::vector<int16_t> raw(k.begin(), k.end());
  std::vector<float> f = int16_to_float(raw.data(), raw.size());
  require_equal_samples(f, load_npy(afix("mono16.npy")));
  const int16_t ext[] = {-32768, 32767, 16384, -1};
  std::vector<float> e = int16_to_float(ext, 4);
  CHECK(e[0] == -1.0f);
  CHECK(e[1] == 0.999969482421875f);
  CHECK(e[2] == 0.5f);
  CHECK(e[3] == -3.0517578125e-05f);
}

TEST_CASE("a truncated wav yields the frames present", "[io][audio]") {
  // Header claims 4000 frames, 1000 are in the file: documented as accepted (audio.hpp).
  Audio a = read_audio(afix("truncated.wav"));
  require_equal_samples(a.samples, load_npy(afix("truncated.npy")));
}

TEST_CASE("malformed audio files raise errors naming the file", "[io][audio]") {
  require_error([] { read_audio(afix("does_not_exist.wav")); }, afix("does_not_exist.wav"), "no such file", false);
  require_error([] { audio_info(afix("does_not_exist.wav")); }, afix("does_not_exist.wav"), "no such file", false);
  require_error([] { read_audio(afix("")); }, afix(""), "not a regular file", false);
  require_error([] { read_audio(afix("garbage.wav")); }, afix("garbage.wav"), "not audio libsndfile can read", true);
  require_error([] { read_audio(afix("empty.wav")); }, afix("empty.wav"), "empty file", true);
  require_error([] { audio_info(afix("empty.wav")); }, afix("empty.wav"), "empty file", true);
  // libsndfile itself refuses a 65535-channel header (or we do): either way a FormatError.
  require_error([] { read_audio(afix("channels65535.wav")); }, afix("channels65535.wav"), "channels", true);
  require_error([] { read_audio(afix("noframes.wav")); }, afix("noframes.wav"), "no audio frames", true);
  CHECK(audio_info(afix("noframes.wav")).frames == 0);
}

TEST_CASE("resampling 22050 -> 16000 keeps a 440 Hz sine", "[io][audio]") {
  const size_t n = 22050 + 1234;
  Audio in = make_sine(22050, n, 440.0, 0.5);
  Audio out = resample(in, 16000);
  CHECK(out.sample_rate == 16000);
  const double want_len = std::round(static_cast<double>(n) * 16000.0 / 22050.0);
  CHECK(std::abs(static_cast<double>(out.samples.size()) - want_len) <= 1.0);
  // 0.5 s in the middle = exactly 220 periods of 440 Hz at 16 kHz.
  const size_t begin = 2000, len = 8000;
  REQUIRE(out.samples.size() >= begin + len);
  double a440 = sine_amplitude_at(out.samples, 16000, 440.0, begin, len);
  CHECK(std::abs(a440 - 0.5) < 0.005);
  CHECK(sine_amplitude_at(out.samples, 16000, 420.0, begin, len) < 0.01);
  CHECK(sine_amplitude_at(out.samples, 16000, 460.0, begin, len) < 0.01);
  // Sign changes: 2 per period → 440 per 0.5 s.
  int crossings = 0;
  for (size_t i = begin + 1; i < begin + len; ++i)
    if ((out.samples[i - 1] < 0) != (out.samples[i] < 0)) ++crossings;
  CHECK(std::abs(crossings - 440) <= 1);
  // The resampler is delay-compensated: the output is the same continuous sine.
  Audio ideal = make_sine(16000, out.samples.size(), 440.0, 0.5);
  double worst = 0;
  for (size_t i = 200; i + 200 < out.samples.size(); ++i)
    worst = std::max(worst, std::abs(static_cast<double>(out.samples[i]) - ideal.samples[i]));
  CHECK(worst < 2e-3);
}

TEST_CASE("resampling a long input crosses block boundaries without glitches", "[io][audio]") {
  const size_t n = 44100 * 3 + 17;  // several of the resampler's 32768-sample blocks
  Audio in = make_sine(44100, n, 440.0, 0.8);
  Audio out = resample(in, 16000);
  CHECK(static_cast<double>(out.samples.size()) == std::round(static_cast<double>(n) * 16000.0 / 44100.0));
  Audio ideal = make_sine(16000, out.samples.size(), 440.0, 0.8);
  double worst = 0;
  for (size_t i = 200; i + 200 < out.samples.size(); ++i)
    worst = std::max(worst, std::abs(static_cast<double>(out.samples[i]) - ideal.samples[i]));
  CHECK(worst < 2e-3);
  // Upsampling too.
  Audio up = resample(make_sine(16000, 16000, 440.0, 0.5), 48000);
  CHECK(up.samples.size() == 48000);
  CHECK(std::abs(sine_amplitude_at(up.samples, 48000, 440.0, 6000, 24000) - 0.5) < 0.005);
}

TEST_CASE("resampling to the same rate is an exact copy, bad rates are errors", "[io][audio]") {
  Audio in = read_audio(afix("mono16.wav"));
  Audio same = resample(in, in.sample_rate);
  CHECK(same.sample_rate == in.sample_rate);
  CHECK(same.samples == in.samples);
  CHECK_THROWS_AS(resample(in, 0), InputError);
  CHECK_THROWS_AS(resample(in, in.sample_rate * 1000), InputError);
  Audio bad;
  CHECK_THROWS_AS(resample(bad, 16000), InputError);
  Audio empty;
  empty.sample_rate = 22050;
  CHECK(resample(empty, 16000).samples.empty());
}

TEST_CASE("write_wav_pcm16 is read back by Python's wave module", "[io][audio]") {
  test::ScratchDir dir("audio");
  Audio a;
  a.sample_rate = 16000;
  // Hand-worked expectations: round(x · 32768) clipped to int16.
  a.samples = {0.0f, 0.5f, -0.5f, 0.3f, -0.3f, 1.0f, -1.0f, 1.5f, -2.0f, 3.0f / 32768.0f, 0.99999f};
  const std::vector<int> want = {0, 16384, -16384, 9830, -9830, 32767, -32768, 32767, -32768, 3, 32767};
  std::string path = dir / "out.wav";
  write_wav_pcm16(path, a);
  std::string py = std::string(LIPBENCH_PYTHON) +
                   " -c \"import wave,struct,sys; w=wave.open(sys.argv[1]); n=w.getnframes(); "
                   "print(w.getnchannels(), w.getsampwidth(), w.getframerate(), n); "
                   "print(*struct.unpack('<%dh' % n, w.readframes(n)))\" " + path;
  test::RunResult r = test::run(py);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  std::istringstream s(r.out);
  int ch = 0, width = 0, rate = 0, frames = 0;
  s >> ch >> width >> rate >> frames;
  CHECK(ch == 1);
  CHECK(width == 2);
  CHECK(rate == 16000);
  REQUIRE(frames == static_cast<int>(want.size()));
  for (size_t i = 0; i < want.size(); ++i) {
    int v = 0;
    s >> v;
    INFO("sample " << i);
    CHECK(v == want[i]);
  }
  // No temporary file is left beside the output.
  int files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir.path)) { (void)e; ++files; }
  CHECK(files == 1);
  // A PCM16 file read and written again is bit-identical in its samples.
  Audio in = read_audio(afix("mono16.wav"));
  write_wav_pcm16(dir / "copy.wav", in);
  CHECK(read_audio(dir / "copy.wav").samples == in.samples);
}

TEST_CASE("write_wav_float round-trips exactly and is IEEE float for Python", "[io][audio]") {
  test::ScratchDir dir("audiof");
  Audio a = make_sine(22050, 1000, 440.0, 0.7);
  a.samples[3] = 1.75f;  // float wav is not clipped
  std::string path = dir / "f.wav";
  write_wav_float(path, a);
  Audio b = read_audio(path);
  CHECK(b.sample_rate == 22050);
  CHECK(b.samples == a.samples);
  // Python's wave refuses non-PCM; check the format tag (3 = IEEE float) by hand.
  std::string py = std::string(LIPBENCH_PYTHON) +
                   " -c \"import struct,sys; d=open(sys.argv[1],'rb').read(); i=d.find(b'fmt '); "
                   "print(*struct.unpack('<HHIIHH', d[i+8:i+24]))\" " + path;
  test::RunResult r = test::run(py);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out == "3 1 22050 88200 4 32\n");
}

TEST_CASE("writes fail cleanly", "[io][audio]") {
  test::ScratchDir dir("audiow");
  Audio a = make_sine(16000, 10, 440.0, 0.5);
  CHECK_THROWS_AS(write_wav_pcm16(dir / "missing_dir/x.wav", a), IOError);
  a.samples[2] = std::nanf("");
  CHECK_THROWS_AS(write_wav_pcm16(dir / "nan.wav", a), InputError);
  CHECK_FALSE(std::filesystem::exists(dir / "nan.wav"));
  Audio norate;
  norate.samples = {0.0f};
  CHECK_THROWS_AS(write_wav_float(dir / "r.wav", norate), InputError);
}

}  // namespace LIPBENCH_UNITY_ID
