// KmsBackend (kms_backend.h): DRM/KMS + GBM + EGL with page flips and hotplug.
#include "facet/output/display/kms_backend.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES2/gl2.h>
#include <fcntl.h>
#include <gbm.h>
#include <linux/netlink.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>
#include <xf86drm.h>
#include <xf86drmMode.h>

#include <cstring>
#include <string>

#include "egl_util.h"
#include "facet/hal/clock.h"

namespace facet::output::display {
namespace {

constexpr int64_t kReprobeNs = 2'000'000'000;  // while nothing is connected
constexpr int kFlipTimeoutMs = 1000;

drmModeModeInfo to_drm_mode(const KmsMode& m) {
  drmModeModeInfo d{};
  d.clock = m.clock_khz;
  d.hdisplay = m.hdisplay, d.hsync_start = m.hsync_start, d.hsync_end = m.hsync_end;
  d.htotal = m.htotal, d.hskew = m.hskew;
  d.vdisplay = m.vdisplay, d.vsync_start = m.vsync_start, d.vsync_end = m.vsync_end;
  d.vtotal = m.vtotal, d.vscan = m.vscan;
  d.vrefresh = m.vrefresh, d.flags = m.flags, d.type = m.type;
  std::strncpy(d.name, m.name.c_str(), DRM_DISPLAY_MODE_LEN - 1);
  return d;
}

// The id of property `name` on a KMS object, 0 when absent.
uint32_t property_id(int fd, uint32_t object, uint32_t type, const char* name) {
  drmModeObjectProperties* props = drmModeObjectGetProperties(fd, object, type);
  if (!props) return 0;
  uint32_t id = 0;
  for (uint32_t i = 0; i < props->count_props && !id; ++i) {
    drmModePropertyRes* p = drmModeGetProperty(fd, props->props[i]);
    if (p && std::strcmp(p->name, name) == 0) id = p->prop_id;
    drmModeFreeProperty(p);
  }
  drmModeFreeObjectProperties(props);
  return id;
}

uint64_t property_value(int fd, uint32_t object, uint32_t type, const char* name, bool* found) {
  drmModeObjectProperties* props = drmModeObjectGetProperties(fd, object, type);
  *found = false;
  if (!props) return 0;
  uint64_t v = 0;
  for (uint32_t i = 0; i < props->count_props && !*found; ++i) {
    drmModePropertyRes* p = drmModeGetProperty(fd, props->props[i]);
    if (p && std::strcmp(p->name, name) == 0) *found = true, v = props->prop_values[i];
    drmModeFreeProperty(p);
  }
  drmModeFreeObjectProperties(props);
  return v;
}

// The DRM framebuffer made for a GBM buffer; removed when GBM destroys the buffer.
struct BoFb {
  int fd;
  uint32_t fb;
};
void destroy_bo_fb(gbm_bo*, void* data) {
  auto* f = static_cast<BoFb*>(data);
  if (f->fb) drmModeRmFB(f->fd, f->fb);
  delete f;
}

void on_page_flip(int, unsigned, unsigned, unsigned, void* data) { *static_cast<bool*>(data) = false; }

}  // namespace

struct KmsBackend::Impl {
  KmsOptions options;
  std::string device;
  int fd = -1, uevent_fd = -1;
  bool atomic = false;
  gbm_device* gbm = nullptr;
  EGLDisplay dpy = EGL_NO_DISPLAY;
  EGLConfig config = nullptr;
  EGLContext ctx = EGL_NO_CONTEXT;

  // The current output (active == false: nothing connected).
  bool active = false;
  KmsSelection sel;
  std::string connector_name;
  drmModeModeInfo mode{};
  uint32_t connector_id = 0, crtc_id = 0, plane_id = 0, mode_blob = 0;
  struct {
    uint32_t conn_crtc = 0, crtc_mode = 0, crtc_active = 0, fb = 0, crtc = 0, src_x = 0, src_y = 0,
             src_w = 0, src_h = 0, crtc_x = 0, crtc_y = 0, crtc_w = 0, crtc_h = 0;
  } prop;
  gbm_surface* gs = nullptr;
  EGLSurface es = EGL_NO_SURFACE;
  gbm_bo* shown = nullptr;    // on screen
  gbm_bo* pending = nullptr;  // flip queued
  bool flip_pending = false;
  bool modeset_done = false;
  int width = 0, height = 0;
  drmModeCrtc* saved_crtc = nullptr;  // what the console showed, restored at teardown
  uint32_t saved_connector = 0;
  int64_t last_probe_ns = 0;

