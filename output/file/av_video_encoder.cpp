// The loadable module facet_output_media: VideoWriter's encoder on FFmpeg's libavformat,
// libavcodec and libswscale, and write_png() on OpenCV's imgcodecs (media_module.h). Kept out of
// facet_output so that facetd loads libav (~130 libraries with its closure) only when a sink
// writes a video or PNGs. The contract is facet/output/video_writer.h's.

#include "media_module.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <cmath>
#include <cstring>

namespace facet::output {

namespace {

// An FFmpeg error as an errno-style Error naming the file and the step.
Error av_error(int ret, const std::string& path, const char* step) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(ret, buf, sizeof buf);
  int code = ret < 0 && -ret < 4096 ? -ret : EIO;  // AVERROR(e) is -e for errno values
  return Error(code, "video '" + path + "': " + step + ": " + buf);
}

struct AvEncoder final : media::VideoEncoder {
  ~AvEncoder() override { (void)close(); }
  Result<void> open(const std::string& path, int width, int height, double fps) override;
  Result<void> write(const uint8_t* bgr, int width, int height, int stride) override;
  Result<void> close() override;
  bool is_open() const override { return fmt != nullptr; }
  int64_t frames() const override { return next_pts; }

  std::string path;
  AVFormatContext* fmt = nullptr;
  AVCodecContext* enc = nullptr;
  AVStream* stream = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* sws = nullptr;
  int width = 0, height = 0;  // the encoded (even) size
  int src_w = 0, src_h = 0;   // the size `sws` was made for
  int64_t next_pts = 0;
  bool header_written = false;

  // Sends `f` (nullptr drains) and writes every packet the encoder returns.
  Result<void> encode(AVFrame* f) {
    int ret = avcodec_send_frame(enc, f);
    if (ret < 0) return unexpected<Error>(av_error(ret, path, "encode"));
    for (;;) {
      ret = avcodec_receive_packet(enc, packet);
      if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF) return {};
      if (ret < 0) return unexpected<Error>(av_error(ret, path, "encode"));
      av_packet_rescale_ts(packet, enc->time_base, stream->time_base);
      packet->stream_index = stream->index;
      ret = av_interleaved_write_frame(fmt, packet);  // takes the packet's data
      if (ret >= 0 && fmt->pb && fmt->pb->error < 0) ret = fmt->pb->error;
      if (ret < 0) return unexpected<Error>(av_error(ret, path, "write"));
    }
  }

  void free_all() {
    sws_freeContext(sws);
    sws = nullptr;
    av_frame_free(&frame);
    av_packet_free(&packet);
    avcodec_free_context(&enc);
    if (fmt) {
      if (fmt->pb) avio_closep(&fmt->pb);
      avformat_free_context(fmt);
      fmt = nullptr;
    }
    stream = nullptr;
    header_written = false;
  }
};

Result<void> AvEncoder::open(const std::string& path, int width, int height, double fps) {
  if (is_open()) return fail(EBUSY, "video '" + path + "': the writer is already open");
  const media::VideoKind kind = media::video_kind(path);
  if (kind == media::VideoKind::kNone) return fail(EINVAL, "video '" + path + "': unsupported extension");
  if (width < 1 || height < 1 || width > 16384 || height > 16384) {
    return fail(EINVAL, "video '" + path + "': frame size " + std::to_string(width) + "x" + std::to_string(height) +
                            " is outside 1-16384");
  }
  if (!(fps > 0) || !std::isfinite(fps)) return fail(EINVAL, "video '" + path + "': fps must be > 0");
  AvEncoder& m = *this;
  m.path = path;
  m.width = width + (width & 1);
  m.height = height + (height & 1);
  m.next_pts = 0;
  auto failed = [&](const Error& e) {
    m.free_all();
    return unexpected<Error>(e);
  };

  const char* muxer = kind == media::VideoKind::kMp4 ? "mp4" : kind == media::VideoKind::kMkv ? "matroska" : "avi";
  int ret = avformat_alloc_output_context2(&m.fmt, nullptr, muxer, path.c_str());
  if (ret < 0 || !m.fmt) return failed(av_error(ret, path, "muxer"));
  const AVCodecID codec_id = kind == media::VideoKind::kAvi ? AV_CODEC_ID_MJPEG : AV_CODEC_ID_MPEG4;
  const AVCodec* codec = avcodec_find_encoder(codec_id);
  if (!codec) return failed(Error(ENOSYS, "video '" + path + "': this FFmpeg has no encoder for it"));
  m.stream = avformat_new_stream(m.fmt, nullptr);
  m.enc = avcodec_alloc_context3(codec);
  m.frame = av_frame_alloc();
  m.packet = av_packet_alloc();
  if (!m.stream || !m.enc || !m.frame || !m.packet) return failed(Error(ENOMEM, "video '" + path + "': out of memory"));

  const AVRational rate = av_d2q(fps, 100000);
  m.enc->width = m.width;
  m.enc->height = m.height;
  m.enc->time_base = av_inv_q(rate);
  m.enc->framerate = rate;
  m.enc->pix_fmt = kind == media::VideoKind::kAvi ? AV_PIX_FMT_YUVJ420P : AV_PIX_FMT_YUV420P;
  m.enc->gop_size = std::max(1, int(std::lround(fps)));  // a keyframe (an MP4 fragment) a second
  m.enc->max_b_frames = 0;
  m.enc->flags |= AV_CODEC_FLAG_QSCALE;
  m.enc->global_quality = FF_QP2LAMBDA * 3;
  if (m.fmt->oformat->flags & AVFMT_GLOBALHEADER) m.enc->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  ret = avcodec_open2(m.enc, codec, nullptr);
  if (ret < 0) return failed(av_error(ret, path, "open encoder"));
  ret = avcodec_parameters_from_context(m.stream->codecpar, m.enc);
  if (ret < 0) return failed(av_error(ret, path, "stream parameters"));
  m.stream->time_base = m.enc->time_base;
  m.stream->avg_frame_rate = rate;
  m.stream->r_frame_rate = rate;

  m.frame->format = m.enc->pix_fmt;
  m.frame->width = m.width;
  m.frame->height = m.height;
  ret = av_frame_get_buffer(m.frame, 0);
  if (ret < 0) return failed(av_error(ret, path, "frame buffer"));

  ret = avio_open(&m.fmt->pb, path.c_str(), AVIO_FLAG_WRITE);
  if (ret < 0) return failed(av_error(ret, path, "create"));
  m.fmt->flags |= AVFMT_FLAG_FLUSH_PACKETS;
  AVDictionary* opts = nullptr;
  if (kind == media::VideoKind::kMp4) av_dict_set(&opts, "movflags", "frag_keyframe+empty_moov+default_base_moof", 0);
  av_dict_set(&opts, "flush_packets", "1", 0);
  ret = avformat_write_header(m.fmt, &opts);
  av_dict_free(&opts);
  if (ret >= 0) {
    avio_flush(m.fmt->pb);
    if (m.fmt->pb->error < 0) ret = m.fmt->pb->error;
  }
  if (ret < 0) return failed(av_error(ret, path, "write header"));
  m.header_written = true;
  return {};
}

