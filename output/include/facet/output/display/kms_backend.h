#pragma once
// KmsBackend: the avatar on a real display through DRM/KMS + GBM + EGL (DESIGN §6).
//
// What it does: opens the DRM device (configured, or the first /dev/dri/card* that has a
// connected connector), picks connector, mode and CRTC with select_kms_output() (kms_select.h),
// creates a GBM surface of the mode's size (XRGB8888) and an EGL window surface on it with a GLES 2
// context, and shows each frame by locking the GBM front buffer, wrapping it in a DRM framebuffer
// (made once per GBM buffer and cached on it) and flipping to it: atomic commits when the driver
// offers DRM_CLIENT_CAP_ATOMIC (first commit with ALLOW_MODESET, then NONBLOCK | PAGE_FLIP_EVENT),
// else drmModeSetCrtc + drmModePageFlip. end_frame() waits for the previous flip's event before
// queueing the next, so at most one flip is pending and at most two buffers are held.
//
// Hotplug: a kernel uevent socket (NETLINK_KOBJECT_UEVENT, SUBSYSTEM=drm with HOTPLUG=1) and, while
// no display is connected, a re-probe every 2 s. On a change the output is rebuilt (new connector or
// mode: new GBM/EGL surface; the GL context and everything the renderer built in it survive);
// begin_frame() returns false while nothing is connected. A display plugged in later gets the
// picture.
//
// Teardown (destructor): waits for a pending flip, restores the CRTC the console had (or disables
// ours), removes the framebuffers, releases the buffers, destroys EGL surface/context, GBM and the
// fd — in that order.
//
// Ownership: owns every DRM/GBM/EGL object it creates. Thread safety: one thread (the GL context is
// current on it). Needs DRM master (no other compositor on the device); EACCES otherwise.

#include <memory>
#include <string>

#include "facet/output/display/backend.h"
#include "facet/output/display/kms_select.h"

namespace facet::output::display {

struct KmsOptions {
  std::string device;  // "/dev/dri/card0"; "" = the first card with a connected connector
  KmsRequest request;  // connector name and mode; empty = HDMI preferred, its preferred mode
  bool allow_atomic = true;
};

class KmsBackend final : public DisplayBackend {
 public:
  // Opens the device and, when a display is connected, sets up the output. Creating it with no
  // display connected succeeds (frames are skipped until one appears) only if the device opened.
  static Result<std::unique_ptr<KmsBackend>> create(const KmsOptions& options);
  ~KmsBackend() override;

  std::string_view name() const override { return "kms"; }
  int width() const override;
  int height() const override;
  Result<bool> begin_frame() override;
  Result<void> end_frame() override;
  void make_current() override;
  void release_current() override;

  // "HDMI-A-1 1920x1080@60 atomic" style description of the current output ("" when none).
  std::string describe() const;

  struct Impl;

 private:
  explicit KmsBackend(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace facet::output::display