  ~Impl() {
    if (fd >= 0) {
      (void)wait_flip();  // teardown: a lost flip event changes nothing here
      if (active) restore_crtc();
      teardown_output();
    }
    if (saved_crtc) drmModeFreeCrtc(saved_crtc);
    if (dpy != EGL_NO_DISPLAY) {
      eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      if (ctx != EGL_NO_CONTEXT) eglDestroyContext(dpy, ctx);
      eglTerminate(dpy);
    }
    if (gbm) gbm_device_destroy(gbm);
    if (uevent_fd >= 0) close(uevent_fd);
    if (fd >= 0) close(fd);
  }

  Result<void> open_device() {
    auto try_open = [&](const std::string& path, bool need_connected) -> bool {
      int f = open(path.c_str(), O_RDWR | O_CLOEXEC);
      if (f < 0) return false;
      auto res = read_kms_resources(f);
      bool ok = bool(res);
      if (ok && need_connected) ok = bool(select_kms_output(*res, options.request));
      if (!ok) {
        close(f);
        return false;
      }
      fd = f, device = path;
      return true;
    };
    if (!options.device.empty()) {
      if (!try_open(options.device, false))
        return fail(errno ? errno : ENODEV, "kms: " + options.device + " cannot be opened as a KMS device");
      return {};
    }
    for (bool need_connected : {true, false})
      for (int i = 0; i < 16; ++i)
        if (try_open("/dev/dri/card" + std::to_string(i), need_connected)) return {};
    return fail(ENODEV, "kms: no KMS device (/dev/dri/card0..15)");
  }

  Result<void> init() {
    if (auto ok = open_device(); !ok) return ok;
    drmSetClientCap(fd, DRM_CLIENT_CAP_UNIVERSAL_PLANES, 1);
    atomic = options.allow_atomic && drmSetClientCap(fd, DRM_CLIENT_CAP_ATOMIC, 1) == 0;
    gbm = gbm_create_device(fd);
    if (!gbm) return fail(ENODEV, "kms: gbm_create_device on " + device + " failed");
    auto d = egl_open_platform(EGL_PLATFORM_GBM_KHR, gbm, "EGL_PLATFORM_GBM_KHR");
    if (!d) return unexpected(d.error());
    dpy = *d;
    if (auto ok = choose_config(); !ok) return ok;
    auto c = egl_create_gles2_context(dpy, config);
    if (!c) return unexpected(c.error());
    ctx = *c;
    // The renderer is built before any display may be connected: needs a surfaceless context.
    if (!eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx))
      return fail(ENODEV, "kms: surfaceless eglMakeCurrent failed (" + egl_error_name(eglGetError()) + ")");
    open_uevents();
    auto r = setup_output();
    if (!r) return unexpected(r.error());
    return {};
  }

  Result<void> choose_config() {
    const EGLint attrs[] = {EGL_SURFACE_TYPE, EGL_WINDOW_BIT, EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8,
                            EGL_BLUE_SIZE, 8, EGL_DEPTH_SIZE, 16, EGL_RENDERABLE_TYPE,
                            EGL_OPENGL_ES2_BIT, EGL_NONE};
    EGLConfig configs[64];
    EGLint n = 0;
    if (!eglChooseConfig(dpy, attrs, configs, 64, &n) || n < 1)
      return fail(ENODEV, "kms: no EGL window config with depth on " + device);
    EGLint best_depth = -1;
    for (EGLint i = 0; i < n; ++i) {
      EGLint visual = 0, depth = 0;
      eglGetConfigAttrib(dpy, configs[i], EGL_NATIVE_VISUAL_ID, &visual);
      eglGetConfigAttrib(dpy, configs[i], EGL_DEPTH_SIZE, &depth);
      if (uint32_t(visual) == GBM_FORMAT_XRGB8888 && depth > best_depth)
        config = configs[i], best_depth = depth;
    }
    if (best_depth < 0) return fail(ENODEV, "kms: no EGL config with the XRGB8888 visual on " + device);
    return {};
  }

