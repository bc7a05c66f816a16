// The "display" sink (DESIGN §6): renders each TrackResult as the avatar, offscreen into an MP4
// and/or PNG frames (host) or on the HDMI display through KMS (device). Registered by
// register_builtin_sinks() through make_display_sink (output/src/factories.h).
//
// Options (sinks.display.*):
//   backend     "offscreen" | "kms"        default "offscreen"
//   width/height  offscreen size            default 1280 × 720
//   mp4         offscreen MP4 path ("" = none)   default "out/avatar.mp4"
//   png_dir     offscreen PNG folder ("" = none) default ""
//   fps         MP4 frame rate              default the camera's frame rate (30 if unknown)
//   mirror      DESIGN §2 mirror for the avatar (Left/Right shapes swapped, yaw/roll/x negated);
//               default false: the avatar does in its own frame what the user does (user turns to
//               their left → the avatar turns to ITS left, seen by the viewer on the right, as if
//               watching the user through the camera). true: it moves like a mirror image.
//   pip         picture-in-picture of the camera frame with the 68 landmarks   default true
//   blend       "cpu" | "gpu"               default "cpu" (measured faster: docs/display.md)
//   face_model  face.fmodel path ("" = the shipped one)
//   distance_mm framing distance            default 650
//   font        TTF of the calibration's prompt overlay ("" = DejaVu Sans Bold, fonts-dejavu-core);
//               read only when facetd's calibration enables the overlay (PromptOverlayTarget)
//   device, connector, mode   kms: DRM card ("" = auto), connector name ("" = HDMI first),
//               "WxH" or "WxH@Hz" ("" = the display's preferred mode)
// Threading: open() builds everything on the caller's thread and releases the GL context;
// publish() binds it on the sink thread; close() rebinds it to delete the GL objects.
#include <nlohmann/json.hpp>

#include "facet/output/display/avatar_display.h"
#include "facet/output/display/display_mesh.h"
#include "facet/output/display/prompt_overlay.h"
#include "facet/output/pose.h"
#include "facet/output/sink.h"
#include "options.h"

namespace facet::output {
namespace {

using namespace display;

class DisplaySink final : public Sink, public PromptOverlayTarget {
 public:
  DisplaySink(AvatarDisplayOptions o, AvatarFraming framing, bool mirror, bool pip, std::string face_model,
              bool fps_given)
      : options_(std::move(o)), framing_(framing), pose_(mirror), pip_(pip), face_model_(std::move(face_model)),
        fps_given_(fps_given) {}

  std::string_view name() const override { return "display"; }

  void enable_prompt_overlay() override { options_.prompt_overlay = true; }
  void set_prompt_overlay(const PromptOverlay* overlay) override { overlay_ = overlay; }

  void set_source(const hal::CameraInfo& camera) override {
    if (!fps_given_ && camera.fps > 0) options_.fps = camera.fps;
  }

  Result<void> open() override {
    auto mesh = load_display_mesh(face_model_);  // the display level of detail (display_mesh.h)
    if (!mesh) return fail(mesh.error().code, "sinks.display.face_model: " + mesh.error().message);
    auto d = AvatarDisplay::open(options_, *mesh);
    if (!d) return unexpected(d.error());
    display_ = std::move(*d);
    return {};
  }

