// AvatarRenderer (renderer.h): GLES 2.0 drawing of the avatar, CPU or GPU blending, PiP.
#include "facet/output/display/renderer.h"

#include <GLES2/gl2.h>
#include <GLES2/gl2ext.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <initializer_list>
#include <numeric>
#include <string>
#include <vector>

#include "facet/hal/clock.h"
#include "gl_program.h"
#include "shaders.h"

namespace facet::output::display {
namespace {

// Albedo (linear RGB) and specular strength per Material.
constexpr float kMaterialTable[kNumMaterials][4] = {
    {0.78f, 0.52f, 0.42f, 0.10f},  // skin
    {0.62f, 0.25f, 0.25f, 0.16f},  // lips
    {0.16f, 0.03f, 0.04f, 0.00f},  // mouth interior
    {0.60f, 0.22f, 0.24f, 0.20f},  // gums, tongue
    {0.85f, 0.83f, 0.76f, 0.35f},  // teeth
    {0.30f, 0.12f, 0.10f, 0.00f},  // eye socket
    {0.88f, 0.86f, 0.84f, 0.45f},  // sclera
    {0.20f, 0.34f, 0.45f, 0.45f},  // iris
    {0.02f, 0.02f, 0.02f, 0.60f},  // pupil
    {0.08f, 0.06f, 0.05f, 0.05f},  // hair
};

constexpr int kDeltaTextureWidth = 1024;

// Column-major 4×4 and 3×3 as GL wants them.
struct Mat4 {
  float m[16] = {};
};

Mat4 perspective(float vfov_rad, float aspect, float near, float far) {
  const float f = 1.0f / std::tan(vfov_rad / 2);
  Mat4 p;
  p.m[0] = f / aspect;
  p.m[5] = f;
  p.m[10] = (far + near) / (near - far);
  p.m[11] = -1;
  p.m[14] = 2 * far * near / (near - far);
  return p;
}

// Head → OpenCV camera (R, t), then OpenCV camera → GL eye (y and z flipped).
void model_view(const AvatarInput& in, Mat4& mv, float nm[9]) {
  float w = in.rotation[0], x = in.rotation[1], y = in.rotation[2], z = in.rotation[3];
  const float len = std::sqrt(w * w + x * x + y * y + z * z);
  if (len > 1e-6f) {
    w /= len, x /= len, y /= len, z /= len;
  } else {
    w = 0, x = 1, y = 0, z = 0;  // degenerate: face the camera
  }
  const float r[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
                         {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
                         {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}};
  const float flip[3] = {1, -1, -1};
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) {
      mv.m[col * 4 + row] = flip[row] * r[row][col];
      nm[col * 3 + row] = flip[row] * r[row][col];
    }
    mv.m[12 + row] = flip[row] * in.translation_mm[size_t(row)];
    mv.m[row * 4 + 3] = 0;
  }
  mv.m[15] = 1;
}

// Column-major Ry(yaw) · Rx(−pitch) (renderer.h EyeGaze).
void gaze_rotation(const EyeGaze& g, float m[9]) {
  const float d = 3.14159265358979f / 180, cy = std::cos(g.yaw_deg * d), sy = std::sin(g.yaw_deg * d);
  const float cp = std::cos(g.pitch_deg * d), sp = std::sin(g.pitch_deg * d);
  const float r[3][3] = {{cy, -sy * sp, sy * cp}, {0, cp, sp}, {-sy, -cy * sp, cy * cp}};
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) m[col * 3 + row] = r[row][col];
}

void normalize3(float v[3]) {
  const float l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  v[0] /= l, v[1] /= l, v[2] /= l;
}

}  // namespace

std::array<EyeGaze, 2> eye_gaze_from_weights(std::span<const float, tracker::kNumBlendshapes> w) {
  static const auto at = [](const char* name) { return size_t(tracker::arkit_index(name)); };
  static const size_t out_l = at("eyeLookOutLeft"), in_l = at("eyeLookInLeft"), up_l = at("eyeLookUpLeft"),
                      down_l = at("eyeLookDownLeft"), out_r = at("eyeLookOutRight"), in_r = at("eyeLookInRight"),
                      up_r = at("eyeLookUpRight"), down_r = at("eyeLookDownRight");
  constexpr float kYaw = 30, kPitch = 25;  // weight 1, degrees (tracker gaze.h kEyeLookFull*)
  return {EyeGaze{kYaw * (w[out_l] - w[in_l]), kPitch * (w[up_l] - w[down_l])},
          EyeGaze{kYaw * (w[in_r] - w[out_r]), kPitch * (w[up_r] - w[down_r])}};
}