  void open_uevents() {
    uevent_fd = socket(AF_NETLINK, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, NETLINK_KOBJECT_UEVENT);
    if (uevent_fd < 0) return;  // then only the periodic re-probe notices hotplug
    sockaddr_nl addr{};
    addr.nl_family = AF_NETLINK;
    addr.nl_groups = 1;  // kernel uevents
    if (bind(uevent_fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
      close(uevent_fd);
      uevent_fd = -1;
    }
  }

  // True when a DRM hotplug uevent arrived since the last call (drains the socket).
  bool hotplug_event() {
    if (uevent_fd < 0) return false;
    bool hit = false;
    char buf[4096];
    for (;;) {
      const ssize_t n = recv(uevent_fd, buf, sizeof buf - 1, 0);
      if (n <= 0) break;
      buf[n] = 0;
      bool drm = false, hotplug = false;
      for (const char* p = buf; p < buf + n; p += std::strlen(p) + 1) {  // NUL-separated KEY=value
        drm |= std::strcmp(p, "SUBSYSTEM=drm") == 0;
        hotplug |= std::strcmp(p, "HOTPLUG=1") == 0;
      }
      hit |= drm && hotplug;
    }
    return hit;
  }

  // Selects and builds the output; false (not an error) when nothing is connected.
  Result<bool> setup_output() {
    last_probe_ns = hal::monotonic_ns();
    auto res = read_kms_resources(fd);
    if (!res) return unexpected(res.error());
    auto s = select_kms_output(*res, options.request);
    if (!s) {
      if (s.error().code == ENODEV) return false;
      return unexpected(s.error());
    }
    sel = *s;
    const KmsConnector& c = res->connectors[size_t(sel.connector)];
    connector_name = kms_connector_name(c.type, c.type_id);
    connector_id = c.id;
    crtc_id = sel.crtc_id;
    mode = to_drm_mode(c.modes[size_t(sel.mode)]);
    width = mode.hdisplay, height = mode.vdisplay;
    if (!saved_crtc) {
      saved_crtc = drmModeGetCrtc(fd, crtc_id);
      saved_connector = connector_id;
    }
    if (atomic) {
      if (auto ok = setup_atomic(); !ok) {
        atomic = false;  // legacy fallback (e.g. no primary plane found)
      }
    }
    gs = gbm_surface_create(gbm, uint32_t(width), uint32_t(height), GBM_FORMAT_XRGB8888,
                            GBM_BO_USE_SCANOUT | GBM_BO_USE_RENDERING);
    if (!gs)
      return fail(ENOMEM, "kms: gbm_surface_create " + std::to_string(width) + "x" +
                              std::to_string(height) + " on " + device + " failed");
    es = eglCreateWindowSurface(dpy, config, reinterpret_cast<EGLNativeWindowType>(gs), nullptr);
    if (es == EGL_NO_SURFACE)
      return fail(ENOMEM, "kms: eglCreateWindowSurface failed (" + egl_error_name(eglGetError()) + ")");
    modeset_done = false;
    active = true;
    return true;
  }

  Result<void> setup_atomic() {
    plane_id = 0;
    drmModePlaneRes* planes = drmModeGetPlaneResources(fd);
    if (!planes) return fail(ENODEV, "kms: no plane resources");
    for (uint32_t i = 0; i < planes->count_planes && !plane_id; ++i) {
      drmModePlane* p = drmModeGetPlane(fd, planes->planes[i]);
      if (!p) continue;
      bool found = false;
      const uint64_t type = property_value(fd, p->plane_id, DRM_MODE_OBJECT_PLANE, "type", &found);
      if ((p->possible_crtcs & (1u << sel.crtc_index)) && found && type == DRM_PLANE_TYPE_PRIMARY)
        plane_id = p->plane_id;
      drmModeFreePlane(p);
    }
    drmModeFreePlaneResources(planes);
    if (!plane_id) return fail(ENODEV, "kms: no primary plane for the CRTC");
    prop.conn_crtc = property_id(fd, connector_id, DRM_MODE_OBJECT_CONNECTOR, "CRTC_ID");
    prop.crtc_mode = property_id(fd, crtc_id, DRM_MODE_OBJECT_CRTC, "MODE_ID");
    prop.crtc_active = property_id(fd, crtc_id, DRM_MODE_OBJECT_CRTC, "ACTIVE");
    const uint32_t pl = DRM_MODE_OBJECT_PLANE;
    prop.fb = property_id(fd, plane_id, pl, "FB_ID");
    prop.crtc = property_id(fd, plane_id, pl, "CRTC_ID");
    prop.src_x = property_id(fd, plane_id, pl, "SRC_X");
    prop.src_y = property_id(fd, plane_id, pl, "SRC_Y");
    prop.src_w = property_id(fd, plane_id, pl, "SRC_W");
    prop.src_h = property_id(fd, plane_id, pl, "SRC_H");
    prop.crtc_x = property_id(fd, plane_id, pl, "CRTC_X");
    prop.crtc_y = property_id(fd, plane_id, pl, "CRTC_Y");
    prop.crtc_w = property_id(fd, plane_id, pl, "CRTC_W");
    prop.crtc_h = property_id(fd, plane_id, pl, "CRTC_H");
    if (!prop.conn_crtc || !prop.crtc_mode || !prop.crtc_active || !prop.fb || !prop.crtc)
      return fail(ENODEV, "kms: atomic properties missing");
    if (drmModeCreatePropertyBlob(fd, &mode, sizeof mode, &mode_blob) != 0)
      return fail(errno, "kms: cannot create the mode blob");
    return {};
  }

  void teardown_output() {
    if (!active) return;
    (void)wait_flip();  // on timeout the buffers are released regardless
    if (dpy != EGL_NO_DISPLAY) eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx);
    if (es != EGL_NO_SURFACE) eglDestroySurface(dpy, es);
    es = EGL_NO_SURFACE;
    if (shown) gbm_surface_release_buffer(gs, shown);
    if (pending) gbm_surface_release_buffer(gs, pending);
    shown = pending = nullptr;
    if (gs) gbm_surface_destroy(gs);  // destroys the buffers, which removes their framebuffers
    gs = nullptr;
    if (mode_blob) drmModeDestroyPropertyBlob(fd, mode_blob);
    mode_blob = 0;
    active = false;
  }

