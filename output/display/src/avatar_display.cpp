// AvatarDisplay (avatar_display.h): backend + renderer + frame writers.
#include "facet/output/display/avatar_display.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>

#include "facet/hal/clock.h"
#include "facet/output/display/prompt_overlay.h"
#include "facet/output/video_writer.h"

namespace facet::output::display {

void frame_avatar(const std::array<float, 4>& rotation, const std::array<float, 3>& t,
                  const AvatarFraming& f, AvatarInput& out) {
  out.rotation = rotation;
  float rx = 0, ry = 0;
  if (f.follow_translation && t[2] > 1.0f) {  // the tracked ray, clamped to the middle of the view
    rx = std::clamp(t[0] / t[2], -0.15f, 0.15f);
    ry = std::clamp(t[1] / t[2], -0.10f, 0.10f);
  }
  out.translation_mm = {rx * f.distance_mm, ry * f.distance_mm - f.lift_mm, f.distance_mm};
}

void constrain_weights(std::span<float, tracker::kNumBlendshapes> w) {
  for (float& x : w) x = std::clamp(x, 0.0f, 1.0f);
  static const size_t jaw_open = size_t(tracker::arkit_index("jawOpen")),
                      mouth_close = size_t(tracker::arkit_index("mouthClose"));
  w[mouth_close] = std::min(w[mouth_close], w[jaw_open]);
}

namespace {
std::array<float, 4> qmul(const std::array<float, 4>& a, const std::array<float, 4>& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}
std::array<float, 4> about(int axis, float deg) {
  const float h = deg * 3.14159265358979f / 360.0f;
  std::array<float, 4> q{std::cos(h), 0, 0, 0};
  q[size_t(1 + axis)] = std::sin(h);
  return q;
}
}  // namespace

std::array<float, 4> head_rotation_deg(float yaw, float pitch, float roll) {
  return qmul(qmul(qmul(about(0, 180), about(1, yaw)), about(0, -pitch)), about(2, -roll));
}

struct AvatarDisplay::Impl {
  AvatarDisplayOptions options;
  std::unique_ptr<DisplayBackend> backend;
  OffscreenBackend* offscreen = nullptr;  // = backend when offscreen
  KmsBackend* kms = nullptr;
  std::unique_ptr<AvatarRenderer> renderer;
  std::unique_ptr<OverlayRenderer> overlay;  // with options.prompt_overlay
  VideoWriter video;
  cv::Mat bgr;  // read-back frame, allocated at open()
  uint64_t png_index = 0;
  float overlay_us = 0;  // the last overlay draw call's CPU time (the GPU's part is in end_frame)
  std::string png_path;  // scratch, reserved at open()

