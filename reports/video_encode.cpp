// The FFmpeg half of the video (video_encode.hpp), built into the rendering plugin.
#include "reports/video_encode.hpp"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/channel_layout.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/error.hpp"

namespace lipbench::reports::detail {
namespace {

std::string av_message(int err) {
  char buf[256];
  if (av_strerror(err, buf, sizeof buf) < 0) return "FFmpeg error " + std::to_string(err);
  return buf;
}

}  // namespace

struct VideoEncoder::State {
  std::string file;
  AVFormatContext* fmt = nullptr;
  AVCodecContext* venc = nullptr;
  AVCodecContext* aenc = nullptr;
  AVStream* vst = nullptr;
  AVStream* ast = nullptr;
  AVFrame* vframe = nullptr;
  AVFrame* aframe = nullptr;
  AVPacket* pkt = nullptr;
  SwsContext* sws = nullptr;
  AVRational fps{30, 1};
  int width = 0, height = 0;
  bool header = false, finished = false;
  int64_t next_pts = 0;
  // audio
  std::vector<float> samples;  ///< cut to the video's length
  size_t audio_pos = 0;        ///< next sample to encode
  int sample_rate = 0;
  int frame_size = 0;

  ~State() {
    sws_freeContext(sws);
    av_frame_free(&vframe);
    av_frame_free(&aframe);
    av_packet_free(&pkt);
    avcodec_free_context(&venc);
    avcodec_free_context(&aenc);
    if (fmt) {
      if (fmt->pb) avio_closep(&fmt->pb);
      avformat_free_context(fmt);
    }
  }

  [[noreturn]] void fail(const std::string& what, int err) const {
    throw IOError(file, what + ": " + av_message(err));
  }

  void write_header() {
    if (header) return;
    const int rc = avformat_write_header(fmt, nullptr);
    if (rc < 0) fail("cannot write the video header", rc);
    header = true;
  }

  /// Sends `frame` (nullptr: flush) to `enc` and writes every packet it gives back into `st`.
  void encode(AVCodecContext* enc, AVStream* st, AVFrame* frame) {
    int rc = avcodec_send_frame(enc, frame);
    if (rc < 0) fail("cannot encode", rc);
    for (;;) {
      rc = avcodec_receive_packet(enc, pkt);
      if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) return;
      if (rc < 0) fail("cannot encode", rc);
      av_packet_rescale_ts(pkt, enc->time_base, st->time_base);
      pkt->stream_index = st->index;
      rc = av_interleaved_write_frame(fmt, pkt);  // takes the packet's reference
      if (rc < 0) fail("cannot write", rc);
    }
  }

  /// Encodes the audio up to sample `until` (whole encoder frames only unless `last`).
  void audio_until(size_t until, bool last) {
    if (!aenc) return;
    until = std::min(until, samples.size());
    while (audio_pos < until) {
      const size_t left = until - audio_pos;
      const size_t fs = static_cast<size_t>(frame_size);
      if (left < fs && !last) return;
      const size_t n = std::min(left, fs);
      int rc = av_frame_make_writable(aframe);
      if (rc < 0) fail("cannot encode the audio", rc);
      const bool small_last = (aenc->codec->capabilities & AV_CODEC_CAP_SMALL_LAST_FRAME) != 0 ||
                              (aenc->codec->capabilities & AV_CODEC_CAP_VARIABLE_FRAME_SIZE) != 0;
      aframe->nb_samples = static_cast<int>(small_last ? n : fs);
      const size_t count = static_cast<size_t>(aframe->nb_samples);
      if (aenc->sample_fmt == AV_SAMPLE_FMT_FLTP || aenc->sample_fmt == AV_SAMPLE_FMT_FLT) {
        auto* dst = reinterpret_cast<float*>(aframe->data[0]);
        for (size_t i = 0; i < count; ++i) dst[i] = i < n ? samples[audio_pos + i] : 0.0f;
      } else {  // S16
        auto* dst = reinterpret_cast<int16_t*>(aframe->data[0]);
        for (size_t i = 0; i < count; ++i) {
          const float x = i < n ? std::clamp(samples[audio_pos + i], -1.0f, 1.0f) : 0.0f;
          dst[i] = static_cast<int16_t>(std::lround(x * 32767.0f));
        }
      }
      aframe->pts = static_cast<int64_t>(audio_pos);
      encode(aenc, ast, aframe);
      audio_pos += n;
    }
  }
};