  void restore_crtc() {
    if (saved_crtc && saved_crtc->crtc_id == crtc_id && saved_crtc->mode_valid) {
      drmModeSetCrtc(fd, saved_crtc->crtc_id, saved_crtc->buffer_id, saved_crtc->x, saved_crtc->y,
                     &saved_connector, 1, &saved_crtc->mode);
    } else if (atomic && plane_id) {
      drmModeAtomicReq* req = drmModeAtomicAlloc();
      drmModeAtomicAddProperty(req, connector_id, prop.conn_crtc, 0);
      drmModeAtomicAddProperty(req, crtc_id, prop.crtc_active, 0);
      drmModeAtomicAddProperty(req, crtc_id, prop.crtc_mode, 0);
      drmModeAtomicAddProperty(req, plane_id, prop.fb, 0);
      drmModeAtomicAddProperty(req, plane_id, prop.crtc, 0);
      drmModeAtomicCommit(fd, req, DRM_MODE_ATOMIC_ALLOW_MODESET, nullptr);
      drmModeAtomicFree(req);
    } else {
      drmModeSetCrtc(fd, crtc_id, 0, 0, 0, nullptr, 0, nullptr);
    }
  }

  // Waits for the queued flip; the buffer it replaced goes back to GBM.
  Result<void> wait_flip() {
    drmEventContext ev{};
    ev.version = 2;
    ev.page_flip_handler = on_page_flip;
    while (flip_pending) {
      pollfd p{fd, POLLIN, 0};
      const int r = poll(&p, 1, kFlipTimeoutMs);
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) {
        flip_pending = false;  // give up on this flip rather than block the sink forever
        return fail(ETIMEDOUT, "kms: no page-flip event from " + device + " within 1 s");
      }
      drmHandleEvent(fd, &ev);
    }
    if (pending) {
      if (shown) gbm_surface_release_buffer(gs, shown);
      shown = pending;
      pending = nullptr;
    }
    return {};
  }

  Result<uint32_t> framebuffer(gbm_bo* bo) {
    if (auto* f = static_cast<BoFb*>(gbm_bo_get_user_data(bo))) return f->fb;
    uint32_t handles[4] = {}, pitches[4] = {}, offsets[4] = {}, fb = 0;
    const int planes = gbm_bo_get_plane_count(bo);
    for (int i = 0; i < planes && i < 4; ++i) {
      handles[i] = gbm_bo_get_handle_for_plane(bo, i).u32;
      pitches[i] = gbm_bo_get_stride_for_plane(bo, i);
      offsets[i] = gbm_bo_get_offset(bo, i);
    }
    const uint32_t w = gbm_bo_get_width(bo), h = gbm_bo_get_height(bo);
    if (drmModeAddFB2(fd, w, h, gbm_bo_get_format(bo), handles, pitches, offsets, &fb, 0) != 0 &&
        drmModeAddFB(fd, w, h, 24, 32, gbm_bo_get_stride(bo), gbm_bo_get_handle(bo).u32, &fb) != 0)
      return fail(errno, "kms: cannot add a framebuffer for a " + std::to_string(w) + "x" +
                             std::to_string(h) + " GBM buffer");
    gbm_bo_set_user_data(bo, new BoFb{fd, fb}, destroy_bo_fb);
    return fb;
  }

  void add_plane(drmModeAtomicReq* req, uint32_t fb) {
    drmModeAtomicAddProperty(req, plane_id, prop.fb, fb);
    drmModeAtomicAddProperty(req, plane_id, prop.crtc, crtc_id);
    drmModeAtomicAddProperty(req, plane_id, prop.src_x, 0);
    drmModeAtomicAddProperty(req, plane_id, prop.src_y, 0);
    drmModeAtomicAddProperty(req, plane_id, prop.src_w, uint64_t(width) << 16);  // Q16.16
    drmModeAtomicAddProperty(req, plane_id, prop.src_h, uint64_t(height) << 16);
    drmModeAtomicAddProperty(req, plane_id, prop.crtc_x, 0);
    drmModeAtomicAddProperty(req, plane_id, prop.crtc_y, 0);
    drmModeAtomicAddProperty(req, plane_id, prop.crtc_w, uint64_t(width));
    drmModeAtomicAddProperty(req, plane_id, prop.crtc_h, uint64_t(height));
  }

  Result<void> present(gbm_bo* bo, uint32_t fb) {
    if (!modeset_done) {
      int r;
      if (atomic) {
        drmModeAtomicReq* req = drmModeAtomicAlloc();
        drmModeAtomicAddProperty(req, connector_id, prop.conn_crtc, crtc_id);
        drmModeAtomicAddProperty(req, crtc_id, prop.crtc_mode, mode_blob);
        drmModeAtomicAddProperty(req, crtc_id, prop.crtc_active, 1);
        add_plane(req, fb);
        r = drmModeAtomicCommit(fd, req, DRM_MODE_ATOMIC_ALLOW_MODESET, nullptr);
        drmModeAtomicFree(req);
      } else {
        r = drmModeSetCrtc(fd, crtc_id, fb, 0, 0, &connector_id, 1, &mode);
      }
      if (r != 0) {
        gbm_surface_release_buffer(gs, bo);
        return fail(errno, "kms: modeset of " + connector_name + " " + mode.name + " failed" +
                               (errno == EACCES ? " (not DRM master: is another compositor running?)" : ""));
      }
      if (shown) gbm_surface_release_buffer(gs, shown);
      shown = bo;
      modeset_done = true;
      return {};
    }
    int r;
    if (atomic) {
      drmModeAtomicReq* req = drmModeAtomicAlloc();
      add_plane(req, fb);
      r = drmModeAtomicCommit(fd, req, DRM_MODE_ATOMIC_NONBLOCK | DRM_MODE_PAGE_FLIP_EVENT, &flip_pending);
      drmModeAtomicFree(req);
    } else {
      r = drmModePageFlip(fd, crtc_id, fb, DRM_MODE_PAGE_FLIP_EVENT, &flip_pending);
    }
    if (r != 0) {
      gbm_surface_release_buffer(gs, bo);
      return fail(errno, "kms: page flip on " + connector_name + " failed");
    }
    flip_pending = true;
    pending = bo;
    return {};
  }
};

