// FaceModel: name tables, evaluation, and the .fmodel codec (fmodel_format.h).
#include "facet/tracker/face_model.h"
#include "facet/tracker/shape_space.h"
#include "facet/tracker/tracker.h"

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <iterator>

#include "facet/hal/crc32.h"
#include "facet/tracker/byte_io.h"
#include "facet/tracker/fmodel_format.h"

namespace facet::tracker {

std::string default_face_model_path() { return shipped_models_dir() + "/face.fmodel"; }

const std::array<std::string_view, kNumIctExpressions> kIctExpressionNames = {
    "browDown_L",      "browDown_R",      "browInnerUp_L",   "browInnerUp_R",   "browOuterUp_L",
    "browOuterUp_R",   "cheekPuff_L",     "cheekPuff_R",     "cheekSquint_L",   "cheekSquint_R",
    "eyeBlink_L",      "eyeBlink_R",      "eyeLookDown_L",   "eyeLookDown_R",   "eyeLookIn_L",
    "eyeLookIn_R",     "eyeLookOut_L",    "eyeLookOut_R",    "eyeLookUp_L",     "eyeLookUp_R",
    "eyeSquint_L",     "eyeSquint_R",     "eyeWide_L",       "eyeWide_R",       "jawForward",
    "jawLeft",         "jawOpen",         "jawRight",        "mouthClose",      "mouthDimple_L",
    "mouthDimple_R",   "mouthFrown_L",    "mouthFrown_R",    "mouthFunnel",     "mouthLeft",
    "mouthLowerDown_L", "mouthLowerDown_R", "mouthPress_L",  "mouthPress_R",    "mouthPucker",
    "mouthRight",      "mouthRollLower",  "mouthRollUpper",  "mouthShrugLower", "mouthShrugUpper",
    "mouthSmile_L",    "mouthSmile_R",    "mouthStretch_L",  "mouthStretch_R",  "mouthUpperUp_L",
    "mouthUpperUp_R",  "noseSneer_L",     "noseSneer_R",
};

int ict_index(std::string_view name) {
  for (int i = 0; i < kNumIctExpressions; ++i)
    if (kIctExpressionNames[size_t(i)] == name) return i;
  return -1;
}

namespace {

// DESIGN §3: ARKit name ← ICT name(s). Resolved by name so the table reads like the design.
struct ArkitRule {
  std::string_view arkit, a, b;
};
constexpr std::array<ArkitRule, kNumBlendshapes> kArkitRules = {{
    {"browDownLeft", "browDown_L", ""},           {"browDownRight", "browDown_R", ""},
    {"browInnerUp", "browInnerUp_L", "browInnerUp_R"},
    {"browOuterUpLeft", "browOuterUp_L", ""},     {"browOuterUpRight", "browOuterUp_R", ""},
    {"cheekPuff", "cheekPuff_L", "cheekPuff_R"},  {"cheekSquintLeft", "cheekSquint_L", ""},
    {"cheekSquintRight", "cheekSquint_R", ""},    {"eyeBlinkLeft", "eyeBlink_L", ""},
    {"eyeBlinkRight", "eyeBlink_R", ""},          {"eyeLookDownLeft", "eyeLookDown_L", ""},
    {"eyeLookDownRight", "eyeLookDown_R", ""},    {"eyeLookInLeft", "eyeLookIn_L", ""},
    {"eyeLookInRight", "eyeLookIn_R", ""},        {"eyeLookOutLeft", "eyeLookOut_L", ""},
    {"eyeLookOutRight", "eyeLookOut_R", ""},      {"eyeLookUpLeft", "eyeLookUp_L", ""},
    {"eyeLookUpRight", "eyeLookUp_R", ""},        {"eyeSquintLeft", "eyeSquint_L", ""},
    {"eyeSquintRight", "eyeSquint_R", ""},        {"eyeWideLeft", "eyeWide_L", ""},
    {"eyeWideRight", "eyeWide_R", ""},            {"jawForward", "jawForward", ""},
    {"jawLeft", "jawLeft", ""},                   {"jawOpen", "jawOpen", ""},
    {"jawRight", "jawRight", ""},                 {"mouthClose", "mouthClose", ""},
    {"mouthDimpleLeft", "mouthDimple_L", ""},     {"mouthDimpleRight", "mouthDimple_R", ""},
    {"mouthFrownLeft", "mouthFrown_L", ""},       {"mouthFrownRight", "mouthFrown_R", ""},
    {"mouthFunnel", "mouthFunnel", ""},           {"mouthLeft", "mouthLeft", ""},
    {"mouthLowerDownLeft", "mouthLowerDown_L", ""}, {"mouthLowerDownRight", "mouthLowerDown_R", ""},
    {"mouthPressLeft", "mouthPress_L", ""},       {"mouthPressRight", "mouthPress_R", ""},
    {"mouthPucker", "mouthPucker", ""},           {"mouthRight", "mouthRight", ""},
    {"mouthRollLower", "mouthRollLower", ""},     {"mouthRollUpper", "mouthRollUpper", ""},
    {"mouthShrugLower", "mouthShrugLower", ""},   {"mouthShrugUpper", "mouthShrugUpper", ""},
    {"mouthSmileLeft", "mouthSmile_L", ""},       {"mouthSmileRight", "mouthSmile_R", ""},
    {"mouthStretchLeft", "mouthStretch_L", ""},   {"mouthStretchRight", "mouthStretch_R", ""},
    {"mouthUpperUpLeft", "mouthUpperUp_L", ""},   {"mouthUpperUpRight", "mouthUpperUp_R", ""},
    {"noseSneerLeft", "noseSneer_L", ""},         {"noseSneerRight", "noseSneer_R", ""},
    {"tongueOut", "", ""},
}};

std::array<ArkitSource, kNumBlendshapes> make_arkit_table() {
  std::array<ArkitSource, kNumBlendshapes> t{};
  for (const ArkitRule& r : kArkitRules) {
    const int k = arkit_index(r.arkit);
    if (k < 0) std::abort();  // a typo in the table above: caught by every test run
    t[size_t(k)] = {r.a.empty() ? -1 : ict_index(r.a), r.b.empty() ? -1 : ict_index(r.b)};
  }
  return t;
}

}  // namespace

const std::array<ArkitSource, kNumBlendshapes> kArkitFromIct = make_arkit_table();

std::array<float, kNumBlendshapes> ict_to_arkit(std::span<const double, kNumIctExpressions> ict) {
  std::array<float, kNumBlendshapes> out{};
  for (int k = 0; k < kNumBlendshapes; ++k) {
    const ArkitSource s = kArkitFromIct[size_t(k)];
    double v = 0;
    if (s.a >= 0) v = s.b >= 0 ? 0.5 * (ict[size_t(s.a)] + ict[size_t(s.b)]) : ict[size_t(s.a)];
    out[size_t(k)] = float(std::clamp(v, 0.0, 1.0));
  }
  return out;
}

// The one iBUG left/right table is the landmark core's (shape_space.h).
const std::array<int, kNumLandmarks> kMirrorLandmark = [] {
  std::array<int, kNumLandmarks> m{};
  for (int k = 0; k < kNumLandmarks; ++k) m[size_t(k)] = mirror_permutation()[size_t(k)];
  return m;
}();

std::string_view to_string(MeshPart p) {
  switch (p) {
    case MeshPart::kFace: return "face";
    case MeshPart::kHeadNeck: return "head_neck";
    case MeshPart::kMouthSocket: return "mouth_socket";
    case MeshPart::kEyeSocketLeft: return "eye_socket_left";
    case MeshPart::kEyeSocketRight: return "eye_socket_right";
    case MeshPart::kGumsTongue: return "gums_tongue";
    case MeshPart::kTeeth: return "teeth";
    case MeshPart::kEyeballLeft: return "eyeball_left";
    case MeshPart::kEyeballRight: return "eyeball_right";
  }
  return "?";
}

Eigen::Vector3d PointBasis::point(int k, const Eigen::VectorXd& u, const Eigen::VectorXd& e) const {
  Eigen::Vector3d p = mean.segment<3>(3 * k);
  const int nu = std::min<int>(int(u.size()), int(identity.cols()));
  if (nu > 0) p += identity.block(3 * k, 0, 3, nu) * u.head(nu);
  if (e.size() == expression.cols()) p += expression.middleRows<3>(3 * k) * e;
  return p;
}

Eigen::VectorXd PointBasis::evaluate(const Eigen::VectorXd& u, const Eigen::VectorXd& e) const {
  Eigen::VectorXd p = mean;
  const int nu = std::min<int>(int(u.size()), int(identity.cols()));
  if (nu > 0) p += identity.leftCols(nu) * u.head(nu);
  if (e.size() == expression.cols()) p += expression * e;
  return p;
}

Eigen::VectorXd FaceModel::landmarks(const Eigen::VectorXd& u, const Eigen::VectorXd& e) const {
  return landmarks_.evaluate(u, e) + offsets_;
}

std::span<const uint32_t> FaceModel::expression_vertices(int j) const {
  if (j < 0 || j >= kNumIctExpressions || expr_begin_.size() != kNumIctExpressions + 1) return {};
  return std::span<const uint32_t>(expr_vertices_).subspan(expr_begin_[size_t(j)],
                                                           expr_begin_[size_t(j) + 1] - expr_begin_[size_t(j)]);
}

std::span<const float> FaceModel::expression_deltas(int j) const {
  if (j < 0 || j >= kNumIctExpressions || expr_begin_.size() != kNumIctExpressions + 1) return {};
  return std::span<const float>(expr_deltas_)
      .subspan(3 * size_t(expr_begin_[size_t(j)]), 3 * size_t(expr_begin_[size_t(j) + 1] - expr_begin_[size_t(j)]));
}

void FaceModel::deform(std::span<const double, kNumIctExpressions> e, std::vector<float>& out) const {
  out.assign(positions_.begin(), positions_.end());
  for (int j = 0; j < kNumIctExpressions; ++j) {
    const float w = float(e[size_t(j)]);
    if (w == 0) continue;
    const auto idx = expression_vertices(j);
    const auto d = expression_deltas(j);
    for (size_t i = 0; i < idx.size(); ++i)
      for (int c = 0; c < 3; ++c) out[3 * size_t(idx[i]) + size_t(c)] += w * d[3 * i + size_t(c)];
  }
}

Result<FaceModel> FaceModel::load(const std::string& path) {
  auto bytes = io::read_file(path, "face model");
  if (!bytes) return unexpected<Error>(bytes.error());
  return parse(*bytes, path);
}

Result<FaceModel> FaceModel::parse(std::span<const uint8_t> bytes, std::string_view what) {
  return FmodelCodec::parse(bytes, what);
}

// ---------------------------------------------------------------------------------------------
namespace {

using io::Reader;
using io::Writer;

void put_vec(io::Writer& w, const Eigen::VectorXd& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i) w.put<float>(float(v[i]));
}
void put_cols(io::Writer& w, const Eigen::MatrixXd& m) {
  for (Eigen::Index c = 0; c < m.cols(); ++c) put_vec(w, m.col(c));
}

bool get_vec(io::Reader& r, Eigen::Ref<Eigen::VectorXd> v) {
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    float x;
    if (!r.get(x) || !std::isfinite(x)) return false;
    v[i] = x;
  }
  return true;
}

