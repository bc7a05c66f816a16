#pragma once
// Frame: one camera image as the tracker and the outputs see it (DESIGN §2).
//
// Ownership: a camera creates frames and hands them out as FramePtr (shared, immutable). The pixel
// memory belongs to a Frame::Storage the camera chose — a heap buffer for the replay camera, an
// mmap'd V4L2 buffer or a libcamera FrameBuffer for real cameras. When the last FramePtr goes, the
// Storage's destructor runs, which re-queues the buffer to the driver (the rpicam-apps pattern).
// Thread safety: a Frame is immutable after creation; FramePtr may be shared across threads.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string_view>

namespace facet::hal {

enum class PixelFormat : uint8_t {
  kGrey,   // 8-bit luma only
  kYuyv,   // packed 4:2:2, Y0 U Y1 V
  kNv12,   // 4:2:0, Y plane then interleaved UV plane
  kMjpeg,  // one JPEG image per frame
  kBgr,    // 8-bit B, G, R interleaved (OpenCV's order; replay of colour files)
};

std::string_view to_string(PixelFormat f);

// A plane of 8-bit samples.
struct LumaView {
  const uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  int stride = 0;  // bytes between rows, >= width

  uint8_t at(int x, int y) const { return data[size_t(y) * size_t(stride) + size_t(x)]; }
  bool empty() const { return data == nullptr || width <= 0 || height <= 0; }
};

struct Frame {
  // Keeps the pixel memory alive; its destructor gives the memory back to its owner.
  struct Storage {
    virtual ~Storage() = default;
  };

  LumaView luma;                    // always present
  PixelFormat native_format = PixelFormat::kGrey;
  std::span<const uint8_t> native;  // the camera's own buffer (empty when it is just `luma`)
  int native_width = 0;
  int native_height = 0;
  uint64_t sequence = 0;            // the camera's sequence number; gaps mean dropped frames
  int64_t capture_ns = 0;           // CLOCK_MONOTONIC time of capture
  std::shared_ptr<Storage> storage;
};

using FramePtr = std::shared_ptr<const Frame>;

// A Storage that owns plain heap bytes. Used by the replay camera and by conversions.
struct HeapStorage final : Frame::Storage {
  explicit HeapStorage(size_t n) : bytes(new uint8_t[n]), size(n) {}
  std::unique_ptr<uint8_t[]> bytes;
  size_t size;
};

}  // namespace facet::hal
