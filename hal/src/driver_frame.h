#pragma once
// Private to the V4L2 and libcamera backends: the step from a dequeued driver buffer to a Frame.

#include <cstdint>
#include <memory>
#include <span>

#include "facet/hal/convert.h"
#include "facet/hal/frame.h"

namespace facet::hal {

// Keeps one driver buffer out of the driver's hands while a Frame refers to it: the owner's
// release(index) runs when the last reference goes, on whichever thread drops it (Owner::release
// must be thread-safe). Ownership: shares the owner, so the buffers outlive the camera object.
template <class Owner, class Index>
struct BufferLease final : Frame::Storage {
  BufferLease(std::shared_ptr<Owner> o, Index i) : owner(std::move(o)), index(i) {}
  ~BufferLease() override { owner->release(index); }
  std::shared_ptr<Owner> owner;
  Index index;
};

// A Frame over the native buffer `data` (width × height, rows `stride` bytes apart): the luma
// plane read in place or converted into `scratch` (native_luma), the native buffer kept for
// pass-through. The caller fills sequence, capture_ns and storage (the lease, attached only once
// the frame is good: a failed buffer goes back to the driver by the caller's own path).
inline Result<std::shared_ptr<Frame>> frame_over_buffer(PixelFormat format, std::span<const uint8_t> data, int width,
                                                        int height, int stride, PlaneOut scratch, JpegDecoder& jpeg) {
  auto luma = native_luma(format, data, width, height, stride, scratch, jpeg);
  if (!luma) return unexpected<Error>(luma.error());
  auto f = std::make_shared<Frame>();
  f->luma = *luma;
  f->native_format = format;
  f->native = data;
  f->native_width = width;
  f->native_height = height;
  return f;
}

}  // namespace facet::hal
