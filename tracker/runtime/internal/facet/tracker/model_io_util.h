#pragma once
// The pieces the float (model_io.cpp) and fixed-point (fixed_model_io.cpp) cascade files share:
// box mappings, the header, the points and tests (byte_io.h does the bytes).
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <vector>

#include "facet/hal/error.h"
#include "facet/tracker/byte_io.h"
#include "facet/tracker/regressor.h"

namespace facet::tracker::io {

// The two box mappings of a model (box_to_shape, landmark_box_to_box): 3 f32 each.
inline void put_boxes(Writer& w, const BoxToShape& a, const BoxToShape& b) {
  for (const BoxToShape* m : {&a, &b}) {
    w.put(m->scale);
    w.put(m->dx);
    w.put(m->dy);
  }
}
inline void get_boxes(Reader& r, BoxToShape& a, BoxToShape& b) {
  for (BoxToShape* m : {&a, &b}) {
    r.get(m->scale);
    r.get(m->dx);
    r.get(m->dy);
  }
}
inline bool boxes_valid(const BoxToShape& a, const BoxToShape& b) {
  for (const BoxToShape* m : {&a, &b})
    if (!std::isfinite(m->scale) || !std::isfinite(m->dx) || !std::isfinite(m->dy) || m->scale <= 0) return false;
  return true;
}

// Magic (8 bytes, already checked by the caller or here), u32 version, u32 header word count and
// the N header words of a model file; errors name `what`.
template <size_t N>
Result<void> get_header(Reader& r, const char (&magic)[8], const char* kind, uint32_t version, uint32_t (&h)[N],
                        const std::string& what) {
  char m[8];
  for (char& c : m)
    if (!r.get(c)) return fail(EINVAL, what + ": truncated header");
  if (std::memcmp(m, magic, 8) != 0) return fail(EINVAL, what + ": not a facet " + kind + " (magic)");
  uint32_t v = 0, words = 0;
  if (!r.get(v) || !r.get(words)) return fail(EINVAL, what + ": truncated header");
  if (v != version) return fail(EINVAL, what + ": unsupported version " + std::to_string(v));
  if (words != N) return fail(EINVAL, what + ": header word count " + std::to_string(words));
  for (uint32_t& x : h)
    if (!r.get(x)) return fail(EINVAL, what + ": truncated header");
  return {};
}

// The shape-indexed points (3 u16 corners + 3 weights) and fern tests (2 u16 + threshold) of a model
// file, for the float and the fixed-point point/test types alike. Sizes were checked by the caller.
template <typename Point>
void put_points(Writer& w, const std::vector<Point>& points) {
  for (const Point& p : points) {
    for (const auto& c : p.corner) w.put(c);
    for (const auto& v : p.weight) w.put(v);
  }
}
template <typename Test>
void put_tests(Writer& w, const std::vector<Test>& tests) {
  for (const Test& t : tests) {
    w.put(t.a);
    w.put(t.b);
    w.put(t.threshold);
  }
}
template <typename Point>
void get_points(Reader& r, std::vector<Point>& points, size_t n) {
  points.resize(n);
  for (Point& p : points) {
    for (auto& c : p.corner) r.get(c);
    for (auto& w : p.weight) r.get(w);
  }
}
template <typename Test>
void get_tests(Reader& r, std::vector<Test>& tests, size_t n) {
  tests.resize(n);
  for (Test& t : tests) {
    r.get(t.a);
    r.get(t.b);
    r.get(t.threshold);
  }
}

// A file must be exactly its header (`header_end` bytes), its tables and the CRC-32, and the CRC
// must match; errors name `what`.
inline Result<void> check_size_and_crc(std::span<const uint8_t> bytes, size_t header_end, size_t tables,
                                       const std::string& what) {
  const size_t expect = header_end + tables + 4;
  if (bytes.size() != expect)
    return fail(EINVAL, what + ": size " + std::to_string(bytes.size()) + " != " + std::to_string(expect) +
                            " expected from the counts");
  if (!crc_ok(bytes)) return fail(EINVAL, what + ": checksum mismatch");
  return {};
}

// The counts both cascade headers start with: kind, stages, ferns, depth, points, dim.
template <typename Model>
void set_counts(Model& m, const uint32_t* h) {
  m.kind = ShapeKind(h[0]);
  m.stages = int(h[1]);
  m.ferns = int(h[2]);
  m.depth = int(h[3]);
  m.points = int(h[4]);
  m.dim = int(h[5]);
}

}  // namespace facet::tracker::io