bool get_basis(io::Reader& r, PointBasis& b, int n, int k) {
  b.mean.resize(3 * n);
  b.identity.resize(3 * n, k);
  b.expression.resize(3 * n, kNumIctExpressions);
  if (!get_vec(r, b.mean)) return false;
  for (int c = 0; c < k; ++c)
    if (!get_vec(r, b.identity.col(c))) return false;
  for (int c = 0; c < kNumIctExpressions; ++c)
    if (!get_vec(r, b.expression.col(c))) return false;
  return true;
}

template <typename T>
bool get_array(io::Reader& r, std::vector<T>& v, size_t n) {
  if (n > r.remaining() / sizeof(T)) return false;
  v.resize(n);
  return r.raw(v.data(), n * sizeof(T));
}

}  // namespace

std::vector<uint8_t> FmodelCodec::serialize(const FaceModel& m) {
  io::Writer p;
  const int k = m.num_identity();
  p.put<uint32_t>(uint32_t(k));
  p.put<uint32_t>(kNumIctExpressions);
  p.put<uint32_t>(uint32_t(m.landmarks_.size()));
  p.put<uint32_t>(uint32_t(m.contour_.size()));
  p.put<uint32_t>(uint32_t(m.num_vertices()));
  p.put<uint32_t>(uint32_t(m.num_triangles()));
  for (std::string_view n : kIctExpressionNames) {
    p.put<uint8_t>(uint8_t(n.size()));
    p.text(n);
  }
  for (uint32_t v : m.landmark_vertices_) p.put<uint32_t>(v);
  for (uint32_t v : m.contour_vertices_) p.put<uint32_t>(v);
  for (const PointBasis* b : {&m.landmarks_, &m.contour_}) {
    put_vec(p, b->mean);
    put_cols(p, b->identity);
    put_cols(p, b->expression);
    if (b == &m.landmarks_) put_vec(p, m.offsets_);
  }
  for (double f : m.contour_fractions_) p.put<float>(float(f));
  p.raw(m.positions_.data(), m.positions_.size() * 4);
  p.raw(m.parts_.data(), m.parts_.size());
  p.raw(m.triangles_.data(), m.triangles_.size() * 4);
  for (int j = 0; j < kNumIctExpressions; ++j) {
    const auto idx = m.expression_vertices(j);
    const auto d = m.expression_deltas(j);
    p.put<uint32_t>(uint32_t(idx.size()));
    p.raw(idx.data(), idx.size() * 4);
    p.raw(d.data(), d.size() * 4);
  }
  io::Writer out;
  out.text("FMDL");
  out.put<uint32_t>(kFmodelVersion);
  out.put<uint32_t>(uint32_t(p.buffer().size()));
  out.put<uint32_t>(hal::crc32(p.buffer()));
  out.raw(p.buffer().data(), p.buffer().size());
  return std::move(out.buffer());
}

