#include "facet/hal/convert.h"

#include <turbojpeg.h>

#include <cstring>
#include <string>

namespace facet::hal {
namespace {

std::string dims(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

// Checks a source of `rows` rows of `row_bytes` each, `stride` apart, fits in `size` bytes.
bool fits(size_t size, int rows, int row_bytes, int stride) {
  if (rows <= 0 || row_bytes <= 0 || stride < row_bytes) return false;
  return size_t(rows - 1) * size_t(stride) + size_t(row_bytes) <= size;
}

Result<void> check_dst(const char* what, const PlaneOut& dst, int width, int height, int bpp) {
  if (dst.data == nullptr || !fits(dst.size, height, width * bpp, dst.stride)) {
    return fail(EINVAL, std::string(what) + ": destination too small for " + dims(width, height) +
                            " (stride " + std::to_string(dst.stride) + ", " + std::to_string(dst.size) +
                            " bytes)");
  }
  return {};
}

// The source of `rows` rows of `row_bytes`, `stride` apart, fits in `src` (EINVAL naming `what`).
Result<void> check_src(const char* what, std::span<const uint8_t> src, int width, int height, int row_bytes, int stride) {
  if (fits(src.size(), height, row_bytes, stride)) return {};
  return fail(EINVAL, std::string(what) + ": source of " + std::to_string(src.size()) + " bytes is too short for " +
                          dims(width, height) + " at stride " + std::to_string(stride));
}

}  // namespace

Result<void> yuyv_to_luma(std::span<const uint8_t> src, int width, int height, int src_stride,
                          PlaneOut dst) {
  if (width <= 0 || height <= 0 || width % 2 != 0) {
    return fail(EINVAL, "yuyv: bad frame size " + dims(width, height) + " (width must be even and > 0)");
  }
  if (auto r = check_src("yuyv", src, width, height, width * 2, src_stride); !r) return r;
  if (auto r = check_dst("yuyv", dst, width, height, 1); !r) return r;
  for (int y = 0; y < height; ++y) {
    const uint8_t* s = src.data() + size_t(y) * size_t(src_stride);
    uint8_t* d = dst.data + size_t(y) * size_t(dst.stride);
    for (int x = 0; x < width; ++x) d[x] = s[2 * x];  // Y0 U Y1 V: luma at even bytes
  }
  return {};
}

Result<void> bgr_to_luma(std::span<const uint8_t> src, int width, int height, int src_stride, PlaneOut dst) {
  if (width <= 0 || height <= 0) return fail(EINVAL, "bgr: bad frame size " + dims(width, height));
  if (auto r = check_src("bgr", src, width, height, width * 3, src_stride); !r) return r;
  if (auto r = check_dst("bgr", dst, width, height, 1); !r) return r;
  for (int y = 0; y < height; ++y) {
    const uint8_t* s = src.data() + size_t(y) * size_t(src_stride);
    uint8_t* d = dst.data + size_t(y) * size_t(dst.stride);
    // BT.601 weights in 14-bit fixed point, rounded: OpenCV's cvtColor(BGR2GRAY) integer path.
    for (int x = 0; x < width; ++x, s += 3) d[x] = uint8_t((s[0] * 1868 + s[1] * 9617 + s[2] * 4899 + 8192) >> 14);
  }
  return {};
}

Result<void> nv12_to_luma(std::span<const uint8_t> src, int width, int height, int src_stride,
                          PlaneOut dst) {
  if (width <= 0 || height <= 0) return fail(EINVAL, "nv12: bad frame size " + dims(width, height));
  if (auto r = check_src("nv12", src, width, height, width, src_stride); !r) return r;
  if (auto r = check_dst("nv12", dst, width, height, 1); !r) return r;
  for (int y = 0; y < height; ++y) {
    std::memcpy(dst.data + size_t(y) * size_t(dst.stride), src.data() + size_t(y) * size_t(src_stride),
                size_t(width));
  }
  return {};
}

JpegDecoder::JpegDecoder() : handle_(tjInitDecompress()) {}

JpegDecoder::~JpegDecoder() {
  if (handle_ != nullptr) tjDestroy(static_cast<tjhandle>(handle_));
}

void JpegDecoder::reset() {
  if (handle_ != nullptr) tjDestroy(static_cast<tjhandle>(handle_));
  handle_ = tjInitDecompress();
}

Result<JpegHeader> JpegDecoder::header(std::span<const uint8_t> jpeg) {
  if (handle_ == nullptr) return fail(ENOMEM, "mjpeg: cannot create a libjpeg-turbo decoder");
  if (jpeg.size() < 4 || jpeg[0] != 0xFF || jpeg[1] != 0xD8) {
    return fail(EBADMSG, "mjpeg: frame of " + std::to_string(jpeg.size()) + " bytes is not a JPEG (no SOI marker)");
  }
  int w = 0, h = 0, subsamp = 0, colorspace = 0;
  auto* hd = static_cast<tjhandle>(handle_);
  if (tjDecompressHeader3(hd, jpeg.data(), static_cast<unsigned long>(jpeg.size()), &w, &h, &subsamp,
                          &colorspace) != 0) {
    Error e(EBADMSG, std::string("mjpeg: unreadable JPEG header: ") + tjGetErrorStr2(hd));
    reset();
    return unexpected<Error>(std::move(e));
  }
  if (w <= 0 || h <= 0) {
    // A stream cut inside its headers reads as "tables only" (0x0), and leaves the handle in a
    // state where later headers also read as 0x0: start afresh.
    reset();
    return fail(EBADMSG, "mjpeg: JPEG header without an image (truncated, " + std::to_string(jpeg.size()) + " bytes)");
  }
  return JpegHeader{w, h};
}

Result<void> JpegDecoder::decode(std::span<const uint8_t> jpeg, int width, int height, PlaneOut dst,
                                 int pixel_format, int bytes_per_pixel) {
  auto hdr = header(jpeg);
  if (!hdr) return unexpected<Error>(hdr.error());
  if (hdr->width != width || hdr->height != height) {
    return fail(EINVAL, "mjpeg: image is " + dims(hdr->width, hdr->height) + ", expected " + dims(width, height));
  }
  if (auto r = check_dst("mjpeg", dst, width, height, bytes_per_pixel); !r) return r;
  auto* hd = static_cast<tjhandle>(handle_);
  // STOPONWARNING: libjpeg treats a truncated stream as a warning and pads it with grey; a camera
  // frame like that is corrupt, not an image.
  if (tjDecompress2(hd, jpeg.data(), static_cast<unsigned long>(jpeg.size()), dst.data, width, dst.stride,
                    height, pixel_format, TJFLAG_STOPONWARNING) != 0) {
    Error e(EBADMSG, std::string("mjpeg: corrupt JPEG (") + dims(width, height) + "): " + tjGetErrorStr2(hd));
    reset();
    return unexpected<Error>(std::move(e));
  }
  return {};
}

Result<void> JpegDecoder::to_luma(std::span<const uint8_t> jpeg, int width, int height, PlaneOut dst) {
  return decode(jpeg, width, height, dst, TJPF_GRAY, 1);
}

Result<void> JpegDecoder::to_bgr(std::span<const uint8_t> jpeg, int width, int height, PlaneOut dst) {
  return decode(jpeg, width, height, dst, TJPF_BGR, 3);
}

Result<LumaView> native_luma(PixelFormat format, std::span<const uint8_t> src, int width, int height,
                             int stride, PlaneOut scratch, JpegDecoder& jpeg) {
  switch (format) {
    case PixelFormat::kGrey:
    case PixelFormat::kNv12:
      if (width <= 0 || height <= 0 || !fits(src.size(), height, width, stride)) {
        return fail(EIO, std::string(to_string(format)) + ": short frame of " + std::to_string(src.size()) +
                             " bytes for " + dims(width, height) + " at stride " + std::to_string(stride));
      }
      return LumaView{src.data(), width, height, stride};
    case PixelFormat::kYuyv:
      if (auto r = yuyv_to_luma(src, width, height, stride, scratch); !r) return unexpected<Error>(r.error());
      return LumaView{scratch.data, width, height, scratch.stride};
    case PixelFormat::kMjpeg:
      if (auto r = jpeg.to_luma(src, width, height, scratch); !r) return unexpected<Error>(r.error());
      return LumaView{scratch.data, width, height, scratch.stride};
    case PixelFormat::kBgr:
      if (auto r = bgr_to_luma(src, width, height, stride, scratch); !r) return unexpected<Error>(r.error());
      return LumaView{scratch.data, width, height, scratch.stride};
  }
  return fail(ENOTSUP, std::string(to_string(format)) + ": not a camera buffer format");
}

}  // namespace facet::hal