VideoEncoder::VideoEncoder() : s_(std::make_unique<State>()) {}
VideoEncoder::~VideoEncoder() = default;

double VideoEncoder::audio_seconds() const noexcept {
  return s_->aenc && s_->sample_rate > 0 ? static_cast<double>(s_->audio_pos) / s_->sample_rate : 0.0;
}

std::string VideoEncoder::open(const std::string& file, const std::vector<std::string>& codecs, int width, int height,
                               double fps) {
  State& s = *s_;
  s.file = file;
  s.width = width;
  s.height = height;
  s.fps = av_d2q(fps, 65535);  // MPEG-4 Part 2 takes time bases up to 1/65535
  av_log_set_level(AV_LOG_QUIET);  // failures come back as error codes and become lipbench's one line
  int rc = avformat_alloc_output_context2(&s.fmt, nullptr, nullptr, file.c_str());
  if (rc < 0 || !s.fmt) s.fail("no container for this file name", rc < 0 ? rc : AVERROR_MUXER_NOT_FOUND);

  std::string used;
  AVPixelFormat pix = AV_PIX_FMT_YUV420P;
  for (const std::string& c : codecs) {
    const AVCodec* codec = nullptr;
    pix = AV_PIX_FMT_YUV420P;
    if (c == "avc1") {
      codec = avcodec_find_encoder_by_name("libx264");
    } else if (c == "mp4v") {
      codec = avcodec_find_encoder(AV_CODEC_ID_MPEG4);
    } else if (c == "MJPG") {
      codec = avcodec_find_encoder(AV_CODEC_ID_MJPEG);
      pix = AV_PIX_FMT_YUVJ420P;  // full-range JPEG
    }
    if (!codec) continue;
    AVCodecContext* ctx = avcodec_alloc_context3(codec);
    if (!ctx) continue;
    ctx->width = width;
    ctx->height = height;
    ctx->pix_fmt = pix;
    ctx->time_base = av_inv_q(s.fps);
    ctx->framerate = s.fps;
    ctx->gop_size = std::max(1, static_cast<int>(std::lround(fps)));  // a key frame every second: seeking
    ctx->max_b_frames = c == "avc1" ? 2 : 0;
    if (c == "avc1") {
      av_opt_set(ctx->priv_data, "preset", "veryfast", 0);
      av_opt_set(ctx->priv_data, "crf", "20", 0);
    } else {  // constant quality: qscale 3 (of 1 best .. 31)
      ctx->flags |= AV_CODEC_FLAG_QSCALE;
      ctx->global_quality = FF_QP2LAMBDA * 3;
    }
    if (s.fmt->oformat->flags & AVFMT_GLOBALHEADER) ctx->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    if (avcodec_open2(ctx, codec, nullptr) < 0) {
      avcodec_free_context(&ctx);
      continue;
    }
    s.venc = ctx;
    used = c;
    break;
  }
  if (used.empty()) return "";

  s.vst = avformat_new_stream(s.fmt, nullptr);
  if (!s.vst) s.fail("cannot add the video stream", AVERROR(ENOMEM));
  rc = avcodec_parameters_from_context(s.vst->codecpar, s.venc);
  if (rc < 0) s.fail("cannot add the video stream", rc);
  s.vst->time_base = s.venc->time_base;
  s.vst->avg_frame_rate = s.fps;
  s.vframe = av_frame_alloc();
  s.pkt = av_packet_alloc();
  if (!s.vframe || !s.pkt) s.fail("cannot allocate a frame", AVERROR(ENOMEM));
  s.vframe->format = pix;
  s.vframe->width = width;
  s.vframe->height = height;
  rc = av_frame_get_buffer(s.vframe, 0);
  if (rc < 0) s.fail("cannot allocate a frame", rc);
  s.sws = sws_getContext(width, height, AV_PIX_FMT_RGB24, width, height, pix, SWS_POINT, nullptr, nullptr, nullptr);
  if (!s.sws) s.fail("cannot convert RGB to YUV", AVERROR(EINVAL));
  if (!(s.fmt->oformat->flags & AVFMT_NOFILE)) {
    rc = avio_open(&s.fmt->pb, file.c_str(), AVIO_FLAG_WRITE);
    if (rc < 0) s.fail("cannot create", rc);
  }
  return used;
}

