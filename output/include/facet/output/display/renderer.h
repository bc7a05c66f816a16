#pragma once
// AvatarRenderer: draws the avatar head with OpenGL ES 2.0 (GLSL ES 1.00) into the framebuffer a
// DisplayBackend bound (DESIGN §6): the mesh deformed by the 52 ARKit weights, posed by the head
// pose, lit per pixel with a skin-like material (wrapped diffuse, soft Blinn specular, a red-tinted
// terminator for scattering, a cool rim), on a background colour, with an optional picture-in-
// picture of the camera's luma plane and its 68 landmarks.
//
// Pose convention (DESIGN §2): `rotation` takes head-frame vectors to the render camera, which is
// an OpenCV-style camera (x right, y down, z forward) like the real one, so the pose a TrackResult
// carries can be used as is: identity-facing is 180° about x. The avatar therefore does in its own
// frame what the user does in theirs (user turns to their left → avatar turns to its own left,
// which the viewer sees on the right, as through the camera); mirroring is the caller's option
// (AvatarInput below, filled by avatar_display.h).
//
// Blending: kCpu blends sparse deltas on the CPU (AvatarBlender) and uploads positions+normals each
// frame (glBufferSubData into a buffer allocated once); kGpu keeps every delta in a float texture
// and sums the kMaxGpuShapes largest weights in the vertex shader (needs vertex texture fetch and
// OES_texture_float: create() fails with ENOTSUP without them). See docs/display.md for the costs.
//
// Ownership: the renderer owns its GL objects and a copy of the blend data; it borrows nothing
// after create(). Requires: the backend's context current on the calling thread for create(),
// draw() and destruction. Thread safety: one thread. Real time: draw() allocates nothing after the
// first frame of a given camera-frame size.

#include <array>
#include <cstdint>
#include <memory>
#include <span>

#include "facet/hal/error.h"
#include "facet/hal/frame.h"
#include "facet/output/display/avatar_mesh.h"
#include "facet/tracker/track_result.h"

namespace facet::output::display {

struct PromptOverlay;  // prompt_overlay.h

enum class BlendMode : uint8_t { kCpu, kGpu };
inline constexpr int kMaxGpuShapes = 16;

struct RendererOptions {
  BlendMode blend = BlendMode::kCpu;
  float vertical_fov_deg = 24;                    // render camera
  std::array<float, 3> background{0.10f, 0.11f, 0.14f};  // linear-ish RGB, 0..1
  float pip_fraction = 0.28f;                     // PiP width as a share of the target's width
  // Skip triangles facing away from the camera. Needs a mesh wound counter-clockwise seen from
  // the side that is visible (the ICT head is: its mouth and eye sockets face inward).
  bool cull_back_faces = true;
  // Turn the mesh's eyeballs (AvatarMesh::eyeball) by the gaze of the eyeLook* weights
  // (eye_gaze_from_weights): ICT's eyeLook* shapes move only the lids.
  bool turn_eyes = true;
};

// The gaze each eye's eyeLook* weights carry, degrees, head frame (DESIGN §2): yaw + = toward the
// subject's left, pitch + = up; [0] the subject's left eye, [1] the right. The tracker's scale
// (weight 1 = 30° across, 25° up or down: tracker gaze.h; the iFacialMocap and OpenSeeFace sinks
// read the weights back the same way): left eye yaw = 30° (eyeLookOutLeft − eyeLookInLeft), right
// eye yaw = 30° (eyeLookInRight − eyeLookOutRight), pitch = 25° (eyeLookUp − eyeLookDown). The
// renderer turns an eyeball by Ry(yaw) · Rx(−pitch) about its centre, so that its rest axis (+z)
// points at (sin yaw cos pitch, sin pitch, cos yaw cos pitch).
struct EyeGaze {
  float yaw_deg = 0, pitch_deg = 0;
};
std::array<EyeGaze, 2> eye_gaze_from_weights(std::span<const float, tracker::kNumBlendshapes> weights);

// Everything one frame needs. Pointers are borrowed for the draw() call only.
struct AvatarInput {
  std::array<float, 4> rotation{0, 1, 0, 0};           // w x y z, head → render camera
  std::array<float, 3> translation_mm{0, 0, 650};      // head origin in the render camera
  std::array<float, tracker::kNumBlendshapes> weights{};  // ARKit order, used as given
  // Picture-in-picture (drawn when `pip_frame` is set and has a luma plane).
  const hal::Frame* pip_frame = nullptr;
  const std::array<tracker::Point2f, tracker::kNumLandmarks>* pip_landmarks = nullptr;  // pixels
  // Text and bar over everything (prompt_overlay.h); drawn by AvatarDisplay when it was opened with
  // prompt_overlay, ignored by AvatarRenderer::draw.
  const PromptOverlay* overlay = nullptr;
};

struct RenderTimes {
  float blend_us = 0;   // CPU blending (kCpu) or choosing the active shapes (kGpu)
  float upload_us = 0;  // glBufferSubData / uniform upload
  float draw_us = 0;    // issuing the draw calls (the GPU work completes in the backend)
};

class AvatarRenderer {
 public:
  static Result<std::unique_ptr<AvatarRenderer>> create(const AvatarMesh& mesh,
                                                        const RendererOptions& options);
  ~AvatarRenderer();

  // Clears to the background and draws the avatar (and PiP) into the bound framebuffer, whose
  // size is width × height. EIO when GL reports an error.
  Result<void> draw(const AvatarInput& input, int width, int height);
  const RenderTimes& last_times() const { return times_; }
  BlendMode blend_mode() const;

  struct Impl;

 private:
  explicit AvatarRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  RenderTimes times_;
};

}  // namespace facet::output::display