  ~Impl() {
    if (!backend) return;
    backend->make_current();  // the renderer deletes its GL objects in this context
    renderer.reset();
    overlay.reset();
    backend.reset();
  }
};

AvatarDisplay::AvatarDisplay(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
AvatarDisplay::~AvatarDisplay() { (void)close(); }

Result<std::unique_ptr<AvatarDisplay>> AvatarDisplay::open(const AvatarDisplayOptions& o,
                                                           const AvatarMesh& mesh) {
  auto impl = std::make_unique<Impl>();
  impl->options = o;
  if (o.backend == AvatarDisplayOptions::Backend::kOffscreen) {
    auto b = OffscreenBackend::create(o.width, o.height);
    if (!b) return unexpected(b.error());
    impl->offscreen = b->get();
    impl->backend = std::move(*b);
  } else {
    auto b = KmsBackend::create(o.kms);
    if (!b) return unexpected(b.error());
    impl->kms = b->get();
    impl->backend = std::move(*b);
  }
  // The context is current (surfaceless) after create(): build shaders and buffers once.
  auto r = AvatarRenderer::create(mesh, o.renderer);
  if (!r) return unexpected(r.error());
  impl->renderer = std::move(*r);
  if (o.prompt_overlay) {
    auto font = find_font(o.font);
    if (!font) return fail(font.error().code, "display: " + font.error().message);
    // Sized once for the target's height at open(); kms with no display connected yet (height 0):
    // for 1080 lines. A later mode of another height keeps these sizes.
    const int height = impl->backend->height();
    const std::array<int, 2> sizes = prompt_text_sizes(height > 0 ? height : 1080);
    auto atlas = build_glyph_atlas(*font, sizes);
    if (!atlas) return fail(atlas.error().code, "display: " + atlas.error().message);
    auto ov = OverlayRenderer::create(std::move(*atlas), o.renderer.pip_fraction);
    if (!ov) return unexpected(ov.error());
    impl->overlay = std::move(*ov);
  }

  if (impl->offscreen) {
    impl->bgr.create(o.height, o.width, CV_8UC3);
    std::error_code ec;
    if (!o.mp4.empty()) {
      const auto parent = std::filesystem::path(o.mp4).parent_path();
      if (!parent.empty()) std::filesystem::create_directories(parent, ec);
      if (auto v = impl->video.open(o.mp4, o.width, o.height, o.fps); !v) {
        return fail(v.error().code, "display: mp4: " + v.error().message);
      }
    }
    if (!o.png_dir.empty()) {
      std::filesystem::create_directories(o.png_dir, ec);
      if (ec) return fail(EIO, "display: png_dir '" + o.png_dir + "': " + ec.message());
      impl->png_path.reserve(o.png_dir.size() + 32);
    }
  }
  impl->backend->release_current();  // show() may run on another thread (facetd's sink thread)
  return std::unique_ptr<AvatarDisplay>(new AvatarDisplay(std::move(impl)));
}

Result<bool> AvatarDisplay::show(const AvatarInput& input) {
  Impl& m = *impl_;
  // Unbind on every exit: the next call may come from another thread.
  struct Release {
    DisplayBackend* b;
    ~Release() { b->release_current(); }
  } release{m.backend.get()};
  auto ready = m.backend->begin_frame();
  if (!ready) return unexpected(ready.error());
  if (!*ready) return false;
  if (auto ok = m.renderer->draw(input, m.backend->width(), m.backend->height()); !ok)
    return unexpected(ok.error());
  if (m.overlay && input.overlay) {
    const int64_t t0 = hal::monotonic_ns();
    if (auto ok = m.overlay->draw(*input.overlay, m.backend->width(), m.backend->height()); !ok)
      return unexpected(ok.error());
    m.overlay_us = float(hal::monotonic_ns() - t0) / 1e3f;
  }
  if (auto ok = m.backend->end_frame(); !ok) return unexpected(ok.error());
  if (m.offscreen && (m.video.is_open() || !m.options.png_dir.empty())) {
    if (auto ok = m.offscreen->read_bgr({m.bgr.data, m.bgr.total() * 3}); !ok) return unexpected(ok.error());
    if (m.video.is_open()) {
      if (auto v = m.video.write(m.bgr.data, m.bgr.cols, m.bgr.rows, int(m.bgr.step[0])); !v) {
        (void)m.video.close();  // one error, not one per frame
        return fail(v.error().code, "display: mp4: " + v.error().message);
      }
    }
    if (!m.options.png_dir.empty()) {
      char name[32];
      std::snprintf(name, sizeof name, "/frame_%06llu.png", static_cast<unsigned long long>(m.png_index++));
      m.png_path.assign(m.options.png_dir).append(name);
      if (auto ok = write_png(m.png_path, m.bgr.data, m.bgr.cols, m.bgr.rows, int(m.bgr.step[0])); !ok) {
        return fail(ok.error().code, "display: " + ok.error().message);
      }
    }
  }
  ++shown_;
  return true;
}

Result<void> AvatarDisplay::close() {
  if (!impl_) return {};
  return impl_->video.close();
}

const RenderTimes& AvatarDisplay::last_times() const { return impl_->renderer->last_times(); }
float AvatarDisplay::last_overlay_us() const { return impl_->overlay_us; }
const OverlayRenderer* AvatarDisplay::overlay() const { return impl_->overlay.get(); }

std::string AvatarDisplay::describe() const {
  const Impl& m = *impl_;
  if (m.kms) return "kms " + (m.kms->describe().empty() ? std::string("(no display connected)") : m.kms->describe());
  std::string s = "offscreen " + std::to_string(m.options.width) + "x" + std::to_string(m.options.height);
  if (!m.options.mp4.empty()) s += " -> " + m.options.mp4;
  if (!m.options.png_dir.empty()) s += " -> " + m.options.png_dir + "/";
  return s;
}

}  // namespace facet::output::display
