#pragma once
// GLSL ES 1.00 sources of the avatar renderer (GLES 2.0: VC4 on the Pi Zero 2 W has nothing newer).

namespace facet::output::display::shaders {

// Common lighting: wrapped diffuse key + fill, soft Blinn specular, red-tinted terminator (a cheap
// stand-in for subsurface scattering), cool rim. Eye space is GL's (+z toward the viewer).
inline constexpr const char* kAvatarFragment = R"(
#ifdef GL_FRAGMENT_PRECISION_HIGH
precision highp float;
#else
precision mediump float;
#endif
varying vec3 v_pos;
varying vec3 v_normal;
varying vec4 v_material;
varying float v_eye;
uniform vec3 u_key_dir;
uniform vec3 u_fill_dir;
void main() {
  vec3 n = normalize(v_normal);
  vec3 v = normalize(-v_pos);
  if (dot(n, v) < 0.0) n = -n;  // two-sided: interior surfaces (mouth) face away from their normals
  const float wrap = 0.4;
  float ndl = dot(n, u_key_dir);
  float key = max((ndl + wrap) / (1.0 + wrap), 0.0);
  float fill = max((dot(n, u_fill_dir) + wrap) / (1.0 + wrap), 0.0);
  float terminator = key - max(ndl, 0.0);
  vec3 h = normalize(u_key_dir + v);
  // x^28 and x^3 by multiplications: pow() is exp2(log2()) in llvmpipe, two polynomials a pixel.
  float s1 = max(dot(n, h), 0.0), s2 = s1 * s1, s4 = s2 * s2, s8 = s4 * s4, s16 = s8 * s8;
  float spec = s16 * s8 * s4 * v_material.a;
  float r1 = 1.0 - max(dot(n, v), 0.0);
  float rim = r1 * r1 * r1;
  vec3 albedo = v_material.rgb;
  if (v_eye > -1.0) {  // eyeball shell: iris (≈ 29° around the gaze axis) with a darker limbus, pupil
    float iris = smoothstep(0.862, 0.878, v_eye);
    vec3 iris_col = mix(vec3(0.06, 0.12, 0.16), vec3(0.22, 0.36, 0.42), smoothstep(0.88, 0.95, v_eye));
    albedo = mix(albedo, iris_col, iris);
    albedo = mix(albedo, vec3(0.015), smoothstep(0.979, 0.984, v_eye));
  }
  vec3 c = albedo * (0.10 + 0.80 * key + 0.25 * fill)
         + albedo * vec3(0.55, 0.12, 0.06) * terminator
         + vec3(spec)
         + 0.12 * rim * vec3(0.55, 0.65, 0.85);
  gl_FragColor = vec4(sqrt(clamp(c, 0.0, 1.0)), 1.0);  // linear → display, gamma ≈ 2
}
)";

// Prepended to both avatar vertex shaders: an eyeball's vertex (a_eyeball 1 = the subject's left,
// 2 = right, 0 = not an eyeball) turned about its centre by its gaze rotation (head frame), after
// blending and before the head pose.
inline constexpr const char* kEyeballTurn = R"(
attribute float a_eyeball;
uniform mat3 u_eye_rot_l;
uniform mat3 u_eye_rot_r;
uniform vec3 u_eye_centre_l;
uniform vec3 u_eye_centre_r;
void turn_eyeball(inout vec3 pos, inout vec3 nrm) {
  if (a_eyeball < 0.5) return;
  bool right = a_eyeball > 1.5;
  vec3 c = right ? u_eye_centre_r : u_eye_centre_l;
  mat3 r = right ? u_eye_rot_r : u_eye_rot_l;
  pos = c + r * (pos - c);
  nrm = r * nrm;
}
)";

// CPU blending: positions and normals arrive blended in the dynamic buffer.
inline constexpr const char* kAvatarVertexCpu = R"(
attribute vec3 a_position;
attribute vec3 a_normal;
attribute vec4 a_material;
attribute float a_eye;
uniform mat4 u_model_view;
uniform mat3 u_normal_matrix;
uniform mat4 u_projection;
varying vec3 v_pos;
varying vec3 v_normal;
varying vec4 v_material;
varying float v_eye;
void main() {
  vec3 pos = a_position;
  vec3 nrm = a_normal;
  turn_eyeball(pos, nrm);
  vec4 p = u_model_view * vec4(pos, 1.0);
  v_pos = p.xyz;
  v_normal = u_normal_matrix * nrm;
  v_material = a_material;
  v_eye = a_eye;
  gl_Position = u_projection * p;
}
)";

// GPU blending: the neutral mesh is static; the vertex shader adds up to 16 weighted deltas read
// from a float texture (per shape: a block of rows of positions, then one of normals).
inline constexpr const char* kAvatarVertexGpu = R"(
attribute vec3 a_position;
attribute vec3 a_normal;
attribute vec4 a_material;
attribute float a_eye;
attribute vec2 a_texel;  // (column + 0.5) / width, row inside a shape's block
uniform mat4 u_model_view;
uniform mat3 u_normal_matrix;
uniform mat4 u_projection;
uniform sampler2D u_deltas;
uniform vec4 u_shapes[16];  // weight, first position row, first normal row, unused
uniform float u_inv_height;
varying vec3 v_pos;
varying vec3 v_normal;
varying vec4 v_material;
varying float v_eye;
void main() {
  vec3 pos = a_position;
  vec3 nrm = a_normal;
  for (int i = 0; i < 16; ++i) {
    vec4 s = u_shapes[i];
    if (s.x != 0.0) {
      pos += s.x * texture2D(u_deltas, vec2(a_texel.x, (a_texel.y + s.y + 0.5) * u_inv_height)).xyz;
      nrm += s.x * texture2D(u_deltas, vec2(a_texel.x, (a_texel.y + s.z + 0.5) * u_inv_height)).xyz;
    }
  }
  turn_eyeball(pos, nrm);
  vec4 p = u_model_view * vec4(pos, 1.0);
  v_pos = p.xyz;
  v_normal = u_normal_matrix * nrm;
  v_material = a_material;
  v_eye = a_eye;
  gl_Position = u_projection * p;
}
)";

// Picture-in-picture: the camera's luma plane on a quad.
inline constexpr const char* kPipVertex = R"(
attribute vec2 a_corner;  // 0..1
varying vec2 v_uv;
void main() {
  v_uv = vec2(a_corner.x, 1.0 - a_corner.y);  // image row 0 at the top
  gl_Position = vec4(a_corner * 2.0 - 1.0, 0.0, 1.0);
}
)";
inline constexpr const char* kPipFragment = R"(
precision mediump float;
varying vec2 v_uv;
uniform sampler2D u_luma;
void main() {
  float y = texture2D(u_luma, v_uv).r;
  gl_FragColor = vec4(y, y, y, 1.0);
}
)";

// Landmarks as round points, positions in image pixels.
inline constexpr const char* kPointVertex = R"(
attribute vec2 a_pixel;
uniform vec2 u_inv_size;
uniform float u_point_size;
void main() {
  vec2 q = a_pixel * u_inv_size;
  gl_Position = vec4(q.x * 2.0 - 1.0, 1.0 - q.y * 2.0, 0.0, 1.0);
  gl_PointSize = u_point_size;
}
)";
inline constexpr const char* kPointFragment = R"(
precision mediump float;
void main() {
  vec2 d = gl_PointCoord - vec2(0.5);
  if (dot(d, d) > 0.25) discard;
  gl_FragColor = vec4(0.2, 1.0, 0.35, 1.0);
}
)";

}  // namespace facet::output::display::shaders