struct AvatarRenderer::Impl {
  RendererOptions options;
  AvatarBlender blender;
  int num_vertices = 0;
  GLsizei num_indices = 0;
  GLenum index_type = GL_UNSIGNED_SHORT;

  Program avatar, pip, points;
  GLuint static_vbo = 0, dynamic_vbo = 0, ibo = 0, delta_tex = 0;
  GLuint quad_vbo = 0, point_vbo = 0, luma_tex = 0;
  int luma_w = 0, luma_h = 0;
  std::vector<uint8_t> luma_scratch;  // contiguous copy when the frame's stride != width
  int delta_height = 0;
  std::array<int, tracker::kNumBlendshapes> pos_row{}, nrm_row{};
  std::array<float, 4 * kMaxGpuShapes> gpu_shapes{};
  std::array<float, 2 * tracker::kNumLandmarks> point_xy{};

  GLint a_position = -1, a_normal = -1, a_material = -1, a_eye = -1, a_eyeball = -1, a_texel = -1;
  GLint u_eye_rot[2] = {-1, -1}, u_eye_centre[2] = {-1, -1};
  std::array<std::array<float, 3>, 2> eye_centres{};
  GLint u_model_view = -1, u_normal_matrix = -1, u_projection = -1, u_key = -1, u_fill = -1;
  GLint u_deltas = -1, u_shapes = -1, u_inv_height = -1;

  explicit Impl(const AvatarMesh& mesh, const RendererOptions& o) : options(o), blender(mesh) {}
  int static_stride() const { return options.blend == BlendMode::kGpu ? 14 : 6; }

  ~Impl() {
    const GLuint buffers[] = {static_vbo, dynamic_vbo, ibo, quad_vbo, point_vbo};
    for (GLuint b : buffers)
      if (b) glDeleteBuffers(1, &b);
    if (delta_tex) glDeleteTextures(1, &delta_tex);
    if (luma_tex) glDeleteTextures(1, &luma_tex);
    for (const Program* p : {&avatar, &pip, &points})
      if (p->id) glDeleteProgram(p->id);
  }