Result<FaceModel> FmodelCodec::parse(std::span<const uint8_t> bytes, std::string_view what) {
  const std::string w(what);
  io::Reader h(bytes);
  std::string magic;
  uint32_t version = 0, size = 0, crc = 0;
  if (!h.str(4, magic) || !h.get(version) || !h.get(size) || !h.get(crc))
    return fail(EINVAL, w + ": truncated header (" + std::to_string(bytes.size()) + " bytes)");
  if (magic != "FMDL") return fail(EINVAL, w + ": not a face model (magic is not FMDL)");
  if (version != kFmodelVersion)
    return fail(EINVAL, w + ": unsupported version " + std::to_string(version) + " (this build reads " +
                            std::to_string(kFmodelVersion) + ")");
  if (size != h.remaining())
    return fail(EINVAL, w + ": payload size " + std::to_string(size) + " but " + std::to_string(h.remaining()) +
                            " bytes follow the header (truncated or trailing data)");
  const auto payload = bytes.subspan(h.pos());
  if (hal::crc32(payload) != crc) return fail(EINVAL, w + ": checksum mismatch (corrupt file)");

  io::Reader r(payload);
  uint32_t k, e, l, c, v, t;
  if (!r.get(k) || !r.get(e) || !r.get(l) || !r.get(c) || !r.get(v) || !r.get(t))
    return fail(EINVAL, w + ": truncated counts");
  if (k > kFmodelMaxIdentity) return fail(EINVAL, w + ": identity mode count " + std::to_string(k) + " > 200");
  if (e != kNumIctExpressions) return fail(EINVAL, w + ": expression count " + std::to_string(e) + " != 53");
  if (l != kNumLandmarks) return fail(EINVAL, w + ": landmark count " + std::to_string(l) + " != 68");
  if (c != 2 * kNumContourCandidates) return fail(EINVAL, w + ": contour count " + std::to_string(c) + " != 34");
  if (v > kFmodelMaxVertices) return fail(EINVAL, w + ": vertex count " + std::to_string(v) + " too large");
  if (t > kFmodelMaxTriangles) return fail(EINVAL, w + ": triangle count " + std::to_string(t) + " too large");
  for (int j = 0; j < kNumIctExpressions; ++j) {
    uint8_t n;
    std::string name;
    if (!r.get(n) || !r.str(n, name)) return fail(EINVAL, w + ": truncated expression names");
    if (name != kIctExpressionNames[size_t(j)])
      return fail(EINVAL, w + ": expression " + std::to_string(j) + " is '" + name + "', expected '" +
                              std::string(kIctExpressionNames[size_t(j)]) + "'");
  }
  FaceModel m;
  m.version_ = version;
  if (!get_array(r, m.landmark_vertices_, l) || !get_array(r, m.contour_vertices_, c))
    return fail(EINVAL, w + ": truncated vertex index lists");
  m.offsets_.resize(3 * l);
  if (!get_basis(r, m.landmarks_, int(l), int(k)) || !get_vec(r, m.offsets_))
    return fail(EINVAL, w + ": truncated or non-finite landmark basis");
  if (!get_basis(r, m.contour_, int(c), int(k))) return fail(EINVAL, w + ": truncated or non-finite contour basis");
  for (double& f : m.contour_fractions_) {
    float x;
    if (!r.get(x) || !(x >= 0 && x <= 1)) return fail(EINVAL, w + ": truncated or invalid contour fractions");
    f = x;
  }
  if (!get_array(r, m.positions_, 3 * size_t(v)) || !get_array(r, m.parts_, v) ||
      !get_array(r, m.triangles_, 3 * size_t(t)))
    return fail(EINVAL, w + ": truncated render mesh");
  for (float x : m.positions_)
    if (!std::isfinite(x)) return fail(EINVAL, w + ": non-finite mesh position");
  for (uint8_t p : m.parts_)
    if (p >= kNumMeshParts) return fail(EINVAL, w + ": mesh part tag " + std::to_string(p) + " out of range");
  for (uint32_t i : m.triangles_)
    if (i >= v) return fail(EINVAL, w + ": triangle vertex " + std::to_string(i) + " out of range");
  m.expr_begin_.assign(1, 0);
  for (int j = 0; j < kNumIctExpressions; ++j) {
    uint32_t n;
    if (!r.get(n)) return fail(EINVAL, w + ": truncated expression " + std::string(kIctExpressionNames[size_t(j)]));
    if (n > v) return fail(EINVAL, w + ": expression " + std::string(kIctExpressionNames[size_t(j)]) +
                                       " delta count " + std::to_string(n) + " > vertex count");
    const size_t base = m.expr_vertices_.size();
    std::vector<uint32_t> idx;
    std::vector<float> d;
    if (!get_array(r, idx, n) || !get_array(r, d, 3 * size_t(n)))
      return fail(EINVAL, w + ": truncated expression " + std::string(kIctExpressionNames[size_t(j)]));
    for (size_t i = 0; i < n; ++i)
      if (idx[i] >= v || (i > 0 && idx[i] <= idx[i - 1]))
        return fail(EINVAL, w + ": expression " + std::string(kIctExpressionNames[size_t(j)]) +
                                " vertex indices not ascending / in range");
    for (float x : d)
      if (!std::isfinite(x)) return fail(EINVAL, w + ": non-finite expression delta");
    m.expr_vertices_.insert(m.expr_vertices_.end(), idx.begin(), idx.end());
    m.expr_deltas_.insert(m.expr_deltas_.end(), d.begin(), d.end());
    m.expr_begin_.push_back(uint32_t(base + n));
  }
  if (r.remaining() != 0) return fail(EINVAL, w + ": " + std::to_string(r.remaining()) + " unexpected trailing bytes");
  finish(m);
  return m;
}