Result<void> AvEncoder::write(const uint8_t* bgr, int width, int height, int stride) {
  AvEncoder& m = *this;
  if (!is_open()) return fail(EBADF, "video: write before open");
  if (!bgr || width < 1 || height < 1 || stride < width * 3) {
    return fail(EINVAL, "video '" + m.path + "': bad frame (" + std::to_string(width) + "x" + std::to_string(height) +
                            ", stride " + std::to_string(stride) + ")");
  }
  if (!m.sws || m.src_w != width || m.src_h != height) {
    m.sws = sws_getCachedContext(m.sws, width, height, AV_PIX_FMT_BGR24, m.width, m.height,
                                 AVPixelFormat(m.enc->pix_fmt), SWS_BILINEAR, nullptr, nullptr, nullptr);
    if (!m.sws) return fail(ENOMEM, "video '" + m.path + "': no scaler for " + std::to_string(width) + "x" +
                                        std::to_string(height));
    m.src_w = width;
    m.src_h = height;
  }
  int ret = av_frame_make_writable(m.frame);
  if (ret < 0) return unexpected<Error>(av_error(ret, m.path, "frame buffer"));
  const uint8_t* src[1] = {bgr};
  const int src_stride[1] = {stride};
  sws_scale(m.sws, src, src_stride, 0, height, m.frame->data, m.frame->linesize);
  m.frame->pts = m.next_pts++;
  m.frame->quality = m.enc->global_quality;
  return m.encode(m.frame);
}

Result<void> AvEncoder::close() {
  AvEncoder& m = *this;
  if (!is_open()) return {};
  Result<void> result;
  if (m.header_written) {
    result = m.encode(nullptr);
    int ret = av_write_trailer(m.fmt);
    if (ret >= 0 && m.fmt->pb->error < 0) ret = m.fmt->pb->error;
    if (ret < 0 && result) result = unexpected<Error>(av_error(ret, m.path, "write trailer"));
  }
  int ret = avio_closep(&m.fmt->pb);
  if (ret < 0 && result) result = unexpected<Error>(av_error(ret, m.path, "close"));
  m.free_all();
  return result;
}

Result<void> write_png(const std::string& path, const uint8_t* bgr, int width, int height, int stride) {
  const cv::Mat image(height, width, CV_8UC3, const_cast<uint8_t*>(bgr), size_t(stride));
  try {
    if (!cv::imwrite(path, image)) return fail(EIO, "cannot write " + path);
  } catch (const cv::Exception& e) {  // a third-party boundary
    return fail(EIO, "cannot write " + path + ": " + e.what());
  }
  return {};
}

std::unique_ptr<media::VideoEncoder> new_video_encoder() { return std::make_unique<AvEncoder>(); }

const media::MediaApi kApi{media::kMediaApiVersion, &new_video_encoder, &write_png};

}  // namespace
}  // namespace facet::output

extern "C" __attribute__((visibility("default"))) const facet::output::media::MediaApi* facet_output_media_api() {
  return &facet::output::kApi;
}
