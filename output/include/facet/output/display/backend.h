#pragma once
// DisplayBackend: where the avatar renderer's pixels go (DESIGN §6). The renderer draws into
// whatever framebuffer the backend bound in begin_frame(); the same renderer code drives both
// backends:
//  - offscreen: EGL on Mesa's surfaceless platform (EGL_MESA_platform_surfaceless; llvmpipe on a
//    PC) with a GLES 2 context rendering into an FBO; pixels are read back with read_rgba().
//  - kms: DRM/KMS + GBM + EGL on the HDMI connector with page flips (kms_backend.h).
//
// Ownership: the caller owns the backend (unique_ptr); it owns its EGL display, context and
// buffers and releases them in its destructor. Thread safety: one thread at a time. The GL context
// is current on the thread that created the backend or last called begin_frame()/make_current();
// to hand the backend to another thread (facetd opens sinks on its main thread and publishes on
// the sink's), call release_current() on the old one first.

#include <cstdint>
#include <memory>
#include <span>
#include <string_view>

#include "facet/hal/error.h"

namespace facet::output::display {

class DisplayBackend {
 public:
  virtual ~DisplayBackend() = default;
  virtual std::string_view name() const = 0;
  // Size of the framebuffer begin_frame() binds (may change on a KMS hotplug).
  virtual int width() const = 0;
  virtual int height() const = 0;
  // Makes the context current and binds the target framebuffer. Returns false when there is
  // nowhere to draw right now (kms: no connected display); the caller then skips the frame.
  virtual Result<bool> begin_frame() = 0;
  // Finishes the frame begun by a successful begin_frame(): offscreen waits for the GPU; kms queues
  // a page flip (and waits for the previous one).
  virtual Result<void> end_frame() = 0;
  // Binds the context (no surface) to the calling thread, e.g. to delete GL objects.
  virtual void make_current() = 0;
  // Unbinds the context from the calling thread.
  virtual void release_current() = 0;
};

// An offscreen GLES 2 target of a fixed size.
class OffscreenBackend final : public DisplayBackend {
 public:
  // Opens EGL's surfaceless platform, creates a GLES 2 context and an FBO of width × height
  // (RGBA8 colour, 24-bit depth). ENODEV when EGL or the surfaceless platform is missing.
  static Result<std::unique_ptr<OffscreenBackend>> create(int width, int height);
  ~OffscreenBackend() override;

  std::string_view name() const override { return "offscreen"; }
  int width() const override { return width_; }
  int height() const override { return height_; }
  Result<bool> begin_frame() override;
  Result<void> end_frame() override;
  void make_current() override;
  void release_current() override;

  // Reads the last frame as RGBA8, top row first (GL's bottom-up rows are flipped here);
  // `rgba` must hold width × height × 4 bytes. Allocates nothing.
  Result<void> read_rgba(std::span<uint8_t> rgba);
  // Same as BGR8 (OpenCV's order), width × height × 3 bytes. Uses an internal buffer.
  Result<void> read_bgr(std::span<uint8_t> bgr);

  struct Impl;

 private:
  explicit OffscreenBackend(std::unique_ptr<Impl> impl, int w, int h);
  std::unique_ptr<Impl> impl_;
  int width_, height_;
};

}  // namespace facet::output::display
