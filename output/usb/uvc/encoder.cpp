// UvcFrameEncoder: a Frame → the committed UVC mode's payload (uvc.h).
#include <turbojpeg.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <opencv2/imgproc.hpp>

#include "facet/hal/convert.h"
#include "facet/output/usb/uvc.h"

namespace facet::output::usb {
namespace {

// BT.601 limited range, the inverse of OpenCV's COLOR_YUV2BGR_YUYV (which uvcvideo's users see).
inline uint8_t sat(int v) { return uint8_t(std::clamp(v, 0, 255)); }

void bgr_to_yuyv(const cv::Mat& bgr, uint8_t* out) {
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* s = bgr.ptr<uint8_t>(y);
    uint8_t* d = out + size_t(y) * size_t(bgr.cols) * 2;
    for (int x = 0; x + 1 < bgr.cols; x += 2, s += 6, d += 4) {
      const int b0 = s[0], g0 = s[1], r0 = s[2], b1 = s[3], g1 = s[4], r1 = s[5];
      const int y0 = (66 * r0 + 129 * g0 + 25 * b0 + 128) / 256 + 16;
      const int y1 = (66 * r1 + 129 * g1 + 25 * b1 + 128) / 256 + 16;
      const int r = (r0 + r1 + 1) / 2, g = (g0 + g1 + 1) / 2, b = (b0 + b1 + 1) / 2;
      const int u = (-38 * r - 74 * g + 112 * b + 128) / 256 + 128;
      const int v = (112 * r - 94 * g - 18 * b + 128) / 256 + 128;
      d[0] = sat(y0);
      d[1] = sat(u);
      d[2] = sat(y1);
      d[3] = sat(v);
    }
  }
}

}  // namespace

struct UvcFrameEncoder::Impl {
  tjhandle tj = tjInitCompress();
  hal::JpegDecoder decoder;
  cv::Mat bgr, scaled;
  ~Impl() {
    if (tj) tjDestroy(tj);
  }
};

UvcFrameEncoder::UvcFrameEncoder() : impl_(std::make_unique<Impl>()) {}
UvcFrameEncoder::~UvcFrameEncoder() = default;

Result<void> UvcFrameEncoder::encode(const hal::Frame& f, const Target& t, std::span<const float> lm,
                                     std::vector<uint8_t>& out) {
  if (t.width <= 0 || t.height <= 0 || t.width % 2 != 0) return fail(EINVAL, "uvc: bad target size");
  const bool overlay = lm.size() >= 2;
  const int nw = f.native_width, nh = f.native_height;
  const bool same_size = !f.native.empty() && nw == t.width && nh == t.height;
  // Pass-through: the camera's bytes as they are.
  if (!overlay && same_size && !t.mjpeg && f.native_format == hal::PixelFormat::kYuyv) {
    const size_t row = size_t(nw) * 2, stride = f.native.size() / size_t(nh);
    if (stride >= row) {
      out.resize(row * size_t(nh));
      for (int y = 0; y < nh; ++y) std::memcpy(out.data() + row * size_t(y), f.native.data() + stride * size_t(y), row);
      return {};
    }
  }
  if (!overlay && same_size && t.mjpeg && f.native_format == hal::PixelFormat::kMjpeg) {
    out.assign(f.native.begin(), f.native.end());
    return {};
  }
  // Everything else through BGR at the camera's size.
  Impl& m = *impl_;
  int sw = nw, sh = nh;
  if (f.native.empty()) {
    if (f.luma.empty()) return fail(EINVAL, "uvc: a frame without pixels");
    sw = f.luma.width;
    sh = f.luma.height;
    cv::Mat grey(sh, sw, CV_8UC1, const_cast<uint8_t*>(f.luma.data), size_t(f.luma.stride));
    cv::cvtColor(grey, m.bgr, cv::COLOR_GRAY2BGR);
  } else {
    const size_t stride = f.native.size() / size_t(std::max(1, nh));
    auto* src = const_cast<uint8_t*>(f.native.data());
    switch (f.native_format) {
      case hal::PixelFormat::kBgr:
        cv::Mat(nh, nw, CV_8UC3, src, stride).copyTo(m.bgr);
        break;
      case hal::PixelFormat::kYuyv:
        cv::cvtColor(cv::Mat(nh, nw, CV_8UC2, src, stride), m.bgr, cv::COLOR_YUV2BGR_YUYV);
        break;
      case hal::PixelFormat::kGrey:
        cv::cvtColor(cv::Mat(nh, nw, CV_8UC1, src, stride), m.bgr, cv::COLOR_GRAY2BGR);
        break;
      case hal::PixelFormat::kNv12: {
        const size_t ystride = f.native.size() * 2 / (size_t(nh) * 3);
        cv::cvtColor(cv::Mat(nh * 3 / 2, nw, CV_8UC1, src, ystride), m.bgr, cv::COLOR_YUV2BGR_NV12);
        break;
      }
      case hal::PixelFormat::kMjpeg: {
        m.bgr.create(nh, nw, CV_8UC3);
        hal::PlaneOut dst{m.bgr.data, m.bgr.total() * 3, int(m.bgr.step)};
        if (auto r = m.decoder.to_bgr(f.native, nw, nh, dst); !r) return r;
        break;
      }
    }
  }
  cv::Mat* img = &m.bgr;
  if (sw != t.width || sh != t.height) {
    cv::resize(m.bgr, m.scaled, cv::Size(t.width, t.height), 0, 0, cv::INTER_AREA);
    img = &m.scaled;
  }
  if (overlay) {
    const double sx = double(t.width) / sw, sy = double(t.height) / sh;
    const int radius = std::max(1, t.width / 320);
    for (size_t i = 0; i + 1 < lm.size(); i += 2) {
      cv::circle(*img, cv::Point(int(lm[i] * sx + 0.5), int(lm[i + 1] * sy + 0.5)), radius, cv::Scalar(0, 255, 0),
                 cv::FILLED, cv::LINE_8);
    }
  }
  if (!t.mjpeg) {
    out.resize(uvc_yuyv_frame_bytes(t.width, t.height));
    bgr_to_yuyv(*img, out.data());
    return {};
  }
  if (!m.tj) return fail(ENOMEM, "uvc: libjpeg-turbo's compressor could not be created");
  out.resize(tjBufSize(t.width, t.height, TJSAMP_422));
  unsigned char* dst = out.data();
  unsigned long size = out.size();
  if (tjCompress2(m.tj, img->data, t.width, int(img->step), t.height, TJPF_BGR, &dst, &size, TJSAMP_422,
                  std::clamp(t.quality, 1, 100), TJFLAG_NOREALLOC | TJFLAG_FASTDCT) != 0)
    return fail(EIO, std::string("uvc: JPEG encode failed: ") + tjGetErrorStr2(m.tj));
  out.resize(size);
  return {};
}

}  // namespace facet::output::usb