  Result<void> init(const AvatarMesh& mesh) {
    num_vertices = mesh.num_vertices();
    const std::string ext = reinterpret_cast<const char*>(glGetString(GL_EXTENSIONS));
    if (num_vertices > 65535) {
      if (ext.find("GL_OES_element_index_uint") == std::string::npos)
        return fail(ENOTSUP, "renderer: " + std::to_string(num_vertices) +
                                 " vertices need GL_OES_element_index_uint");
      index_type = GL_UNSIGNED_INT;
    }
    const bool gpu = options.blend == BlendMode::kGpu;
    if (gpu) {
      GLint vtex = 0;
      glGetIntegerv(GL_MAX_VERTEX_TEXTURE_IMAGE_UNITS, &vtex);
      if (vtex < 1) return fail(ENOTSUP, "renderer: gpu blending: no vertex texture units");
      if (ext.find("GL_OES_texture_float") == std::string::npos)
        return fail(ENOTSUP, "renderer: gpu blending: GL_OES_texture_float missing");
    }
    auto prog = link({shaders::kEyeballTurn, gpu ? shaders::kAvatarVertexGpu : shaders::kAvatarVertexCpu},
                     shaders::kAvatarFragment, gpu ? "avatar-gpu" : "avatar-cpu");
    if (!prog) return unexpected(prog.error());
    avatar = *prog;
    auto pp = link({shaders::kPipVertex}, shaders::kPipFragment, "pip");
    if (!pp) return unexpected(pp.error());
    pip = *pp;
    auto pt = link({shaders::kPointVertex}, shaders::kPointFragment, "landmarks");
    if (!pt) return unexpected(pt.error());
    points = *pt;

    a_position = avatar.attr("a_position");
    a_normal = avatar.attr("a_normal");
    a_material = avatar.attr("a_material");
    a_eye = avatar.attr("a_eye");
    a_texel = avatar.attr("a_texel");
    a_eyeball = avatar.attr("a_eyeball");
    u_eye_rot[0] = avatar.uni("u_eye_rot_l"), u_eye_rot[1] = avatar.uni("u_eye_rot_r");
    u_eye_centre[0] = avatar.uni("u_eye_centre_l"), u_eye_centre[1] = avatar.uni("u_eye_centre_r");
    eye_centres = mesh.eye_centres;
    u_model_view = avatar.uni("u_model_view");
    u_normal_matrix = avatar.uni("u_normal_matrix");
    u_projection = avatar.uni("u_projection");
    u_key = avatar.uni("u_key_dir");
    u_fill = avatar.uni("u_fill_dir");
    u_deltas = avatar.uni("u_deltas");
    u_shapes = avatar.uni("u_shapes");
    u_inv_height = avatar.uni("u_inv_height");

    // Static per-vertex data: albedo + specular (4 floats), eye cosine (1), eyeball (1: 0, 1, 2),
    // and for GPU blending also the neutral position and normal (6) and the delta-texture
    // coordinate (2).
    const int stride = static_stride();
    std::vector<float> stat(size_t(num_vertices) * size_t(stride));
    const auto neutral = blender.neutral();
    const float* lips = kMaterialTable[int(Material::kLips)];
    for (int v = 0; v < num_vertices; ++v) {
      float* s = &stat[size_t(v) * size_t(stride)];
      const float* mat = kMaterialTable[int(mesh.materials[size_t(v)])];
      const float lw = mesh.lip_weight.empty() ? 0.0f : std::clamp(mesh.lip_weight[size_t(v)], 0.0f, 1.0f);
      for (int k = 0; k < 4; ++k) s[k] = mat[k] + lw * (lips[k] - mat[k]);
      s[4] = mesh.eye_cos.empty() ? -2.0f : mesh.eye_cos[size_t(v)];
      s[5] = mesh.eyeball.empty() ? 0.0f : float(mesh.eyeball[size_t(v)]);
      if (gpu) {
        std::memcpy(s + 6, &neutral[6 * size_t(v)], 6 * sizeof(float));
        s[12] = (float(v % kDeltaTextureWidth) + 0.5f) / float(kDeltaTextureWidth);
        s[13] = float(v / kDeltaTextureWidth);
      }
    }
    glGenBuffers(1, &static_vbo);
    glBindBuffer(GL_ARRAY_BUFFER, static_vbo);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(stat.size() * sizeof(float)), stat.data(), GL_STATIC_DRAW);
    if (!gpu) {
      glGenBuffers(1, &dynamic_vbo);
      glBindBuffer(GL_ARRAY_BUFFER, dynamic_vbo);
      glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(neutral.size() * sizeof(float)), neutral.data(),
                   GL_DYNAMIC_DRAW);
    }

    glGenBuffers(1, &ibo);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo);
    num_indices = GLsizei(mesh.triangles.size());
    if (index_type == GL_UNSIGNED_SHORT) {
      std::vector<uint16_t> idx(mesh.triangles.begin(), mesh.triangles.end());
      glBufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(idx.size() * 2), idx.data(), GL_STATIC_DRAW);
    } else {
      glBufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(mesh.triangles.size() * 4),
                   mesh.triangles.data(), GL_STATIC_DRAW);
    }

    if (gpu) build_delta_texture();

    const float quad[] = {0, 0, 1, 0, 0, 1, 1, 1};
    glGenBuffers(1, &quad_vbo);
    glBindBuffer(GL_ARRAY_BUFFER, quad_vbo);
    glBufferData(GL_ARRAY_BUFFER, sizeof quad, quad, GL_STATIC_DRAW);
    glGenBuffers(1, &point_vbo);
    glBindBuffer(GL_ARRAY_BUFFER, point_vbo);
    glBufferData(GL_ARRAY_BUFFER, sizeof point_xy, nullptr, GL_DYNAMIC_DRAW);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    if (GLenum e = glGetError(); e != GL_NO_ERROR)
      return fail(EIO, "renderer: GL error " + std::to_string(e) + " while building buffers");
    return {};
  }

  // One block of rows per non-empty shape for positions, one for normals (RGB float texels).
  void build_delta_texture() {
    const int rows = (num_vertices + kDeltaTextureWidth - 1) / kDeltaTextureWidth;
    int next = 0;
    for (int s = 0; s < tracker::kNumBlendshapes; ++s) {
      if (blender.shape(s).vertices.empty()) {
        pos_row[size_t(s)] = nrm_row[size_t(s)] = -1;
        continue;
      }
      pos_row[size_t(s)] = next;
      nrm_row[size_t(s)] = next + rows;
      next += 2 * rows;
    }
    delta_height = std::max(next, 1);
    std::vector<float> tex(size_t(kDeltaTextureWidth) * size_t(delta_height) * 3, 0.0f);
    for (int s = 0; s < tracker::kNumBlendshapes; ++s) {
      if (pos_row[size_t(s)] < 0) continue;
      const BlendShape& b = blender.shape(s);
      for (size_t i = 0; i < b.vertices.size(); ++i) {
        const size_t v = b.vertices[i];
        const size_t col = v % kDeltaTextureWidth, row = v / kDeltaTextureWidth;
        float* p = &tex[((size_t(pos_row[size_t(s)]) + row) * kDeltaTextureWidth + col) * 3];
        float* n = &tex[((size_t(nrm_row[size_t(s)]) + row) * kDeltaTextureWidth + col) * 3];
        std::memcpy(p, &b.deltas[6 * i], 3 * sizeof(float));
        std::memcpy(n, &b.deltas[6 * i + 3], 3 * sizeof(float));
      }
    }
    glGenTextures(1, &delta_tex);
    glBindTexture(GL_TEXTURE_2D, delta_tex);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB, kDeltaTextureWidth, delta_height, 0, GL_RGB, GL_FLOAT,
                 tex.data());
    glBindTexture(GL_TEXTURE_2D, 0);
  }

  // The kMaxGpuShapes largest |weights| (others dropped: an approximation documented in renderer.h).
  void choose_gpu_shapes(std::span<const float, tracker::kNumBlendshapes> w) {
    std::array<int, tracker::kNumBlendshapes> order;
    int n = 0;
    for (int s = 0; s < tracker::kNumBlendshapes; ++s)
      if (std::fabs(w[size_t(s)]) > 1e-4f && pos_row[size_t(s)] >= 0) order[size_t(n++)] = s;
    const int keep = std::min(n, kMaxGpuShapes);
    std::partial_sort(order.begin(), order.begin() + keep, order.begin() + n,
                      [&](int a, int b) { return std::fabs(w[size_t(a)]) > std::fabs(w[size_t(b)]); });
    gpu_shapes.fill(0.0f);
    for (int i = 0; i < keep; ++i) {
      const int s = order[size_t(i)];
      gpu_shapes[size_t(4 * i)] = w[size_t(s)];
      gpu_shapes[size_t(4 * i + 1)] = float(pos_row[size_t(s)]);
      gpu_shapes[size_t(4 * i + 2)] = float(nrm_row[size_t(s)]);
    }
  }

  void draw_pip(const AvatarInput& in, int width, int height) {
    const hal::Frame& f = *in.pip_frame;
    const hal::LumaView& l = f.luma;
    if (!luma_tex || luma_w != l.width || luma_h != l.height) {  // once per frame size
      if (!luma_tex) glGenTextures(1, &luma_tex);
      glBindTexture(GL_TEXTURE_2D, luma_tex);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_LUMINANCE, l.width, l.height, 0, GL_LUMINANCE,
                   GL_UNSIGNED_BYTE, nullptr);
      luma_w = l.width, luma_h = l.height;
      luma_scratch.resize(l.stride == l.width ? 0 : size_t(l.width) * size_t(l.height));
    }
    glBindTexture(GL_TEXTURE_2D, luma_tex);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    const uint8_t* src = l.data;
    if (l.stride != l.width) {  // GLES 2 has no UNPACK_ROW_LENGTH
      for (int y = 0; y < l.height; ++y)
        std::memcpy(&luma_scratch[size_t(y) * size_t(l.width)], l.data + size_t(y) * size_t(l.stride),
                    size_t(l.width));
      src = luma_scratch.data();
    }
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, l.width, l.height, GL_LUMINANCE, GL_UNSIGNED_BYTE, src);

    const int pw = std::max(16, int(float(width) * options.pip_fraction));
    const int ph = std::max(16, pw * l.height / std::max(1, l.width));
    const int margin = std::max(4, width / 80);
    const int px = width - pw - margin, py = margin;  // bottom-right (GL origin is bottom-left)
    const int border = std::max(1, width / 640);
    glDisable(GL_DEPTH_TEST);
    glEnable(GL_SCISSOR_TEST);
    glScissor(px - border, py - border, pw + 2 * border, ph + 2 * border);
    glClearColor(0.85f, 0.85f, 0.85f, 1);
    glClear(GL_COLOR_BUFFER_BIT);
    glDisable(GL_SCISSOR_TEST);
    glViewport(px, py, pw, ph);

    glUseProgram(pip.id);
    glActiveTexture(GL_TEXTURE0);
    glUniform1i(pip.uni("u_luma"), 0);
    const GLint corner = pip.attr("a_corner");
    glBindBuffer(GL_ARRAY_BUFFER, quad_vbo);
    glEnableVertexAttribArray(GLuint(corner));
    glVertexAttribPointer(GLuint(corner), 2, GL_FLOAT, GL_FALSE, 0, nullptr);
    glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
    glDisableVertexAttribArray(GLuint(corner));

    if (in.pip_landmarks) {
      for (int k = 0; k < tracker::kNumLandmarks; ++k) {
        point_xy[size_t(2 * k)] = (*in.pip_landmarks)[size_t(k)].x;
        point_xy[size_t(2 * k + 1)] = (*in.pip_landmarks)[size_t(k)].y;
      }
      glUseProgram(points.id);
      glUniform2f(points.uni("u_inv_size"), 1.0f / float(l.width), 1.0f / float(l.height));
      glUniform1f(points.uni("u_point_size"), std::max(2.0f, float(pw) / 110.0f));
      const GLint a = points.attr("a_pixel");
      glBindBuffer(GL_ARRAY_BUFFER, point_vbo);
      glBufferSubData(GL_ARRAY_BUFFER, 0, sizeof point_xy, point_xy.data());
      glEnableVertexAttribArray(GLuint(a));
      glVertexAttribPointer(GLuint(a), 2, GL_FLOAT, GL_FALSE, 0, nullptr);
      glDrawArrays(GL_POINTS, 0, tracker::kNumLandmarks);
      glDisableVertexAttribArray(GLuint(a));
    }
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    glViewport(0, 0, width, height);
  }
};

