// The display level of detail of an avatar mesh (display_mesh.h).
#include "facet/output/display/display_mesh.h"

#include "facet/output/display/face_model_avatar.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numeric>
#include <queue>
#include <vector>

namespace facet::output::display {
namespace {

using Vec3 = std::array<double, 3>;

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

// Symmetric 4×4 plane quadric: Σ (n·p + d)² over the planes it holds.
struct Quadric {
  std::array<double, 10> q{};  // a00 a01 a02 a03 a11 a12 a13 a22 a23 a33
  void add_plane(const Vec3& n, double d) {
    const double v[4] = {n[0], n[1], n[2], d};
    int k = 0;
    for (int i = 0; i < 4; ++i)
      for (int j = i; j < 4; ++j) q[size_t(k++)] += v[i] * v[j];
  }
  void add(const Quadric& o) {
    for (size_t k = 0; k < q.size(); ++k) q[k] += o.q[k];
  }
  double eval(const Vec3& p) const {
    const double x = p[0], y = p[1], z = p[2];
    return q[0] * x * x + 2 * q[1] * x * y + 2 * q[2] * x * z + 2 * q[3] * x + q[4] * y * y +
           2 * q[5] * y * z + 2 * q[6] * y + q[7] * z * z + 2 * q[8] * z + q[9];
  }
};

// Seen only through the lips, no small features: the looser bounds (the teeth have their own).
bool interior(Material m) { return m == Material::kMouthInterior || m == Material::kGumsTongue; }

// 4√3 · area / Σ edge² : 1 for an equilateral triangle, → 0 for a sliver.
double quality(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 e0 = sub(b, a), e1 = sub(c, b), e2 = sub(a, c);
  const double s = dot(e0, e0) + dot(e1, e1) + dot(e2, e2);
  return s > 0 ? 2 * std::sqrt(3.0) * norm(cross(e0, sub(c, a))) / s : 0;
}

class Decimator {
 public:
  Decimator(const AvatarMesh& m, const DisplayMeshOptions& o, std::vector<uint8_t>& tri_alive)
      : m_(m), o_(o), alive_(tri_alive) {
    const size_t v = size_t(m.num_vertices());
    tris_.assign(m.triangles.begin(), m.triangles.end());
    vtris_.resize(v);
    for (size_t t = 0; t < alive_.size(); ++t)
      if (alive_[t])
        for (int k = 0; k < 3; ++k) vtris_[tris_[3 * t + size_t(k)]].push_back(uint32_t(t));
    pos_.resize(v);
    for (size_t i = 0; i < v; ++i) pos_[i] = {m.positions[3 * i], m.positions[3 * i + 1], m.positions[3 * i + 2]};
    build_deltas();
    build_quadrics_and_locks();
    removed_.assign(v, 0);
    stamp_.assign(v, 0);
  }

  int run() {
    for (uint32_t u = 0; u < uint32_t(pos_.size()); ++u) push_around(u);
    int collapses = 0;
    while (!heap_.empty()) {
      const Candidate c = heap_.top();
      heap_.pop();
      if (removed_[c.u] || removed_[c.v] || stamp_[c.u] != c.stamp_u || stamp_[c.v] != c.stamp_v) continue;
      if (!valid(c.u, c.v)) continue;
      collapse(c.u, c.v);
      ++collapses;
    }
    return collapses;
  }

 private:
  struct Candidate {
    double cost;
    uint32_t u, v, stamp_u, stamp_v;
    bool operator<(const Candidate& o) const { return cost > o.cost; }  // min-heap
  };