KmsBackend::KmsBackend(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
KmsBackend::~KmsBackend() = default;
int KmsBackend::width() const { return impl_->width; }
int KmsBackend::height() const { return impl_->height; }

Result<std::unique_ptr<KmsBackend>> KmsBackend::create(const KmsOptions& options) {
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  if (auto ok = impl->init(); !ok) return unexpected(ok.error());
  return std::unique_ptr<KmsBackend>(new KmsBackend(std::move(impl)));
}

std::string KmsBackend::describe() const {
  const Impl& m = *impl_;
  if (!m.active) return "";
  return m.connector_name + " " + std::to_string(m.width) + "x" + std::to_string(m.height) + "@" +
         std::to_string(m.mode.vrefresh) + (m.atomic ? " atomic" : " legacy") + " on " + m.device;
}

void KmsBackend::make_current() { eglMakeCurrent(impl_->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, impl_->ctx); }
void KmsBackend::release_current() {
  eglMakeCurrent(impl_->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
}

Result<bool> KmsBackend::begin_frame() {
  Impl& m = *impl_;
  const bool event = m.hotplug_event();
  const bool reprobe = !m.active && hal::monotonic_ns() - m.last_probe_ns > kReprobeNs;
  if (event || reprobe) {
    auto res = read_kms_resources(m.fd);
    if (!res) return unexpected(res.error());
    auto s = select_kms_output(*res, m.options.request);
    bool same = false;
    if (s && m.active) {
      const KmsConnector& c = res->connectors[size_t(s->connector)];
      const drmModeModeInfo mode = to_drm_mode(c.modes[size_t(s->mode)]);
      same = c.id == m.connector_id && s->crtc_id == m.crtc_id &&
             mode.hdisplay == m.mode.hdisplay && mode.vdisplay == m.mode.vdisplay &&
             mode.clock == m.mode.clock;
    }
    m.last_probe_ns = hal::monotonic_ns();
    if (!same && (s || m.active)) {
      m.teardown_output();
      auto up = m.setup_output();
      if (!up) return unexpected(up.error());
    }
  }
  if (!m.active) return false;
  if (!eglMakeCurrent(m.dpy, m.es, m.es, m.ctx))
    return fail(EIO, "kms: eglMakeCurrent failed (" + egl_error_name(eglGetError()) + ")");
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glViewport(0, 0, m.width, m.height);
  return true;
}

Result<void> KmsBackend::end_frame() {
  Impl& m = *impl_;
  if (!m.active) return {};
  if (!eglSwapBuffers(m.dpy, m.es))
    return fail(EIO, "kms: eglSwapBuffers failed (" + egl_error_name(eglGetError()) + ")");
  gbm_bo* bo = gbm_surface_lock_front_buffer(m.gs);
  if (!bo) return fail(EIO, "kms: gbm_surface_lock_front_buffer failed");
  auto fb = m.framebuffer(bo);
  if (!fb) {
    gbm_surface_release_buffer(m.gs, bo);
    return unexpected(fb.error());
  }
  if (auto ok = m.wait_flip(); !ok) {  // at most one flip in flight
    gbm_surface_release_buffer(m.gs, bo);
    return ok;
  }
  return m.present(bo, *fb);
}

}  // namespace facet::output::display