void FmodelCodec::finish(FaceModel& m) {
  const size_t nv = m.positions_.size() / 3;
  std::vector<double> n(3 * nv, 0.0);
  for (size_t t = 0; t + 2 < m.triangles_.size(); t += 3) {
    Eigen::Vector3d p[3];
    for (int i = 0; i < 3; ++i)
      p[i] = Eigen::Vector3f(&m.positions_[3 * size_t(m.triangles_[t + size_t(i)])]).cast<double>();
    const Eigen::Vector3d fn = (p[1] - p[0]).cross(p[2] - p[0]);  // area-weighted
    for (int i = 0; i < 3; ++i)
      for (int c = 0; c < 3; ++c) n[3 * size_t(m.triangles_[t + size_t(i)]) + size_t(c)] += fn[c];
  }
  m.normals_.assign(3 * nv, 0.f);
  for (size_t i = 0; i < nv; ++i) {
    Eigen::Vector3d v(n[3 * i], n[3 * i + 1], n[3 * i + 2]);
    const double len = v.norm();
    if (len > 0) v /= len; else v = Eigen::Vector3d(0, 0, 1);
    for (int c = 0; c < 3; ++c) m.normals_[3 * i + size_t(c)] = float(v[c]);
  }
}

}  // namespace facet::tracker
