#pragma once
// The .fmodel file (version 1), all little-endian, no padding:
//   "FMDL" | u32 version = 1 | u32 payload size | u32 CRC-32 of the payload | payload
// payload:
//   u32 K | u32 E (= 53) | u32 L (= 68) | u32 C (= 34) | u32 V | u32 T
//   E × (u8 n, n bytes)               expression names, must equal kIctExpressionNames
//   u32 landmark_vertices[L] | u32 contour_vertices[C]      ICT vertex indices
//   f32 landmark mean[3L] | identity[K][3L] | expression[E][3L] | offsets Δ[3L]   (mm)
//   f32 contour mean[3C] | identity[K][3C] | expression[E][3C]
//   f32 contour_fractions[17]
//   f32 positions[3V] | u8 parts[V] | u32 triangles[3T]
//   E × (u32 n, u32 vertex[n] ascending, f32 delta[3n])
// and nothing after. Limits (checked before any allocation): K ≤ 200, V ≤ 200000, T ≤ 400000.

#include <cstdint>
#include <vector>

#include "facet/tracker/face_model.h"

namespace facet::tracker {

inline constexpr uint32_t kFmodelVersion = 1;
inline constexpr uint32_t kFmodelMaxIdentity = 200;
inline constexpr uint32_t kFmodelMaxVertices = 200000;
inline constexpr uint32_t kFmodelMaxTriangles = 400000;

struct FmodelCodec {
  static std::vector<uint8_t> serialize(const FaceModel& m);
  static Result<FaceModel> parse(std::span<const uint8_t> bytes, std::string_view what);
  // Computes the normals (and anything else derived) after the members are filled.
  static void finish(FaceModel& m);
  // Mutable access for the converter and the calibration.
  static PointBasis& landmarks(FaceModel& m) { return m.landmarks_; }
  static PointBasis& contour(FaceModel& m) { return m.contour_; }
  static Eigen::VectorXd& offsets(FaceModel& m) { return m.offsets_; }
  static std::array<double, kNumJawLandmarks>& fractions(FaceModel& m) { return m.contour_fractions_; }
  static std::vector<uint32_t>& landmark_vertices(FaceModel& m) { return m.landmark_vertices_; }
  static std::vector<uint32_t>& contour_vertices(FaceModel& m) { return m.contour_vertices_; }
  static std::vector<float>& positions(FaceModel& m) { return m.positions_; }
  static std::vector<uint32_t>& triangles(FaceModel& m) { return m.triangles_; }
  static std::vector<uint8_t>& parts(FaceModel& m) { return m.parts_; }
  static std::vector<uint32_t>& expr_begin(FaceModel& m) { return m.expr_begin_; }
  static std::vector<uint32_t>& expr_vertices(FaceModel& m) { return m.expr_vertices_; }
  static std::vector<float>& expr_deltas(FaceModel& m) { return m.expr_deltas_; }
};

}  // namespace facet::tracker
