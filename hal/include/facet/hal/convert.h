#pragma once
// Pixel conversions from the formats cameras deliver (DESIGN §2) to the 8-bit luma plane the
// tracker reads, and (MJPEG) to BGR for colour consumers.
//
// Every function checks that the source holds the rows it is told about (stride × rows) and that
// the destination is large enough, and returns EINVAL otherwise: a short or odd-sized driver
// buffer is an Error, never an out-of-bounds read. Strides are bytes between rows and may exceed
// the packed row size (drivers pad rows).
// Thread safety: the free functions are reentrant. A JpegDecoder is used by one thread at a time
// (it holds libjpeg-turbo state); use one decoder per thread.

#include <cstdint>
#include <span>

#include "facet/hal/error.h"
#include "facet/hal/frame.h"

namespace facet::hal {

// A writable 8-bit plane (or interleaved image) the caller owns.
struct PlaneOut {
  uint8_t* data = nullptr;
  size_t size = 0;  // bytes available at data
  int stride = 0;   // bytes between rows
};

// Packed 4:2:2 Y0 U Y1 V → luma (the Y samples). `width` must be even (YUYV pairs pixels).
Result<void> yuyv_to_luma(std::span<const uint8_t> src, int width, int height, int src_stride,
                          PlaneOut dst);

// Interleaved B, G, R (3 bytes per pixel) → luma, BT.601 weights rounded as OpenCV's
// cvtColor(BGR2GRAY) does (the same values, so a camera and a replay of its frames agree).
Result<void> bgr_to_luma(std::span<const uint8_t> src, int width, int height, int src_stride, PlaneOut dst);

// NV12 (Y plane, then interleaved UV) → luma: copies the first `height` rows of the Y plane.
// (Where the Y plane can be read in place, cameras point the Frame's luma at it instead.)
Result<void> nv12_to_luma(std::span<const uint8_t> src, int width, int height, int src_stride,
                          PlaneOut dst);

struct JpegHeader {
  int width = 0;
  int height = 0;
};

// Decodes JPEG images (MJPEG camera frames) with libjpeg-turbo. Decoding stops on any libjpeg
// warning, so a truncated or corrupt frame gives EBADMSG rather than a half-grey picture.
class JpegDecoder {
 public:
  JpegDecoder();
  ~JpegDecoder();
  JpegDecoder(const JpegDecoder&) = delete;
  JpegDecoder& operator=(const JpegDecoder&) = delete;

  // Image size from the SOF marker, without decoding. EBADMSG when it is not a readable JPEG.
  Result<JpegHeader> header(std::span<const uint8_t> jpeg);
  // Decodes to 8-bit luma; the image must be exactly width × height (EINVAL otherwise).
  Result<void> to_luma(std::span<const uint8_t> jpeg, int width, int height, PlaneOut dst);
  // Decodes to interleaved B, G, R (3 bytes per pixel, OpenCV's order).
  Result<void> to_bgr(std::span<const uint8_t> jpeg, int width, int height, PlaneOut dst);

 private:
  Result<void> decode(std::span<const uint8_t> jpeg, int width, int height, PlaneOut dst,
                      int pixel_format, int bytes_per_pixel);
  void reset();  // a fresh libjpeg-turbo handle, after an error (cold path only)
  void* handle_ = nullptr;  // tjhandle (kept opaque so users need not include turbojpeg.h)
};

// The luma plane of one native camera buffer `src` (rows `stride` bytes apart; ignored for MJPEG):
// grey and NV12 are read in place (the view points into `src`); YUYV, MJPEG and BGR are converted into
// `scratch`, which must hold width × height bytes (the view's stride is then `width`).
Result<LumaView> native_luma(PixelFormat format, std::span<const uint8_t> src, int width, int height,
                             int stride, PlaneOut scratch, JpegDecoder& jpeg);

}  // namespace facet::hal
