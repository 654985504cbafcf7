#include "io/audio.hpp"

#include <samplerate.h>
#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <system_error>

#include "core/atomic_file.hpp"
#include "core/error.hpp"

namespace lipbench::io {
namespace {

namespace fs = std::filesystem;

struct SndfileCloser {
  void operator()(SNDFILE* f) const noexcept { sf_close(f); }
};
using SndfilePtr = std::unique_ptr<SNDFILE, SndfileCloser>;

struct SrcDeleter {
  void operator()(SRC_STATE* s) const noexcept { src_delete(s); }
};

/// Checks that `path` is an existing, non-empty regular file; returns its size.
uintmax_t check_input_file(const std::string& path) {
  std::error_code ec;
  fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw NotFoundError(path, "no such file");
  if (!fs::is_regular_file(st)) throw InputError(path, "not a regular file");
  uintmax_t size = fs::file_size(path, ec);
  if (ec) throw InputError(path, "cannot read: " + ec.message());
  if (size == 0) throw FormatError(path, "empty file (0 bytes), not audio");
  return size;
}

std::string format_name(int format) {
  auto name = [](int value) -> std::string {
    SF_FORMAT_INFO fi{};
    fi.format = value;
    if (sf_command(nullptr, SFC_GET_FORMAT_INFO, &fi, sizeof fi) != 0 || fi.name == nullptr) return "unknown";
    return fi.name;
  };
  return name(format & SF_FORMAT_TYPEMASK) + ", " + name(format & SF_FORMAT_SUBMASK);
}

/// Opens for reading and validates the header. `info` receives libsndfile's view of the file.
SndfilePtr open_for_read(const std::string& path, SF_INFO& info) {
  check_input_file(path);
  info = SF_INFO{};
  SNDFILE* f = sf_open(path.c_str(), SFM_READ, &info);
  if (f == nullptr)
    throw FormatError(path, std::string("not audio libsndfile can read: ") + sf_strerror(nullptr));
  SndfilePtr file(f);
  if (info.channels < 1 || info.channels > kMaxAudioChannels)
    throw FormatError(path, "absurd channel count " + std::to_string(info.channels) + " (expected 1.." +
                                std::to_string(kMaxAudioChannels) + ")");
  if (info.samplerate <= 0)
    throw FormatError(path, "invalid sample rate " + std::to_string(info.samplerate));
  if (info.frames < 0) throw FormatError(path, "invalid frame count " + std::to_string(info.frames));
  return file;
}

void check_writable(const std::string& path, const Audio& a) {
  if (a.sample_rate <= 0) throw InputError(path, "cannot write audio with sample rate " + std::to_string(a.sample_rate));
  for (size_t i = 0; i < a.samples.size(); ++i)
    if (std::isnan(a.samples[i])) throw InputError(path, "sample " + std::to_string(i) + " is NaN");
}

/// Writes mono audio through libsndfile into an AtomicFile; `write_block(file, offset, count)`
/// writes `count` samples starting at `offset` and returns the number written.
template <class WriteBlock>
void write_wav(const std::string& path, const Audio& a, int subtype, WriteBlock write_block) {
  check_writable(path, a);
  AtomicFile out(path);
  SF_INFO info{};
  info.samplerate = a.sample_rate;
  info.channels = 1;
  info.format = SF_FORMAT_WAV | subtype;
  SNDFILE* f = sf_open(out.temp_path().c_str(), SFM_WRITE, &info);
  if (f == nullptr) throw IOError(path, std::string("cannot create: ") + sf_strerror(nullptr));
  SndfilePtr file(f);
  constexpr size_t kBlock = size_t{1} << 16;
  for (size_t off = 0; off < a.samples.size(); off += kBlock) {
    size_t count = std::min(kBlock, a.samples.size() - off);
    sf_count_t w = write_block(file.get(), off, count);
    if (w != static_cast<sf_count_t>(count))
      throw IOError(path, std::string("cannot write: ") + sf_strerror(file.get()));
  }
  int rc = sf_close(file.release());
  if (rc != 0) throw IOError(path, std::string("cannot write: ") + sf_error_number(rc));
  out.commit();
}

}  // namespace

AudioInfo audio_info(const std::string& path) {
  SF_INFO info;
  SndfilePtr file = open_for_read(path, info);
  AudioInfo r;
  r.sample_rate = info.samplerate;
  r.channels = info.channels;
  r.frames = static_cast<int64_t>(info.frames);
  r.format = format_name(info.format);
  return r;
}

Audio read_audio(const std::string& path) {
  SF_INFO info;
  SndfilePtr file = open_for_read(path, info);
  if (info.frames == 0) throw FormatError(path, "contains no audio frames");
  const auto channels = static_cast<size_t>(info.channels);
  Audio a;
  a.sample_rate = info.samplerate;
  // The frame count comes from the header; grow with what is actually decoded and reserve at most
  // what the file size allows for uncompressed data, so a lying header cannot force an allocation.
  std::error_code ec;
  const uintmax_t size = fs::file_size(path, ec);
  a.samples.reserve(static_cast<size_t>(std::min<uintmax_t>(static_cast<uintmax_t>(info.frames), ec ? 0 : size)));
  constexpr size_t kBlockFrames = 16384;
  std::vector<float> block(kBlockFrames * channels);
  for (;;) {
    sf_count_t got = sf_readf_float(file.get(), block.data(), static_cast<sf_count_t>(kBlockFrames));
    if (got < 0) throw FormatError(path, std::string("cannot decode: ") + sf_strerror(file.get()));
    if (got == 0) break;
    const auto frames = static_cast<size_t>(got);
    if (channels == 1) {
      a.samples.insert(a.samples.end(), block.begin(), block.begin() + static_cast<std::ptrdiff_t>(frames));
    } else {
      for (size_t i = 0; i < frames; ++i) {
        double sum = 0.0;
        for (size_t c = 0; c < channels; ++c) sum += block[i * channels + c];
        a.samples.push_back(static_cast<float>(sum / static_cast<double>(channels)));
      }
    }
  }
  if (sf_error(file.get()) != SF_ERR_NO_ERROR)
    throw FormatError(path, std::string("cannot decode: ") + sf_strerror(file.get()));
  if (a.samples.empty()) throw FormatError(path, "contains no audio frames");
  return a;
}

std::vector<float> resample_samples(const std::vector<float>& samples, int from, int to) {
  if (from == to) return samples;
  Audio a;
  a.samples = samples;
  a.sample_rate = from;
  return resample(a, to).samples;
}

Audio resample(const Audio& in, int rate) {
  if (in.sample_rate <= 0 || rate <= 0)
    throw InputError(InputName("audio"), "cannot resample from " + std::to_string(in.sample_rate) + " Hz to " +
                                             std::to_string(rate) + " Hz: rates must be positive");
  if (rate == in.sample_rate) return in;
  const double ratio = static_cast<double>(rate) / static_cast<double>(in.sample_rate);
  if (!src_is_valid_ratio(ratio))
    throw InputError(InputName("audio"), "cannot resample from " + std::to_string(in.sample_rate) + " Hz to " +
                                             std::to_string(rate) + " Hz: ratio outside libsamplerate's [1/256, 256]");
  Audio out;
  out.sample_rate = rate;
  const size_t n = in.samples.size();
  const auto target = static_cast<size_t>(std::llround(static_cast<double>(n) * ratio));
  if (n == 0) return out;

  int err = 0;
  std::unique_ptr<SRC_STATE, SrcDeleter> state(src_new(SRC_SINC_BEST_QUALITY, 1, &err));
  if (!state) throw InputError(InputName("audio"), std::string("libsamplerate: ") + src_strerror(err));
  out.samples.reserve(target + 16);

  constexpr size_t kBlock = 1 << 15;
  std::vector<float> buf(static_cast<size_t>(std::ceil(static_cast<double>(kBlock) * ratio)) + 64);
  size_t pos = 0;
  for (;;) {
    SRC_DATA d{};
    const size_t left = n - pos;
    const size_t take = std::min(kBlock, left);
    d.data_in = in.samples.data() + pos;
    d.input_frames = static_cast<long>(take);
    d.data_out = buf.data();
    d.output_frames = static_cast<long>(buf.size());
    d.end_of_input = (take == left) ? 1 : 0;
    d.src_ratio = ratio;
    if (int e = src_process(state.get(), &d); e != 0)
      throw InputError(InputName("audio"), std::string("libsamplerate: ") + src_strerror(e));
    if (!d.end_of_input && d.input_frames_used == 0 && d.output_frames_gen == 0)
      throw InputError(InputName("audio"), "libsamplerate made no progress");  // cannot happen with this buffer size
    pos += static_cast<size_t>(d.input_frames_used);
    out.samples.insert(out.samples.end(), buf.begin(), buf.begin() + d.output_frames_gen);
    // After the last input the converter flushes its filter tail; it is done when it makes no more.
    if (d.end_of_input && pos == n && d.output_frames_gen == 0) break;
    if (out.samples.size() > target + 4096) break;  // defensive: never loop forever
  }
  // libsamplerate's total can differ from n·ratio by a sample or two; fix the length so that
  // consumers can rely on it (the last sample is the filter's tail, padding is silence).
  out.samples.resize(target, 0.0f);
  return out;
}

std::vector<float> int16_to_float(const int16_t* p, size_t n) {
  std::vector<float> r(n);
  for (size_t i = 0; i < n; ++i) r[i] = static_cast<float>(p[i]) * (1.0f / 32768.0f);
  return r;
}

void write_wav_pcm16(const std::string& path, const Audio& a) {
  std::vector<short> block;
  write_wav(path, a, SF_FORMAT_PCM_16, [&](SNDFILE* f, size_t off, size_t count) {
    block.resize(count);
    for (size_t i = 0; i < count; ++i) {
      double v = std::nearbyint(static_cast<double>(a.samples[off + i]) * 32768.0);
      block[i] = static_cast<short>(std::clamp(v, -32768.0, 32767.0));
    }
    return sf_write_short(f, block.data(), static_cast<sf_count_t>(count));
  });
}

void write_wav_float(const std::string& path, const Audio& a) {
  write_wav(path, a, SF_FORMAT_FLOAT, [&](SNDFILE* f, size_t off, size_t count) {
    return sf_write_float(f, a.samples.data() + off, static_cast<sf_count_t>(count));
  });
}

}  // namespace lipbench::io
