#pragma once
// A procedural avatar for renderer tests that must not depend on the shared data: an ellipsoid
// "head" with two eyeballs, and one smooth local bump per ARKit shape at a known centre.

#include <array>

#include "facet/output/display/avatar_mesh.h"

namespace facet::test {

struct TestMesh {
  output::display::AvatarMesh mesh;
  // Where shape s pushes the surface (head frame, mm) and how far its influence reaches.
  std::array<std::array<float, 3>, tracker::kNumBlendshapes> centres{};
  float radius_mm = 0;
};

TestMesh make_test_mesh();

}  // namespace facet::test
