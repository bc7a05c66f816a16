// ICT-FaceKit OBJ files → FaceModel (see ict_converter.h and face_model.h for what is kept).
#include "model/ict_converter.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <sstream>

#include "facet/tracker/fmodel_format.h"

namespace facet::tracker {

const std::array<uint32_t, kNumContourCandidates> kRightExtendedJawline = {
    1280, 1278, 1275, 1272, 1248, 12, 820, 1834, 1902, 243, 844, 781, 1673, 2199, 801, 1447, 800};
const std::array<uint32_t, kNumContourCandidates> kLeftExtendedJawline = {
    3041, 3661, 3042, 4390, 3880, 3022, 3085, 2484, 4102, 4036, 3061, 2253, 3466, 3490, 3493, 3496, 3498};

namespace {

constexpr uint32_t kKeptVertices = 24591;  // parts up to the right eyeball (README table)
constexpr double kCmToMm = 10.0;

struct PartRange {
  uint32_t first, last;
  MeshPart part;
};
constexpr PartRange kParts[] = {
    {0, 9408, MeshPart::kFace},           {9409, 11247, MeshPart::kHeadNeck},
    {11248, 13293, MeshPart::kMouthSocket}, {13294, 13677, MeshPart::kEyeSocketLeft},
    {13678, 14061, MeshPart::kEyeSocketRight}, {14062, 17038, MeshPart::kGumsTongue},
    {17039, 21450, MeshPart::kTeeth},     {21451, 23020, MeshPart::kEyeballLeft},
    {23021, 24590, MeshPart::kEyeballRight},
};

Result<std::string> read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return fail(ENOENT, "ict: cannot open '" + path + "'");
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

const char* skip_ws(const char* p, const char* end) {
  while (p < end && (*p == ' ' || *p == '\t')) ++p;
  return p;
}

// "v" lines of an OBJ file (cm) and, when `faces` is given, its polygons (0-based vertex indices).
Result<std::vector<double>> read_obj(const std::string& path, std::vector<std::vector<uint32_t>>* faces) {
  auto text = read_text(path);
  if (!text) return unexpected<Error>(text.error());
  std::vector<double> v;
  const char* p = text->data();
  const char* end = p + text->size();
  int line = 0;
  while (p < end) {
    const char* eol = static_cast<const char*>(std::memchr(p, '\n', size_t(end - p)));
    if (!eol) eol = end;
    ++line;
    if (eol - p > 2 && p[0] == 'v' && p[1] == ' ') {
      const char* q = p + 2;
      for (int c = 0; c < 3; ++c) {
        q = skip_ws(q, eol);
        double x;
        auto [ptr, ec] = std::from_chars(q, eol, x);
        if (ec != std::errc()) return fail(EINVAL, "ict: " + path + ":" + std::to_string(line) + ": bad vertex");
        v.push_back(x);
        q = ptr;
      }
    } else if (faces && eol - p > 2 && p[0] == 'f' && p[1] == ' ') {
      std::vector<uint32_t> poly;
      const char* q = p + 2;
      while (true) {
        q = skip_ws(q, eol);
        if (q >= eol || *q == '\r') break;
        long idx;
        auto [ptr, ec] = std::from_chars(q, eol, idx);
        if (ec != std::errc() || idx < 1) return fail(EINVAL, "ict: " + path + ":" + std::to_string(line) + ": bad face");
        poly.push_back(uint32_t(idx - 1));
        q = ptr;
        while (q < eol && *q != ' ' && *q != '\t') ++q;  // skip /vt/vn
      }
      if (poly.size() < 3) return fail(EINVAL, "ict: " + path + ":" + std::to_string(line) + ": face with < 3 vertices");
      faces->push_back(std::move(poly));
    }
    p = eol + 1;
  }
  return v;
}

// The integer array stored under "key" in a JSON file (just enough JSON for vertex_indices.json).
Result<std::vector<uint32_t>> json_int_array(const std::string& text, const std::string& key, const std::string& path) {
  const size_t k = text.find("\"" + key + "\"");
  if (k == std::string::npos) return fail(EINVAL, "ict: " + path + ": no key '" + key + "'");
  const size_t open = text.find('[', k), close = text.find(']', k);
  if (open == std::string::npos || close == std::string::npos || close < open)
    return fail(EINVAL, "ict: " + path + ": '" + key + "' is not an array");
  std::vector<uint32_t> out;
  const char* p = text.data() + open + 1;
  const char* end = text.data() + close;
  while (p < end) {
    while (p < end && (*p == ' ' || *p == ',' || *p == '\n' || *p == '\r' || *p == '\t')) ++p;
    if (p >= end) break;
    uint32_t x;
    auto [ptr, ec] = std::from_chars(p, end, x);
    if (ec != std::errc()) return fail(EINVAL, "ict: " + path + ": '" + key + "' holds a non-integer");
    out.push_back(x);
    p = ptr;
  }
  return out;
}

}  // namespace

Result<FaceModel> build_from_ict(const std::string& ict_dir, const IctBuildOptions& opt, IctBuildStats* stats) {
  const std::string dir = ict_dir + "/FaceXModel/";
  auto json = read_text(dir + "vertex_indices.json");
  if (!json) return unexpected<Error>(json.error());
  auto lm = json_int_array(*json, "idx_to_landmark_verts", dir + "vertex_indices.json");
  if (!lm) return unexpected<Error>(lm.error());
  if (lm->size() != size_t(kNumLandmarks)) return fail(EINVAL, "ict: idx_to_landmark_verts does not hold 68 indices");
  if (opt.num_identity < 0 || opt.num_identity > 100) return fail(EINVAL, "ict: --identity-modes must be 0..100");

  std::vector<std::vector<uint32_t>> polys;
  auto neutral = read_obj(dir + "generic_neutral_mesh.obj", &polys);
  if (!neutral) return unexpected<Error>(neutral.error());
  const size_t nv_all = neutral->size() / 3;
  if (nv_all < kKeptVertices) return fail(EINVAL, "ict: generic_neutral_mesh.obj has too few vertices");

  std::vector<uint32_t> contour(kRightExtendedJawline.begin(), kRightExtendedJawline.end());
  contour.insert(contour.end(), kLeftExtendedJawline.begin(), kLeftExtendedJawline.end());

  // Head frame: mm, origin at the midpoint of the neutral outer eye corners (landmarks 36, 45).
  Eigen::Vector3d origin;
  for (int c = 0; c < 3; ++c)
    origin[c] = 0.5 * ((*neutral)[3 * (*lm)[36] + size_t(c)] + (*neutral)[3 * (*lm)[45] + size_t(c)]);
  auto pos = [&](const std::vector<double>& v, uint32_t i) {
    return Eigen::Vector3d(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
  };

  FaceModel m;
  FmodelCodec::landmark_vertices(m) = *lm;
  FmodelCodec::contour_vertices(m) = contour;
  PointBasis& lb = FmodelCodec::landmarks(m);
  PointBasis& cb = FmodelCodec::contour(m);
  auto init_basis = [&](PointBasis& b, const std::vector<uint32_t>& ids) {
    b.mean.resize(3 * Eigen::Index(ids.size()));
    for (size_t i = 0; i < ids.size(); ++i) b.mean.segment<3>(3 * Eigen::Index(i)) = (pos(*neutral, ids[i]) - origin) * kCmToMm;
    b.identity.resize(b.mean.size(), opt.num_identity);
    b.expression.resize(b.mean.size(), kNumIctExpressions);
  };
  init_basis(lb, *lm);
  init_basis(cb, contour);
  auto fill_mode = [&](const std::vector<double>& v, Eigen::Ref<Eigen::VectorXd> lcol, Eigen::Ref<Eigen::VectorXd> ccol) {
    for (size_t i = 0; i < lm->size(); ++i)
      lcol.segment<3>(3 * Eigen::Index(i)) = (pos(v, (*lm)[i]) - pos(*neutral, (*lm)[i])) * kCmToMm;
    for (size_t i = 0; i < contour.size(); ++i)
      ccol.segment<3>(3 * Eigen::Index(i)) = (pos(v, contour[i]) - pos(*neutral, contour[i])) * kCmToMm;
  };
  for (int i = 0; i < opt.num_identity; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "identity%03d.obj", i);
    auto v = read_obj(dir + name, nullptr);
    if (!v) return unexpected<Error>(v.error());
    if (v->size() != neutral->size()) return fail(EINVAL, "ict: " + dir + name + ": vertex count differs from neutral");
    fill_mode(*v, lb.identity.col(i), cb.identity.col(i));
  }

  // Render mesh: kept parts, triangulated by fans.
  std::vector<float>& positions = FmodelCodec::positions(m);
  std::vector<uint8_t>& parts = FmodelCodec::parts(m);
  positions.resize(3 * kKeptVertices);
  parts.resize(kKeptVertices);
  for (uint32_t i = 0; i < kKeptVertices; ++i) {
    const Eigen::Vector3d p = (pos(*neutral, i) - origin) * kCmToMm;
    for (int c = 0; c < 3; ++c) positions[3 * i + uint32_t(c)] = float(p[c]);
    for (const PartRange& r : kParts)
      if (i >= r.first && i <= r.last) parts[i] = uint8_t(r.part);
  }
  std::vector<uint32_t>& tris = FmodelCodec::triangles(m);
  int dropped = 0;
  for (const auto& poly : polys) {
    bool keep = true;
    for (uint32_t i : poly) keep = keep && i < kKeptVertices;
    if (!keep) { ++dropped; continue; }
    for (size_t j = 1; j + 1 < poly.size(); ++j) {
      tris.push_back(poly[0]);
      tris.push_back(poly[j]);
      tris.push_back(poly[j + 1]);
    }
  }

  // Expressions: landmark/contour deltas (dense) and sparse mesh deltas.
  std::vector<uint32_t>& eb = FmodelCodec::expr_begin(m);
  std::vector<uint32_t>& ev = FmodelCodec::expr_vertices(m);
  std::vector<float>& ed = FmodelCodec::expr_deltas(m);
  eb.assign(1, 0);
  const float thr = float(opt.delta_threshold_mm);
  for (int j = 0; j < kNumIctExpressions; ++j) {
    const std::string path = dir + std::string(kIctExpressionNames[size_t(j)]) + ".obj";
    auto v = read_obj(path, nullptr);
    if (!v) return unexpected<Error>(v.error());
    if (v->size() != neutral->size()) return fail(EINVAL, "ict: " + path + ": vertex count differs from neutral");
    fill_mode(*v, lb.expression.col(j), cb.expression.col(j));
    for (uint32_t i = 0; i < kKeptVertices; ++i) {
      float d[3];
      bool any = false;
      for (int c = 0; c < 3; ++c) {
        d[c] = float(((*v)[3 * i + uint32_t(c)] - (*neutral)[3 * i + uint32_t(c)]) * kCmToMm);
        any = any || std::fabs(d[c]) >= thr;
      }
      if (!any) continue;
      ev.push_back(i);
      ed.insert(ed.end(), d, d + 3);
    }
    eb.push_back(uint32_t(ev.size()));
  }

  // Round the bases to what the file stores, so a built model equals its reloaded self.
  for (PointBasis* b : {&lb, &cb}) {
    b->mean = b->mean.cast<float>().cast<double>();
    b->identity = b->identity.cast<float>().cast<double>();
    b->expression = b->expression.cast<float>().cast<double>();
  }
  FmodelCodec::offsets(m) = Eigen::VectorXd::Zero(3 * kNumLandmarks);

  // Default contour fractions: where the README's jaw vertices (s = 1, 3, ..., 15) sit along each
  // side's frontal (x, y) arc length.
  auto& frac = FmodelCodec::fractions(m);
  frac.fill(0);
  for (int side = 0; side < 2; ++side) {
    std::array<double, kNumContourCandidates> acc{};
    for (int i = 1; i < kNumContourCandidates; ++i) {
      const Eigen::Vector2d a = cb.mean.segment<2>(3 * (side * kNumContourCandidates + i - 1));
      const Eigen::Vector2d b = cb.mean.segment<2>(3 * (side * kNumContourCandidates + i));
      acc[size_t(i)] = acc[size_t(i) - 1] + (b - a).norm();
    }
    for (int n = 0; n < 8; ++n) {
      const int k = side == 0 ? n : 9 + n;
      frac[size_t(k)] = float(acc[size_t(2 * n + 1)] / acc[kNumContourCandidates - 1]);
    }
  }
  FmodelCodec::finish(m);
  if (stats) {
    stats->vertices = int(kKeptVertices);
    stats->triangles = int(tris.size() / 3);
    stats->dropped_polygons = dropped;
    stats->expression_nonzeros = ev.size();
  }
  return m;
}

}  // namespace facet::tracker
