#pragma once
// The avatar mesh of the ICT head: FaceModel (tracker/runtime/include/facet/tracker/face_model.h, the
// converted face.fmodel) → AvatarMesh (avatar_mesh.h).
//
//  - geometry, triangles: the model's render mesh as is (mm, head frame);
//  - materials from the part tags: face and head → skin, mixed toward lips inside the outer lip
//    contour (landmarks 48–59, in x/y; a 3 mm soft border); mouth socket → dark interior; gums and
//    tongue; teeth; eye sockets; eyeballs: ICT's outer eye shell (README "sclera" range) → sclera
//    with eye_cos for the shader's iris and pupil, the inner sphere ("iris" range) → dark;
//  - one delta per ARKit shape (DESIGN §3 mapping, kArkitFromIct): the ICT expression delta, or for
//    the two shapes ARKit merges (browInnerUp, cheekPuff: the MEAN of _L and _R) the SUM of both
//    deltas — the mean's inverse: ARKit weight w means ict_L = ict_R = w. tongueOut has none.
// Thread safety: pure functions.

#include <string>

#include "facet/hal/error.h"
#include "facet/output/display/avatar_mesh.h"
#include "facet/tracker/face_model.h"

namespace facet::output::display {

Result<AvatarMesh> avatar_mesh_from_model(const tracker::FaceModel& model);

// Loads `path` (or, when empty, the shipped tracker/models/face.fmodel of this source tree) and
// converts it. Errors name the file.
Result<AvatarMesh> load_avatar_mesh(const std::string& path);

// The shipped face model path compiled into this build.
std::string shipped_face_model_path();

}  // namespace facet::output::display