  Result<void> publish(const tracker::TrackResult& r, const hal::FramePtr& frame) override {
    if (!display_) return fail(EBADF, "display: publish before open");
    if (overlay_ && overlay_->show_target) {  // the pose asked for, as the user's mirror image
      frame_avatar(head_rotation_deg(-overlay_->target_yaw_deg, overlay_->target_pitch_deg, -overlay_->target_roll_deg),
                   {0, 0, 0}, framing_, input_);
      for (int i = 0; i < tracker::kNumBlendshapes; ++i)
        input_.weights[size_t(mirror_blendshape_index(i))] = overlay_->target_weights[size_t(i)];
      constrain_weights(input_.weights);
    } else if (r.state == tracker::TrackState::kTracking) {
      const HeadPose hp = pose_.convert(r);
      frame_avatar({float(hp.camera_rotation.w), float(hp.camera_rotation.x),
                    float(hp.camera_rotation.y), float(hp.camera_rotation.z)},
                   {float(hp.translation_mm.x), float(hp.translation_mm.y), float(hp.translation_mm.z)},
                   framing_, input_);
      input_.weights = hp.blendshapes;
      constrain_weights(input_.weights);  // e.g. mouthClose ≤ jawOpen (avatar_display.h)
    } else if (r.state == tracker::TrackState::kSearching) {  // no face: neutral, facing the viewer
      frame_avatar({0, 1, 0, 0}, {0, 0, 0}, framing_, input_);
      input_.weights.fill(0);
    }  // kLost: hold the last tracked pose while the tracker re-detects
    input_.pip_frame = pip_ && frame ? frame.get() : nullptr;
    landmarks_ = r.landmarks;
    input_.pip_landmarks = r.state == tracker::TrackState::kTracking ? &landmarks_ : nullptr;
    input_.overlay = overlay_;
    auto shown = display_->show(input_);
    input_.pip_frame = nullptr;
    if (!shown) {
      ++counters_.errors;
      return unexpected(shown.error());
    }
    if (*shown)
      ++counters_.published;
    else
      ++counters_.dropped;  // kms without a connected display
    return {};
  }

  void close() override {
    if (!display_) return;
    if (!display_->close()) ++counters_.errors;  // the MP4's trailer or close failed
    display_.reset();  // deletes GL objects, restores the console
  }

  SinkCounters counters() const override { return counters_; }

 private:
  AvatarDisplayOptions options_;
  AvatarFraming framing_;
  PoseConverter pose_;
  bool pip_;
  std::string face_model_;
  bool fps_given_;
  std::unique_ptr<AvatarDisplay> display_;
  const PromptOverlay* overlay_ = nullptr;
  AvatarInput input_;
  std::array<tracker::Point2f, tracker::kNumLandmarks> landmarks_{};
  SinkCounters counters_;
};

}  // namespace

Result<std::unique_ptr<Sink>> make_display_sink(const nlohmann::json& options) {
  OptionReader r(options, "sinks.display");
  AvatarDisplayOptions o;
  const std::string backend = r.get_enum("backend", "offscreen", {"offscreen", "kms"});
  o.backend = backend == "kms" ? AvatarDisplayOptions::Backend::kKms : AvatarDisplayOptions::Backend::kOffscreen;
  o.width = int(r.get_int("width", 1280, 16, 7680));
  o.height = int(r.get_int("height", 720, 16, 4320));
  o.mp4 = r.get_string("mp4", "out/avatar.mp4");
  o.png_dir = r.get_string("png_dir", "");
  o.fps = r.get_double("fps", 30, 1, 240);
  const bool mirror = r.get_bool("mirror", false);
  const bool pip = r.get_bool("pip", true);
  o.renderer.blend = r.get_enum("blend", "cpu", {"cpu", "gpu"}) == "gpu" ? BlendMode::kGpu : BlendMode::kCpu;
  const std::string face_model = r.get_string("face_model", "");
  o.font = r.get_string("font", "");
  AvatarFraming framing;
  framing.distance_mm = float(r.get_double("distance_mm", 650, 200, 5000));
  o.kms.device = r.get_string("device", "");
  o.kms.request.connector = r.get_string("connector", "");
  const std::string mode = r.get_string("mode", "");
  if (!mode.empty())
    if (auto ok = parse_kms_mode(mode, o.kms.request, "mode"); !ok) r.error("mode", ok.error().message);
  if (auto ok = r.finish(); !ok) return unexpected(ok.error());
  return std::unique_ptr<Sink>(new DisplaySink(std::move(o), framing, mirror, pip, face_model, options.contains("fps")));
}

}  // namespace facet::output