AvatarRenderer::AvatarRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
AvatarRenderer::~AvatarRenderer() = default;
BlendMode AvatarRenderer::blend_mode() const { return impl_->options.blend; }

Result<std::unique_ptr<AvatarRenderer>> AvatarRenderer::create(const AvatarMesh& mesh,
                                                               const RendererOptions& options) {
  if (auto ok = mesh.validate(); !ok) return unexpected(ok.error());
  if (!glGetString(GL_VERSION)) return fail(ENODEV, "renderer: no current GL context");
  auto impl = std::make_unique<Impl>(mesh, options);
  if (auto ok = impl->init(mesh); !ok) return unexpected(ok.error());
  return std::unique_ptr<AvatarRenderer>(new AvatarRenderer(std::move(impl)));
}

Result<void> AvatarRenderer::draw(const AvatarInput& in, int width, int height) {
  Impl& m = *impl_;
  const bool gpu = m.options.blend == BlendMode::kGpu;
  int64_t t0 = hal::monotonic_ns();
  if (gpu)
    m.choose_gpu_shapes(in.weights);
  else
    m.blender.blend(in.weights);
  int64_t t1 = hal::monotonic_ns();

  glViewport(0, 0, width, height);
  const auto& bg = m.options.background;
  glClearColor(std::sqrt(bg[0]), std::sqrt(bg[1]), std::sqrt(bg[2]), 1);
  glClearDepthf(1);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  // Back faces culled: half the head's triangles never reach llvmpipe's rasteriser. The ICT mesh
  // is wound counter-clockwise seen from where it is visible, the mouth socket's and eye
  // sockets' faces looking inward (DESIGN §6, docs/display.md).
  if (m.options.cull_back_faces) {
    glEnable(GL_CULL_FACE);
    glCullFace(GL_BACK);
    glFrontFace(GL_CCW);
  } else {
    glDisable(GL_CULL_FACE);
  }
  glDisable(GL_BLEND);

  glUseProgram(m.avatar.id);
  Mat4 mv;
  float nm[9];
  model_view(in, mv, nm);
  const float pi = 3.14159265358979f;
  const Mat4 proj = perspective(m.options.vertical_fov_deg * pi / 180, float(width) / float(height),
                                50.0f, 5000.0f);
  glUniformMatrix4fv(m.u_model_view, 1, GL_FALSE, mv.m);
  glUniformMatrix3fv(m.u_normal_matrix, 1, GL_FALSE, nm);
  glUniformMatrix4fv(m.u_projection, 1, GL_FALSE, proj.m);
  float key[3] = {-0.45f, 0.55f, 0.70f}, fill[3] = {0.70f, -0.05f, 0.55f};  // GL eye space
  normalize3(key);
  normalize3(fill);
  glUniform3fv(m.u_key, 1, key);
  glUniform3fv(m.u_fill, 1, fill);
  const auto gaze = m.options.turn_eyes ? eye_gaze_from_weights(in.weights) : std::array<EyeGaze, 2>{};
  for (int e = 0; e < 2; ++e) {
    float r[9];
    gaze_rotation(gaze[size_t(e)], r);
    glUniformMatrix3fv(m.u_eye_rot[e], 1, GL_FALSE, r);
    glUniform3fv(m.u_eye_centre[e], 1, m.eye_centres[size_t(e)].data());
  }

  glBindBuffer(GL_ARRAY_BUFFER, m.static_vbo);
  const GLsizei sstride = GLsizei(m.static_stride() * sizeof(float));
  glEnableVertexAttribArray(GLuint(m.a_material));
  glVertexAttribPointer(GLuint(m.a_material), 4, GL_FLOAT, GL_FALSE, sstride, nullptr);
  glEnableVertexAttribArray(GLuint(m.a_eye));
  glVertexAttribPointer(GLuint(m.a_eye), 1, GL_FLOAT, GL_FALSE, sstride,
                        reinterpret_cast<void*>(4 * sizeof(float)));
  glEnableVertexAttribArray(GLuint(m.a_eyeball));
  glVertexAttribPointer(GLuint(m.a_eyeball), 1, GL_FLOAT, GL_FALSE, sstride,
                        reinterpret_cast<void*>(5 * sizeof(float)));
  if (gpu) {
    glUniform4fv(m.u_shapes, kMaxGpuShapes, m.gpu_shapes.data());
    glUniform1f(m.u_inv_height, 1.0f / float(m.delta_height));
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, m.delta_tex);
    glUniform1i(m.u_deltas, 0);
    glVertexAttribPointer(GLuint(m.a_position), 3, GL_FLOAT, GL_FALSE, sstride,
                          reinterpret_cast<void*>(6 * sizeof(float)));
    glVertexAttribPointer(GLuint(m.a_normal), 3, GL_FLOAT, GL_FALSE, sstride,
                          reinterpret_cast<void*>(9 * sizeof(float)));
    glEnableVertexAttribArray(GLuint(m.a_texel));
    glVertexAttribPointer(GLuint(m.a_texel), 2, GL_FLOAT, GL_FALSE, sstride,
                          reinterpret_cast<void*>(12 * sizeof(float)));
  } else {
    const auto buf = m.blender.buffer();
    glBindBuffer(GL_ARRAY_BUFFER, m.dynamic_vbo);
    glBufferSubData(GL_ARRAY_BUFFER, 0, GLsizeiptr(buf.size() * sizeof(float)), buf.data());
    const GLsizei dstride = GLsizei(AvatarBlender::kFloatsPerVertex * sizeof(float));
    glVertexAttribPointer(GLuint(m.a_position), 3, GL_FLOAT, GL_FALSE, dstride, nullptr);
    glVertexAttribPointer(GLuint(m.a_normal), 3, GL_FLOAT, GL_FALSE, dstride,
                          reinterpret_cast<void*>(3 * sizeof(float)));
  }
  glEnableVertexAttribArray(GLuint(m.a_position));
  glEnableVertexAttribArray(GLuint(m.a_normal));
  int64_t t2 = hal::monotonic_ns();

  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ibo);
  glDrawElements(GL_TRIANGLES, m.num_indices, m.index_type, nullptr);
  glDisableVertexAttribArray(GLuint(m.a_position));
  glDisableVertexAttribArray(GLuint(m.a_normal));
  glDisableVertexAttribArray(GLuint(m.a_material));
  glDisableVertexAttribArray(GLuint(m.a_eye));
  glDisableVertexAttribArray(GLuint(m.a_eyeball));
  if (gpu) glDisableVertexAttribArray(GLuint(m.a_texel));
  glBindBuffer(GL_ARRAY_BUFFER, 0);

  if (in.pip_frame && !in.pip_frame->luma.empty()) m.draw_pip(in, width, height);
  int64_t t3 = hal::monotonic_ns();
  times_.blend_us = float(t1 - t0) / 1000.0f;
  times_.upload_us = float(t2 - t1) / 1000.0f;
  times_.draw_us = float(t3 - t2) / 1000.0f;
  if (GLenum e = glGetError(); e != GL_NO_ERROR)
    return fail(EIO, "renderer: GL error 0x" + std::to_string(e) + " while drawing");
  return {};
}

}  // namespace facet::output::display