  // Per vertex, the (shape, delta) pairs of every shape that moves it, by ascending shape.
  void build_deltas() {
    const size_t v = pos_.size();
    std::vector<uint32_t> count(v + 1, 0);
    for (const SparseDelta& d : m_.shapes)
      for (uint32_t i : d.vertices) ++count[i + 1];
    std::partial_sum(count.begin(), count.end(), count.begin());
    delta_begin_ = count;
    delta_shape_.resize(count[v]);
    delta_.resize(3 * size_t(count[v]));
    std::vector<uint32_t> fill(count.begin(), count.end() - 1);
    for (size_t s = 0; s < m_.shapes.size(); ++s) {
      const SparseDelta& d = m_.shapes[s];
      for (size_t i = 0; i < d.vertices.size(); ++i) {
        const uint32_t at = fill[d.vertices[i]]++;
        delta_shape_[at] = uint8_t(s);
        for (int k = 0; k < 3; ++k) delta_[3 * size_t(at) + size_t(k)] = d.offsets[3 * i + size_t(k)];
      }
    }
  }

  // max over shapes |delta_s(a) − delta_s(b)|, mm (a shape missing at a vertex moves it by 0).
  float delta_diff(uint32_t a, uint32_t b) const {
    uint32_t i = delta_begin_[a], j = delta_begin_[b];
    const uint32_t ie = delta_begin_[a + 1], je = delta_begin_[b + 1];
    float worst = 0;
    while (i < ie || j < je) {
      const int sa = i < ie ? delta_shape_[i] : 999, sb = j < je ? delta_shape_[j] : 999;
      const int s = std::min(sa, sb);
      float d[3] = {0, 0, 0};
      if (sa == s) {
        for (int k = 0; k < 3; ++k) d[k] += delta_[3 * size_t(i) + size_t(k)];
        ++i;
      }
      if (sb == s) {
        for (int k = 0; k < 3; ++k) d[k] -= delta_[3 * size_t(j) + size_t(k)];
        ++j;
      }
      worst = std::max(worst, std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]));
    }
    return worst;
  }

  // How badly the surface left after removing u moves where u was: u's position is projected on
  // the nearest of the triangles that replace its fan, and every shape's delta interpolated there
  // (barycentric) is compared with u's own; the worst difference over the shapes, mm.
  float motion_error(uint32_t u, uint32_t v) {
    double best = 1e30;
    std::array<uint32_t, 3> tri{};
    std::array<double, 3> bary{};
    for (uint32_t t : vtris_[u]) {
      if (!alive_[t]) continue;
      const uint32_t* x = &tris_[3 * size_t(t)];
      if (x[0] == v || x[1] == v || x[2] == v) continue;
      std::array<uint32_t, 3> y{x[0], x[1], x[2]};
      for (uint32_t& k : y)
        if (k == u) k = v;
      std::array<double, 3> b;
      const double d = closest_on_triangle(pos_[u], pos_[y[0]], pos_[y[1]], pos_[y[2]], b);
      if (d < best) best = d, tri = y, bary = b;
    }
    if (best >= 1e30) return 1e30f;
    acc_.fill(0.0f);
    for (int k = 0; k < 3; ++k)
      for (uint32_t i = delta_begin_[tri[size_t(k)]]; i < delta_begin_[tri[size_t(k)] + 1]; ++i)
        for (int j = 0; j < 3; ++j) acc_[3 * size_t(delta_shape_[i]) + size_t(j)] += float(bary[size_t(k)]) * delta_[3 * size_t(i) + size_t(j)];
    for (uint32_t i = delta_begin_[u]; i < delta_begin_[u + 1]; ++i)
      for (int j = 0; j < 3; ++j) acc_[3 * size_t(delta_shape_[i]) + size_t(j)] -= delta_[3 * size_t(i) + size_t(j)];
    float worst = 0;
    for (size_t s = 0; s < acc_.size(); s += 3)
      worst = std::max(worst, acc_[s] * acc_[s] + acc_[s + 1] * acc_[s + 1] + acc_[s + 2] * acc_[s + 2]);
    return std::sqrt(worst);
  }

