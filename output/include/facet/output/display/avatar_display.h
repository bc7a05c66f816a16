#pragma once
// AvatarDisplay: the display sink's engine — one backend (offscreen or kms), one AvatarRenderer
// on it, and for the offscreen backend the writers of the rendered frames (a fragmented MP4
// through facet/output/video_writer.h, playable after a kill, and/or numbered PNGs). The sink (output/display/src/display_sink.cpp)
// converts TrackResults into AvatarInput and calls show().
//
// Framing (frame_avatar): the render camera sits where the real one is, but the head is kept at a
// fixed distance so the avatar stays the same size: the head origin is placed on the same viewing
// ray as the tracked one (x/z and y/z kept, clamped to the view), at `distance_mm`, raised by
// `lift_mm` so that the eyes sit above the image centre. The rotation is used as given
// (renderer.h: the avatar does in its own frame what the user does).
//
// Ownership: owns the backend, renderer and writers. Thread safety: one thread (the sink's);
// everything GL happens on the thread that called open(). Real time: show() allocates nothing
// after the first frame (buffers are sized at open()).

#include <memory>
#include <span>
#include <string>

#include "facet/hal/error.h"
#include "facet/output/display/avatar_mesh.h"
#include "facet/output/display/kms_backend.h"
#include "facet/output/display/prompt_overlay.h"
#include "facet/output/display/renderer.h"

namespace facet::output::display {

struct AvatarFraming {
  float distance_mm = 650;     // head origin distance from the render camera
  float lift_mm = 30;          // eyes above the image centre
  bool follow_translation = true;
};

// Head pose (head → camera, camera-frame translation) → the renderer's pose.
void frame_avatar(const std::array<float, 4>& rotation, const std::array<float, 3>& translation_mm,
                  const AvatarFraming& framing, AvatarInput& out);

// Head → camera rotation (w x y z) of a head turned by yaw, pitch, roll (degrees, DESIGN §2: yaw + =
// to the subject's left, pitch + = chin up, roll + = toward the left shoulder) from looking into
// the camera: Rx(180°) · Ry(yaw) · Rx(−pitch) · Rz(−roll), the decomposition of output/pose.h.
std::array<float, 4> head_rotation_deg(float yaw, float pitch, float roll);

// The tracker's ARKit weights as the ICT head can show them, in place: each clamped to 0..1, and
// mouthClose at most jawOpen. ICT's mouthClose (like ARKit's) closes the lips of an OPEN jaw: its
// delta brings the lips together from the jawOpen pose, so mouthClose > jawOpen drives the upper
// lip up into the nose and the lower one over it (seen in out/avatar.mp4 whenever the tracker
// reported mouthClose ≈ 1 with jawOpen ≈ 0.3; docs/display.md).
void constrain_weights(std::span<float, tracker::kNumBlendshapes> weights);

struct AvatarDisplayOptions {
  enum class Backend { kOffscreen, kKms } backend = Backend::kOffscreen;
  int width = 1280, height = 720;  // offscreen size (kms: the mode's)
  std::string mp4;                 // offscreen: MP4 output path ("" = none)
  std::string png_dir;             // offscreen: folder for frame_000000.png ... ("" = none)
  double fps = 30;                 // MP4 frame rate
  RendererOptions renderer;
  KmsOptions kms;
  // Also build the prompt overlay (prompt_overlay.h) at open(): the glyph atlas of `font`
  // (find_font: "" = DejaVu Sans Bold) at prompt_text_sizes(the target's height).
  bool prompt_overlay = false;
  std::string font;
};

class AvatarDisplay {
 public:
  // Creates the backend, builds the renderer from `mesh` and opens the writers (creating the
  // MP4's folder). Errors name the option or file at fault.
  static Result<std::unique_ptr<AvatarDisplay>> open(const AvatarDisplayOptions& options,
                                                     const AvatarMesh& mesh);
  ~AvatarDisplay();

  // Renders one frame (and input.overlay when opened with prompt_overlay) and sends it out (writes it, or flips it to the screen). Returns false when
  // the frame was skipped because the kms backend has no connected display.
  Result<bool> show(const AvatarInput& input);
  // Finishes the MP4 (also done by the destructor, which cannot report an error).
  Result<void> close();

  uint64_t frames_shown() const { return shown_; }
  const RenderTimes& last_times() const;
  float last_overlay_us() const;            // issuing the last overlay's draw (0 before one)
  const OverlayRenderer* overlay() const;   // with prompt_overlay; nullptr otherwise
  std::string describe() const;  // "offscreen 1280x720 → out/avatar.mp4" / the kms output

  struct Impl;

 private:
  explicit AvatarDisplay(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  uint64_t shown_ = 0;
};

}  // namespace facet::output::display
