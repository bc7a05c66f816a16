#include "egl_util.h"

#include <cstring>

namespace facet::output::display {

std::string egl_error_name(EGLint code) {
  switch (code) {
    case EGL_SUCCESS: return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS: return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT: return "EGL_BAD_CONTEXT";
    case EGL_BAD_CURRENT_SURFACE: return "EGL_BAD_CURRENT_SURFACE";
    case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
    case EGL_BAD_NATIVE_PIXMAP: return "EGL_BAD_NATIVE_PIXMAP";
    case EGL_BAD_NATIVE_WINDOW: return "EGL_BAD_NATIVE_WINDOW";
    case EGL_BAD_PARAMETER: return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE: return "EGL_BAD_SURFACE";
    default: return "EGL error 0x" + [code] {
      char b[16];
      std::snprintf(b, sizeof b, "%x", unsigned(code));
      return std::string(b);
    }();
  }
}

Result<EGLDisplay> egl_open_platform(EGLenum platform, void* native, const char* what) {
  const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!client || !std::strstr(client, "EGL_EXT_platform_base"))
    return fail(ENODEV, std::string("egl: ") + what + ": EGL_EXT_platform_base is missing");
  auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (!get_display) return fail(ENODEV, "egl: eglGetPlatformDisplayEXT unavailable");
  EGLDisplay d = get_display(platform, native, nullptr);
  if (d == EGL_NO_DISPLAY)
    return fail(ENODEV, std::string("egl: no display for ") + what + " (" +
                            egl_error_name(eglGetError()) + ")");
  EGLint major = 0, minor = 0;
  if (!eglInitialize(d, &major, &minor))
    return fail(ENODEV, std::string("egl: eglInitialize on ") + what + " failed (" +
                            egl_error_name(eglGetError()) + ")");
  return d;
}

Result<EGLContext> egl_create_gles2_context(EGLDisplay display, EGLConfig config) {
  if (!eglBindAPI(EGL_OPENGL_ES_API)) return fail(ENODEV, "egl: eglBindAPI(GLES) failed");
  const EGLint attrs[] = {EGL_CONTEXT_CLIENT_VERSION, 2, EGL_NONE};
  EGLContext c = eglCreateContext(display, config, EGL_NO_CONTEXT, attrs);
  if (c == EGL_NO_CONTEXT)
    return fail(ENODEV, "egl: cannot create a GLES 2 context (" + egl_error_name(eglGetError()) + ")");
  return c;
}

}  // namespace facet::output::display