  // Distance from p to triangle abc and the barycentric coordinates of the closest point.
  static double closest_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c,
                                    std::array<double, 3>& bary) {
    const Vec3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
    const double d00 = dot(ab, ab), d01 = dot(ab, ac), d11 = dot(ac, ac);
    const double d20 = dot(ap, ab), d21 = dot(ap, ac), den = d00 * d11 - d01 * d01;
    if (den <= 1e-18) return 1e30;
    double w1 = (d11 * d20 - d01 * d21) / den, w2 = (d00 * d21 - d01 * d20) / den;
    // Outside: clamp to the triangle (good enough for the nearly planar fans checked here).
    w1 = std::clamp(w1, 0.0, 1.0), w2 = std::clamp(w2, 0.0, 1.0);
    if (w1 + w2 > 1) {
      const double s = w1 + w2;
      w1 /= s, w2 /= s;
    }
    bary = {1 - w1 - w2, w1, w2};
    const Vec3 q{a[0] + w1 * ab[0] + w2 * ac[0], a[1] + w1 * ab[1] + w2 * ac[1], a[2] + w1 * ab[2] + w2 * ac[2]};
    return norm(sub(p, q));
  }

  void build_quadrics_and_locks() {
    const size_t v = pos_.size();
    quadric_.assign(v, {});
    locked_.assign(v, 0);
    // Open borders: edges used by one live triangle. Material borders: a triangle whose vertices
    // differ in material or lip weight locks all three. Eyeball shells carry eye_cos: locked.
    std::vector<std::pair<uint64_t, uint32_t>> edges;
    edges.reserve(3 * alive_.size());
    for (size_t t = 0; t < alive_.size(); ++t) {
      if (!alive_[t]) continue;
      const uint32_t* x = &tris_[3 * t];
      const Vec3 n = cross(sub(pos_[x[1]], pos_[x[0]]), sub(pos_[x[2]], pos_[x[0]]));
      const double len = norm(n);
      if (len > 1e-12) {
        const Vec3 u{n[0] / len, n[1] / len, n[2] / len};
        Quadric q;
        q.add_plane(u, -dot(u, pos_[x[0]]));
        for (int k = 0; k < 3; ++k) quadric_[x[k]].add(q);
      }
      bool border = false;
      for (int k = 1; k < 3; ++k)
        border |= m_.materials[x[k]] != m_.materials[x[0]] ||
                  std::fabs(lip(x[k]) - lip(x[0])) > 0.02f;
      for (int k = 0; k < 3; ++k) {
        if (border || (!m_.eye_cos.empty() && m_.eye_cos[x[k]] > -1.5f)) locked_[x[k]] = 1;
        const uint32_t a = x[k], b = x[(k + 1) % 3];
        edges.push_back({(uint64_t(std::min(a, b)) << 32) | std::max(a, b), uint32_t(t)});
      }
    }
    // Each shape's most displaced vertex: the display mesh keeps every shape's full amplitude.
    for (const SparseDelta& d : m_.shapes) {
      float best = 0;
      size_t at = SIZE_MAX;
      for (size_t i = 0; i < d.vertices.size(); ++i) {
        const float* o = &d.offsets[3 * i];
        const float l = o[0] * o[0] + o[1] * o[1] + o[2] * o[2];
        if (l > best) best = l, at = i;
      }
      if (at != SIZE_MAX) locked_[d.vertices[at]] = 1;
    }
    std::sort(edges.begin(), edges.end());
    for (size_t i = 0; i < edges.size();) {
      size_t j = i;
      while (j < edges.size() && edges[j].first == edges[i].first) ++j;
      if (j - i == 1) locked_[uint32_t(edges[i].first >> 32)] = locked_[uint32_t(edges[i].first)] = 1;
      i = j;
    }
  }

  float lip(uint32_t v) const { return m_.lip_weight.empty() ? 0.0f : m_.lip_weight[v]; }

  // The vertices sharing a live triangle with `u`, into `out` (sorted, unique).
  void neighbours(uint32_t u, std::vector<uint32_t>& out) const {
    out.clear();
    for (uint32_t t : vtris_[u]) {
      if (!alive_[t]) continue;
      for (int k = 0; k < 3; ++k)
        if (tris_[3 * t + size_t(k)] != u) out.push_back(tris_[3 * t + size_t(k)]);
    }
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  }

  void push_around(uint32_t v) {
    neighbours(v, around_);
    for (uint32_t w : around_) {
      push(w, v);
      push(v, w);
    }
  }

  // Candidate: remove u, merging it into v.
  void push(uint32_t u, uint32_t v) {
    if (locked_[u] || removed_[u] || removed_[v]) return;
    if (m_.materials[u] != m_.materials[v] || std::fabs(lip(u) - lip(v)) > 0.02f) return;
    const bool in = interior(m_.materials[u]);
    Quadric q = quadric_[u];
    q.add(quadric_[v]);
    const double cost = std::max(0.0, q.eval(pos_[v]));
    const double limit = m_.materials[u] == Material::kTeeth ? o_.max_teeth_error_mm
                         : in                                 ? o_.max_interior_error_mm
                                                              : o_.max_error_mm;
    if (cost > limit * limit) return;
    if (delta_diff(u, v) > (in ? o_.max_interior_delta_diff_mm : o_.max_delta_diff_mm)) return;
    heap_.push({cost, u, v, stamp_[u], stamp_[v]});
  }

  bool valid(uint32_t u, uint32_t v) {
    // Link condition: the common neighbours of u and v are exactly the apexes of the triangles
    // on edge uv (else the collapse pinches the surface).
    std::vector<uint32_t>& nu = scratch_nb_;
    neighbours(u, nu);
    neighbours(v, scratch_nv_);
    if (!std::binary_search(nu.begin(), nu.end(), v)) return false;
    int common = 0;
    for (uint32_t w : nu) common += std::binary_search(scratch_nv_.begin(), scratch_nv_.end(), w);
    int shared = 0;
    for (uint32_t t : vtris_[u]) {
      if (!alive_[t]) continue;
      const uint32_t* x = &tris_[3 * size_t(t)];
      if (x[0] == v || x[1] == v || x[2] == v) ++shared;
    }
    if (shared != 2 || common != 2) return false;
    // The fan around u may have changed since the candidate was queued: motion checked now.
    const bool in = interior(m_.materials[u]);
    if (motion_error(u, v) > (in ? o_.max_interior_motion_error_mm : o_.max_motion_error_mm)) return false;
    // No triangle flips, none degenerates into a sliver.
    for (uint32_t t : vtris_[u]) {
      if (!alive_[t]) continue;
      const uint32_t* x = &tris_[3 * size_t(t)];
      if (x[0] == v || x[1] == v || x[2] == v) continue;
      Vec3 p[3], q[3];
      for (int k = 0; k < 3; ++k) p[k] = q[k] = pos_[x[k]];
      for (int k = 0; k < 3; ++k)
        if (x[k] == u) q[k] = pos_[v];
      const Vec3 n0 = cross(sub(p[1], p[0]), sub(p[2], p[0])), n1 = cross(sub(q[1], q[0]), sub(q[2], q[0]));
      const double l0 = norm(n0), l1 = norm(n1);
      if (l1 < 1e-9 || dot(n0, n1) < 0.5 * l0 * l1) return false;
      const double q1 = quality(q[0], q[1], q[2]);
      if (q1 < 0.2 && q1 < quality(p[0], p[1], p[2])) return false;
    }
    return true;
  }

  void collapse(uint32_t u, uint32_t v) {
    for (uint32_t t : vtris_[u]) {
      if (!alive_[t]) continue;
      uint32_t* x = &tris_[3 * size_t(t)];
      if (x[0] == v || x[1] == v || x[2] == v) {
        alive_[t] = 0;
        continue;
      }
      for (int k = 0; k < 3; ++k)
        if (x[k] == u) x[k] = v;
      vtris_[v].push_back(t);
    }
    vtris_[u].clear();
    removed_[u] = 1;
    // Only v's quadric changed: the candidates with v go stale and are queued again; the others
    // keep their cost (their fans are re-checked when they are popped, valid()).
    quadric_[v].add(quadric_[u]);
    ++stamp_[v];
    push_around(v);
  }

 public:
  const std::vector<uint32_t>& triangles() const { return tris_; }

 private:
  const AvatarMesh& m_;
  const DisplayMeshOptions& o_;
  std::vector<uint8_t>& alive_;
  std::vector<uint32_t> tris_;
  std::vector<std::vector<uint32_t>> vtris_;
  std::vector<Vec3> pos_;
  std::vector<Quadric> quadric_;
  std::vector<uint8_t> locked_, removed_;
  std::vector<uint32_t> stamp_;
  std::vector<uint32_t> delta_begin_;
  std::vector<uint8_t> delta_shape_;
  std::vector<float> delta_;
  std::priority_queue<Candidate> heap_;
  std::vector<uint32_t> scratch_nb_, scratch_nv_, around_;
  std::array<float, 3 * tracker::kNumBlendshapes> acc_{};
};

