#pragma once
// Private EGL helpers shared by the offscreen and kms backends.

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <string>

#include "facet/hal/error.h"

namespace facet::output::display {

// "EGL_BAD_MATCH" style name of an EGL error code.
std::string egl_error_name(EGLint code);

// eglGetPlatformDisplayEXT(platform, native) + eglInitialize; ENODEV naming the platform.
Result<EGLDisplay> egl_open_platform(EGLenum platform, void* native, const char* what);

// A GLES 2 context on `display` (config may be EGL_NO_CONFIG_KHR with KHR_no_config_context).
Result<EGLContext> egl_create_gles2_context(EGLDisplay display, EGLConfig config);

}  // namespace facet::output::display
