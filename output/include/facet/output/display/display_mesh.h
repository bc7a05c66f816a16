#pragma once
// The display level of detail of an avatar mesh, built once at load (docs/display.md "Mesh for
// display"): what the renderer draws instead of the full ICT head, because on llvmpipe every
// triangle costs set-up and rasterisation even where it ends up hidden.
//
//  - drops the triangles that can never be seen: the inner eyeball spheres (Material::kPupil:
//    ICT's inner sphere, enclosed by the opaque outer shell, face_model_avatar.h);
//  - decimates by half-edge collapses (a vertex merged into a neighbour, so every kept vertex keeps
//    its own position and blendshape deltas exactly), ordered by a quadric error (Garland-Heckbert)
//    and allowed only where it changes neither the look nor the animation: both vertices of the
//    same material and lip weight, not on an open border or a material border, not on an eyeball
//    shell, not the most displaced vertex of a shape, and the removed vertex's motion under every
//    blendshape reproduced by the surface left in its place (within `max_motion_error_mm`). The face's moving regions (lips, eyelids, brows) are therefore kept
//    nearly whole; rigid or static parts (teeth, gums, the back of the head) thin out;
//  - orders the triangles for vertex locality (llvmpipe shades vertices in batches, with a small
//    cache) and renumbers the vertices in order of first use; the deltas are re-indexed.
//
// Thread safety: pure function. Cost: ≈ 0.5 s CPU for the ICT head here (once, at start-up).

#include <string>

#include "facet/hal/error.h"
#include "facet/output/display/avatar_mesh.h"

namespace facet::output::display {

struct DisplayMeshOptions {
  bool drop_enclosed = true;  // the inner eyeball spheres (kPupil)
  bool decimate = true;
  // Quadric error bound of one collapse (root of the summed squared distances to the original
  // planes around it), mm: skin and eyes ...
  float max_error_mm = 1.0f;
  // ... the mouth socket, gums and tongue (seen only through the lips) ...
  float max_interior_error_mm = 1.5f;
  // ... and the teeth: millimetre features whose edges show in every smile (at 1 mm the gaps
  // between the upper incisors turned into dark notches at 1280×720).
  float max_teeth_error_mm = 0.15f;
  // Animation: the largest difference, over all blendshapes, between the delta of the removed
  // vertex and the delta the surface left in its place interpolates there, mm (skin, eyes, teeth /
  // mouth socket, gums, tongue) ...
  float max_motion_error_mm = 0.2f;
  float max_interior_motion_error_mm = 0.4f;
  // ... and a looser bound on the difference to the delta of the vertex it merges into.
  float max_delta_diff_mm = 1.5f;
  float max_interior_delta_diff_mm = 3.0f;
  bool reorder = true;  // vertex-locality order + first-use numbering
};

struct DisplayMeshStats {
  int vertices_in = 0, triangles_in = 0;
  int dropped_triangles = 0;  // never visible
  int collapses = 0;
  int vertices = 0, triangles = 0;
};

// Requires full.validate(). The result validates and has the same shapes (re-indexed).
Result<AvatarMesh> make_display_mesh(const AvatarMesh& full, const DisplayMeshOptions& options = {},
                                     DisplayMeshStats* stats = nullptr);

// load_avatar_mesh(path) (face_model_avatar.h: "" = the shipped face model), then the above.
Result<AvatarMesh> load_display_mesh(const std::string& path, const DisplayMeshOptions& options = {},
                                     DisplayMeshStats* stats = nullptr);

}  // namespace facet::output::display