// Draw order: the occluders first (skin, then the eyes in front of their sockets, then the
// mouth's contents front to back), so that llvmpipe's early depth test rejects the fragments of
// what lies behind them before shading.
int draw_rank(Material m) {
  switch (m) {
    case Material::kSkin:
    case Material::kLips:
    case Material::kHair: return 0;
    case Material::kSclera:
    case Material::kIris:
    case Material::kPupil: return 1;
    case Material::kEyeSocket: return 2;
    case Material::kTeeth: return 3;
    case Material::kGumsTongue: return 4;
    case Material::kMouthInterior: return 5;
  }
  return 6;
}

// Interleaves the low 10 bits of x, y, z.
uint32_t morton3(uint32_t x, uint32_t y, uint32_t z) {
  auto spread = [](uint32_t a) {
    a &= 0x3ff;
    a = (a | (a << 16)) & 0x030000ff;
    a = (a | (a << 8)) & 0x0300f00f;
    a = (a | (a << 4)) & 0x030c30c3;
    a = (a | (a << 2)) & 0x09249249;
    return a;
  };
  return spread(x) | (spread(y) << 1) | (spread(z) << 2);
}

}  // namespace

Result<AvatarMesh> make_display_mesh(const AvatarMesh& full, const DisplayMeshOptions& o,
                                     DisplayMeshStats* stats) {
  if (auto ok = full.validate(); !ok) return unexpected(ok.error());
  const size_t nv = size_t(full.num_vertices()), nt = size_t(full.num_triangles());
  std::vector<uint8_t> alive(nt, 1);
  int dropped = 0;
  if (o.drop_enclosed)
    for (size_t t = 0; t < nt; ++t) {
      const uint32_t* x = &full.triangles[3 * t];
      if (full.materials[x[0]] == Material::kPupil && full.materials[x[1]] == Material::kPupil &&
          full.materials[x[2]] == Material::kPupil)
        alive[t] = 0, ++dropped;
    }
  std::vector<uint32_t> tris(full.triangles);
  int collapses = 0;
  if (o.decimate) {
    Decimator d(full, o, alive);
    collapses = d.run();
    tris = d.triangles();
  }

  // Live triangles by draw_rank(), then in Morton order of their centroids (neighbours in space →
  // neighbours in the index stream: llvmpipe shades the vertices of a batch of indices once).
  std::vector<uint32_t> order;
  for (size_t t = 0; t < nt; ++t)
    if (alive[t]) order.push_back(uint32_t(t));
  if (o.reorder) {
    float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
    for (size_t i = 0; i < nv; ++i)
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], full.positions[3 * i + size_t(k)]);
        hi[k] = std::max(hi[k], full.positions[3 * i + size_t(k)]);
      }
    std::vector<uint64_t> key(nt, 0);
    for (uint32_t t : order) {
      uint32_t q[3];
      for (int k = 0; k < 3; ++k) {
        float c = 0;
        for (int j = 0; j < 3; ++j) c += full.positions[3 * size_t(tris[3 * t + size_t(j)]) + size_t(k)];
        q[k] = uint32_t(std::clamp((c / 3 - lo[k]) / std::max(hi[k] - lo[k], 1e-6f) * 1023.0f, 0.0f, 1023.0f));
      }
      key[t] = (uint64_t(draw_rank(full.materials[tris[3 * t]])) << 32) | morton3(q[0], q[1], q[2]);
    }
    std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return key[a] < key[b]; });
  }

  // Vertices in order of first use; unused ones dropped.
  std::vector<uint32_t> remap(nv, UINT32_MAX), old_of;
  AvatarMesh out;
  out.triangles.reserve(3 * order.size());
  for (uint32_t t : order)
    for (int k = 0; k < 3; ++k) {
      uint32_t& r = remap[tris[3 * t + size_t(k)]];
      if (r == UINT32_MAX) r = uint32_t(old_of.size()), old_of.push_back(tris[3 * t + size_t(k)]);
      out.triangles.push_back(r);
    }
  const size_t kv = old_of.size();
  out.positions.resize(3 * kv);
  out.materials.resize(kv);
  if (!full.lip_weight.empty()) out.lip_weight.resize(kv);
  if (!full.eye_cos.empty()) out.eye_cos.resize(kv);
  if (!full.eyeball.empty()) out.eyeball.resize(kv);
  out.eye_centres = full.eye_centres;
  for (size_t i = 0; i < kv; ++i) {
    const uint32_t s = old_of[i];
    std::memcpy(&out.positions[3 * i], &full.positions[3 * size_t(s)], 3 * sizeof(float));
    out.materials[i] = full.materials[s];
    if (!out.lip_weight.empty()) out.lip_weight[i] = full.lip_weight[s];
    if (!out.eye_cos.empty()) out.eye_cos[i] = full.eye_cos[s];
    if (!out.eyeball.empty()) out.eyeball[i] = full.eyeball[s];
  }
  // Normals and their per-shape changes come from the full mesh (a coarser mesh's own normals
  // would shade it facetted): the kept vertices keep the full mesh's shading exactly.
  const AvatarBlender source(full);
  const auto neutral = source.neutral();
  out.normals.resize(3 * kv);
  for (size_t i = 0; i < kv; ++i)
    std::memcpy(&out.normals[3 * i], &neutral[AvatarBlender::kFloatsPerVertex * size_t(old_of[i]) + 3],
                3 * sizeof(float));
  std::vector<std::pair<uint32_t, uint32_t>> entries;  // (new vertex, index in the old delta)
  for (size_t s = 0; s < full.shapes.size(); ++s) {
    const BlendShape& d = source.shape(int(s));
    entries.clear();
    for (size_t i = 0; i < d.vertices.size(); ++i)
      if (remap[d.vertices[i]] != UINT32_MAX) entries.push_back({remap[d.vertices[i]], uint32_t(i)});
    std::sort(entries.begin(), entries.end());
    SparseDelta& n = out.shapes[s];
    n.vertices.reserve(entries.size());
    n.offsets.reserve(3 * entries.size());
    n.normal_offsets.reserve(3 * entries.size());
    for (const auto& [v, i] : entries) {
      const float* x = &d.deltas[6 * size_t(i)];
      n.vertices.push_back(v);
      n.offsets.insert(n.offsets.end(), x, x + 3);
      n.normal_offsets.insert(n.normal_offsets.end(), x + 3, x + 6);
    }
  }
  if (stats) {
    stats->vertices_in = int(nv), stats->triangles_in = int(nt);
    stats->dropped_triangles = dropped, stats->collapses = collapses;
    stats->vertices = out.num_vertices(), stats->triangles = out.num_triangles();
  }
  if (auto ok = out.validate(); !ok) return unexpected(ok.error());
  return out;
}

Result<AvatarMesh> load_display_mesh(const std::string& path, const DisplayMeshOptions& options,
                                     DisplayMeshStats* stats) {
  auto full = load_avatar_mesh(path);
  if (!full) return unexpected(full.error());
  return make_display_mesh(*full, options, stats);
}

}  // namespace facet::output::display
