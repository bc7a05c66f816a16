// Offscreen backend: EGL surfaceless platform + GLES 2 FBO (backend.h).
#include <GLES2/gl2.h>
#include <GLES2/gl2ext.h>

#include <cstring>
#include <string>
#include <vector>

#include "egl_util.h"
#include "facet/output/display/backend.h"

namespace facet::output::display {

struct OffscreenBackend::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  GLuint fbo = 0, color = 0, depth = 0;
  std::vector<uint8_t> rgba;  // read-back scratch, allocated once

  ~Impl() {
    if (display == EGL_NO_DISPLAY) return;
    if (context != EGL_NO_CONTEXT) {
      eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context);
      if (fbo) glDeleteFramebuffers(1, &fbo);
      if (color) glDeleteRenderbuffers(1, &color);
      if (depth) glDeleteRenderbuffers(1, &depth);
      eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      eglDestroyContext(display, context);
    }
    eglTerminate(display);
  }
};

OffscreenBackend::OffscreenBackend(std::unique_ptr<Impl> impl, int w, int h)
    : impl_(std::move(impl)), width_(w), height_(h) {}
OffscreenBackend::~OffscreenBackend() = default;

Result<std::unique_ptr<OffscreenBackend>> OffscreenBackend::create(int width, int height) {
  if (width <= 0 || height <= 0 || width > 8192 || height > 8192)
    return fail(EINVAL, "offscreen: size " + std::to_string(width) + "x" + std::to_string(height) +
                            " outside 1..8192");
  auto impl = std::make_unique<Impl>();
  auto d = egl_open_platform(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY,
                             "EGL_PLATFORM_SURFACELESS_MESA");
  if (!d) return unexpected(d.error());
  impl->display = *d;
  const char* ext = eglQueryString(impl->display, EGL_EXTENSIONS);
  if (!ext || !std::strstr(ext, "EGL_KHR_surfaceless_context"))
    return fail(ENODEV, "offscreen: EGL_KHR_surfaceless_context is missing");
  EGLConfig config = EGL_NO_CONFIG_KHR;
  if (!std::strstr(ext, "EGL_KHR_no_config_context")) {
    const EGLint attrs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_ES2_BIT, EGL_NONE};
    EGLint n = 0;
    if (!eglChooseConfig(impl->display, attrs, &config, 1, &n) || n < 1)
      return fail(ENODEV, "offscreen: no GLES 2 EGL config");
  }
  auto c = egl_create_gles2_context(impl->display, config);
  if (!c) return unexpected(c.error());
  impl->context = *c;
  if (!eglMakeCurrent(impl->display, EGL_NO_SURFACE, EGL_NO_SURFACE, impl->context))
    return fail(ENODEV, "offscreen: eglMakeCurrent failed (" + egl_error_name(eglGetError()) + ")");

  const std::string gl_ext = reinterpret_cast<const char*>(glGetString(GL_EXTENSIONS));
  const bool rgba8 = gl_ext.find("GL_OES_rgb8_rgba8") != std::string::npos;
  const bool depth24 = gl_ext.find("GL_OES_depth24") != std::string::npos;
  glGenFramebuffers(1, &impl->fbo);
  glGenRenderbuffers(1, &impl->color);
  glGenRenderbuffers(1, &impl->depth);
  glBindRenderbuffer(GL_RENDERBUFFER, impl->color);
  glRenderbufferStorage(GL_RENDERBUFFER, rgba8 ? GL_RGBA8_OES : GL_RGB565, width, height);
  glBindRenderbuffer(GL_RENDERBUFFER, impl->depth);
  glRenderbufferStorage(GL_RENDERBUFFER, depth24 ? GL_DEPTH_COMPONENT24_OES : GL_DEPTH_COMPONENT16,
                        width, height);
  glBindFramebuffer(GL_FRAMEBUFFER, impl->fbo);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, impl->color);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, impl->depth);
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE)
    return fail(EIO, "offscreen: FBO incomplete (status 0x" + std::to_string(status) + ")");
  impl->rgba.resize(size_t(width) * size_t(height) * 4);
  return std::unique_ptr<OffscreenBackend>(new OffscreenBackend(std::move(impl), width, height));
}

Result<bool> OffscreenBackend::begin_frame() {
  if (!eglMakeCurrent(impl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, impl_->context))
    return fail(EIO, "offscreen: eglMakeCurrent failed (" + egl_error_name(eglGetError()) + ")");
  glBindFramebuffer(GL_FRAMEBUFFER, impl_->fbo);
  glViewport(0, 0, width_, height_);
  return true;
}

Result<void> OffscreenBackend::end_frame() {
  glFinish();
  return {};
}

void OffscreenBackend::make_current() {
  eglMakeCurrent(impl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, impl_->context);
}
void OffscreenBackend::release_current() {
  eglMakeCurrent(impl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
}

Result<void> OffscreenBackend::read_rgba(std::span<uint8_t> rgba) {
  const size_t row = size_t(width_) * 4;
  if (rgba.size() < row * size_t(height_)) return fail(EINVAL, "offscreen: read_rgba buffer too small");
  glBindFramebuffer(GL_FRAMEBUFFER, impl_->fbo);
  glPixelStorei(GL_PACK_ALIGNMENT, 4);
  glReadPixels(0, 0, width_, height_, GL_RGBA, GL_UNSIGNED_BYTE, impl_->rgba.data());
  if (GLenum e = glGetError(); e != GL_NO_ERROR)
    return fail(EIO, "offscreen: glReadPixels failed (GL error " + std::to_string(e) + ")");
  for (int y = 0; y < height_; ++y)  // GL rows are bottom-up
    std::memcpy(&rgba[size_t(y) * row], &impl_->rgba[size_t(height_ - 1 - y) * row], row);
  return {};
}

Result<void> OffscreenBackend::read_bgr(std::span<uint8_t> bgr) {
  const size_t n = size_t(width_) * size_t(height_);
  if (bgr.size() < n * 3) return fail(EINVAL, "offscreen: read_bgr buffer too small");
  glBindFramebuffer(GL_FRAMEBUFFER, impl_->fbo);
  glPixelStorei(GL_PACK_ALIGNMENT, 4);
  glReadPixels(0, 0, width_, height_, GL_RGBA, GL_UNSIGNED_BYTE, impl_->rgba.data());
  if (GLenum e = glGetError(); e != GL_NO_ERROR)
    return fail(EIO, "offscreen: glReadPixels failed (GL error " + std::to_string(e) + ")");
  for (int y = 0; y < height_; ++y) {
    const uint8_t* s = &impl_->rgba[size_t(height_ - 1 - y) * size_t(width_) * 4];
    uint8_t* o = &bgr[size_t(y) * size_t(width_) * 3];
    for (int x = 0; x < width_; ++x, s += 4, o += 3) o[0] = s[2], o[1] = s[1], o[2] = s[0];
  }
  return {};
}

}  // namespace facet::output::display
