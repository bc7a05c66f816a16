#pragma once
// AvatarMesh: the geometry the avatar renderer draws (DESIGN §3, §6), independent of where it came
// from (the ICT head of face.fmodel through face_model_avatar.h, or a procedural mesh in tests).
//
// What it represents: a neutral triangle mesh in the head frame of DESIGN §2 (x toward the
// subject's left, y up, z out of the face, millimetres, origin at the midpoint of the outer eye
// corners), a material per vertex, and one SPARSE delta per ARKit blendshape (DESIGN §3 order):
// the displacement of the vertices that shape moves at weight 1.
//
// AvatarBlender: the CPU blending of those deltas (positions and normals) into a preallocated
// interleaved buffer, the form the renderer uploads. Only the shapes with a non-zero weight cost
// anything, and only on the vertices they touch.
//
// Ownership: both own their arrays. Thread safety: an AvatarMesh is plain data; an AvatarBlender is
// used by one thread at a time (blend() writes its buffer). Real time: blend() allocates nothing.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "facet/hal/error.h"
#include "facet/tracker/track_result.h"

namespace facet::output::display {

// Surface materials; the renderer turns each into an albedo and a specular strength.
enum class Material : uint8_t {
  kSkin = 0,
  kLips,
  kMouthInterior,  // mouth socket: dark, so an open jaw reads as a hole
  kGumsTongue,
  kTeeth,
  kEyeSocket,
  kSclera,
  kIris,
  kPupil,
  kHair,  // unused by the ICT head; for test meshes and future assets
};
inline constexpr int kNumMaterials = 10;

// The vertices one blendshape moves and by how much at weight 1.
struct SparseDelta {
  std::vector<uint32_t> vertices;  // ascending vertex indices
  std::vector<float> offsets;      // x y z per entry of `vertices`, mm
  // Optional (empty or x y z per entry of `vertices`): the change of the vertex normal at weight
  // 1, used when the mesh carries `normals` (a decimated mesh keeps its source's shading).
  std::vector<float> normal_offsets;
};

struct AvatarMesh {
  std::vector<float> positions;      // V × 3, neutral, mm, head frame
  std::vector<uint32_t> triangles;   // T × 3
  std::vector<Material> materials;   // V
  // Optional (empty or V entries): how far each vertex's albedo is mixed from its material toward
  // the lips' (0..1) — a soft lip border on a mesh without textures.
  std::vector<float> lip_weight;
  // Optional (empty or V entries): for the outer shell of an eyeball, the cosine of the angle
  // between the vertex's direction from the eyeball centre and the gaze axis; the fragment shader
  // paints iris and pupil from it (crisp circles on a coarse sphere). < -1 for other vertices.
  std::vector<float> eye_cos;
  // Optional (empty or V entries): the eyeball a vertex belongs to, 0 none, 1 the subject's left,
  // 2 the right. The renderer turns those vertices and their normals about eye_centres[side - 1]
  // by the gaze the eyeLook* weights carry (renderer.h eye_gaze_from_weights).
  std::vector<uint8_t> eyeball;
  std::array<std::array<float, 3>, 2> eye_centres{};  // left, right eyeball's centre, mm, head frame
  // Optional (empty or V × 3): neutral unit vertex normals. Empty: AvatarBlender computes them and
  // their per-shape changes from the triangles; set: it uses these and the shapes' normal_offsets.
  std::vector<float> normals;
  std::array<SparseDelta, tracker::kNumBlendshapes> shapes;  // ARKit order

  int num_vertices() const { return int(positions.size() / 3); }
  int num_triangles() const { return int(triangles.size() / 3); }
  // Checks sizes, index ranges and ascending delta indices; EINVAL naming the field otherwise.
  Result<void> validate() const;
};

// Area-weighted unit vertex normals of `positions` over `triangles` (V × 3 into `normals`, which
// must already have that size). Vertices on no triangle get (0, 0, 1).
void compute_normals(std::span<const float> positions, std::span<const uint32_t> triangles,
                     std::span<float> normals);

// Position and normal deltas of one shape, merged: per entry 6 floats (dx dy dz dnx dny dnz).
struct BlendShape {
  std::vector<uint32_t> vertices;
  std::vector<float> deltas;
};

class AvatarBlender {
 public:
  // Interleaved vertex layout of buffer(): position (3 floats, mm) then normal (3 floats).
  static constexpr int kFloatsPerVertex = 6;

  // Precomputes the neutral normals and, per shape, the normal change at weight 1 (the normals of
  // neutral + delta minus the neutral ones, kept where they change by more than 1e-4), so that
  // blend() is linear in the weights — or takes them from mesh.normals and the shapes'
  // normal_offsets when the mesh carries normals. Requires mesh.validate().
  explicit AvatarBlender(const AvatarMesh& mesh);

  // buffer() = neutral + Σ w_s · delta_s over the shapes with |w_s| > 1e-4 (weights as given; the
  // caller clamps). Normals are left unnormalised (the shader normalises).
  void blend(std::span<const float, tracker::kNumBlendshapes> weights);

  std::span<const float> buffer() const { return buffer_; }
  std::span<const float> neutral() const { return neutral_; }
  const BlendShape& shape(int s) const { return shapes_[size_t(s)]; }
  int num_vertices() const { return int(neutral_.size() / kFloatsPerVertex); }

 private:
  std::vector<float> neutral_;  // V × 6
  std::vector<float> buffer_;   // V × 6
  std::array<BlendShape, tracker::kNumBlendshapes> shapes_;
};

}  // namespace facet::output::display