std::string VideoEncoder::set_audio(const float* samples, size_t n, int sample_rate, double max_seconds) {
  State& s = *s_;
  if (n == 0 || sample_rate <= 0) return "no audio";
  const bool avi = std::strcmp(s.fmt->oformat->name, "avi") == 0;
  const AVCodec* codec = avcodec_find_encoder(avi ? AV_CODEC_ID_PCM_S16LE : AV_CODEC_ID_AAC);
  if (!codec) return std::string("this FFmpeg has no ") + (avi ? "16-bit PCM" : "AAC") + " encoder";
  AVCodecContext* ctx = avcodec_alloc_context3(codec);
  if (!ctx) return "cannot allocate the audio encoder";
  ctx->sample_fmt = avi ? AV_SAMPLE_FMT_S16 : AV_SAMPLE_FMT_FLTP;
  ctx->sample_rate = sample_rate;
  av_channel_layout_default(&ctx->ch_layout, 1);
  ctx->bit_rate = avi ? 0 : 96000;
  ctx->time_base = AVRational{1, sample_rate};
  if (s.fmt->oformat->flags & AVFMT_GLOBALHEADER) ctx->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  const int rc = avcodec_open2(ctx, codec, nullptr);
  if (rc < 0) {
    avcodec_free_context(&ctx);
    return std::string("the ") + (avi ? "PCM" : "AAC") + " encoder does not take " + std::to_string(sample_rate) +
           " Hz mono (" + av_message(rc) + ")";
  }
  s.ast = avformat_new_stream(s.fmt, nullptr);
  if (!s.ast || avcodec_parameters_from_context(s.ast->codecpar, ctx) < 0) {
    avcodec_free_context(&ctx);
    return "cannot add the audio stream";
  }
  s.ast->time_base = ctx->time_base;
  s.aenc = ctx;
  s.sample_rate = sample_rate;
  s.frame_size = ctx->frame_size > 0 ? ctx->frame_size : 1024;
  const auto keep = std::min<size_t>(n, static_cast<size_t>(std::llround(std::max(0.0, max_seconds) * sample_rate)));
  s.samples.assign(samples, samples + keep);
  s.aframe = av_frame_alloc();
  if (!s.aframe) s.fail("cannot allocate a frame", AVERROR(ENOMEM));
  s.aframe->format = ctx->sample_fmt;
  s.aframe->sample_rate = sample_rate;
  av_channel_layout_copy(&s.aframe->ch_layout, &ctx->ch_layout);
  s.aframe->nb_samples = s.frame_size;
  const int brc = av_frame_get_buffer(s.aframe, 0);
  if (brc < 0) s.fail("cannot allocate a frame", brc);
  return "";
}

void VideoEncoder::add_frame(const unsigned char* rgb) {
  State& s = *s_;
  s.write_header();
  int rc = av_frame_make_writable(s.vframe);
  if (rc < 0) s.fail("cannot encode", rc);
  // Rows bottom-up: start at the last row with a negative stride, so that swscale flips them.
  const int stride = 3 * s.width;
  const uint8_t* src[1] = {rgb + static_cast<size_t>(s.height - 1) * static_cast<size_t>(stride)};
  const int src_stride[1] = {-stride};
  sws_scale(s.sws, src, src_stride, 0, s.height, s.vframe->data, s.vframe->linesize);
  s.vframe->pts = s.next_pts++;
  s.encode(s.venc, s.vst, s.vframe);
  // the audio up to this frame's end
  if (s.aenc) {
    const double t_end = static_cast<double>(s.next_pts) * av_q2d(s.venc->time_base);
    s.audio_until(static_cast<size_t>(std::llround(t_end * s.sample_rate)), false);
  }
}

void VideoEncoder::finish() {
  State& s = *s_;
  s.write_header();
  s.audio_until(s.samples.size(), true);
  s.encode(s.venc, s.vst, nullptr);
  if (s.aenc) s.encode(s.aenc, s.ast, nullptr);
  int rc = av_write_trailer(s.fmt);
  if (rc < 0) s.fail("cannot finish the video", rc);
  if (s.fmt->pb) {
    rc = avio_closep(&s.fmt->pb);
    if (rc < 0) s.fail("cannot write", rc);
  }
  s.finished = true;
}

}  // namespace lipbench::reports::detail
