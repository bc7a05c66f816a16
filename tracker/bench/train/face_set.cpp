#include "face_set.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

namespace facet::tracker::train {

namespace {

// Parses `tsv`; with `image_dir` non-empty also reads image_dir/<name>.jpg per face.
Result<FaceSet> read_set(const std::string& tsv, const std::string& image_dir) {
  std::ifstream f(tsv);
  if (!f) return fail(ENOENT, "face set: cannot open '" + tsv + "'");
  FaceSet set;
  if (!std::getline(f, set.header)) return fail(EINVAL, "face set: empty '" + tsv + "'");
  std::vector<std::string> head;
  {
    std::stringstream ss(set.header);
    std::string c;
    while (std::getline(ss, c, '\t')) head.push_back(c);
  }
  size_t x0 = 0;
  while (x0 < head.size() && head[x0] != "x0") ++x0;
  if (x0 + 136 > head.size()) return fail(EINVAL, "face set: '" + tsv + "' has no x0..y67 columns");
  std::string line;
  int lineno = 1;
  while (std::getline(f, line)) {
    ++lineno;
    if (line.empty()) continue;
    std::vector<std::string> c;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, '\t')) c.push_back(cell);
    if (c.size() < x0 + 136)
      return fail(EINVAL, "face set: '" + tsv + "' line " + std::to_string(lineno) + ": too few columns");
    std::vector<float> pts(136);
    for (size_t i = 0; i < 136; ++i) {
      char* end = nullptr;
      pts[i] = std::strtof(c[x0 + i].c_str(), &end);
      if (end == c[x0 + i].c_str() || !std::isfinite(pts[i]))
        return fail(EINVAL, "face set: '" + tsv + "' line " + std::to_string(lineno) + ": bad number");
    }
    std::string meta;
    for (size_t i = 1; i < x0; ++i) meta += (i > 1 ? "\t" : "") + c[i];
    set.names.push_back(c[0]);
    set.meta.push_back(meta);
    set.landmarks.push_back(std::move(pts));
    if (!image_dir.empty()) {
      const std::string img = image_dir + "/" + c[0] + ".jpg";
      cv::Mat m = cv::imread(img, cv::IMREAD_COLOR);
      if (m.empty()) return fail(ENOENT, "face set: cannot read image '" + img + "'");
      set.images.push_back(m);
    }
  }
  if (set.names.empty()) return fail(EINVAL, "face set: no faces in '" + tsv + "'");
  return set;
}

}  // namespace

Result<FaceSet> load_face_set(const std::string& dir, bool load_images) {
  return read_set(dir + "/landmarks.tsv", load_images ? dir + "/images" : std::string());
}

Result<FaceSet> read_landmarks_file(const std::string& tsv) { return read_set(tsv, {}); }

Result<void> write_predictions(const std::string& path, const FaceSet& set,
                               const std::vector<std::vector<float>>& points) {
  std::ofstream f(path);
  if (!f) return fail(EIO, "predictions: cannot write '" + path + "'");
  f << set.header << '\n';
  char buf[32];
  for (size_t i = 0; i < set.names.size() && i < points.size(); ++i) {
    if (points[i].size() != 136) continue;
    f << set.names[i];
    if (!set.meta[i].empty()) f << '\t' << set.meta[i];
    for (float v : points[i]) {
      std::snprintf(buf, sizeof buf, "\t%.3f", double(v));
      f << buf;
    }
    f << '\n';
  }
  if (!f) return fail(EIO, "predictions: write failed '" + path + "'");
  return {};
}

double nme_percent(const std::vector<float>& g, const std::vector<float>& p) {
  const double iod = std::hypot(g[72] - g[90], g[73] - g[91]);
  double s = 0;
  for (size_t i = 0; i < 68; ++i) s += std::hypot(g[2 * i] - p[2 * i], g[2 * i + 1] - p[2 * i + 1]);
  return 100.0 * s / 68.0 / iod;
}

GroupErrors group_errors(const std::vector<std::vector<float>>& truth, const std::vector<std::vector<float>>& pred) {
  struct Range {
    int first, last;
    double GroupErrors::*field;
  };
  static constexpr Range kGroups[] = {{0, 16, &GroupErrors::jaw},        {17, 26, &GroupErrors::brows},
                                      {27, 35, &GroupErrors::nose},      {36, 47, &GroupErrors::eyes},
                                      {48, 59, &GroupErrors::mouth_outer}, {60, 67, &GroupErrors::mouth_inner}};
  GroupErrors g;
  for (size_t f = 0; f < truth.size() && f < pred.size(); ++f) {
    const auto& t = truth[f];
    const auto& p = pred[f];
    if (p.size() != 136 || t.size() != 136) continue;
    const double ex = t[2 * 45] - t[2 * 36], ey = t[2 * 45 + 1] - t[2 * 36 + 1], eye = std::hypot(ex, ey);
    if (!(eye > 0)) continue;
    const double ux = ex / eye, uy = ey / eye;  // eye line; (−uy, ux) points down an upright face
    std::array<double, 2 * 68> e{};  // per point (dx, dy) in % of the eye distance
    for (size_t i = 0; i < e.size(); ++i) e[i] = (double(p[i]) - t[i]) / eye * 100;
    for (const Range& r : kGroups) {
      double s = 0;
      for (int k = r.first; k <= r.last; ++k) s += std::hypot(e[2 * size_t(k)], e[2 * size_t(k) + 1]);
      g.*(r.field) += s / double(r.last - r.first + 1);
    }
    double along = 0, across = 0;
    for (int k = 0; k <= 16; ++k) {
      const int a = std::max(k - 1, 0), b = std::min(k + 1, 16);
      double tx = t[2 * size_t(b)] - t[2 * size_t(a)], ty = t[2 * size_t(b) + 1] - t[2 * size_t(a) + 1];
      const double tl = std::hypot(tx, ty);
      if (tl > 0) tx /= tl, ty /= tl;
      const double dx = e[2 * size_t(k)], dy = e[2 * size_t(k) + 1];
      along += std::fabs(dx * tx + dy * ty) / 17;
      across += std::fabs(-dx * ty + dy * tx) / 17;
    }
    g.jaw_along += along, g.jaw_across += across;
    double ox = 0, oy = 0;
    for (size_t k = 0; k < 68; ++k) {
      ox += (e[2 * k] * ux + e[2 * k + 1] * uy) / 68;
      oy += (-e[2 * k] * uy + e[2 * k + 1] * ux) / 68;
    }
    g.offset_x += ox, g.offset_y += oy;
    ++g.faces;
  }
  if (g.faces) {
    const double n = double(g.faces);
    for (double* v : {&g.jaw, &g.brows, &g.nose, &g.eyes, &g.mouth_outer, &g.mouth_inner, &g.jaw_along,
                      &g.jaw_across, &g.offset_x, &g.offset_y})
      *v /= n;
  }
  return g;
}

std::string describe(const GroupErrors& g) {
  char b[320];
  std::snprintf(b, sizeof b,
                "jaw=%.2f%% brows=%.2f%% nose=%.2f%% eyes=%.2f%% mouth_outer=%.2f%% mouth_inner=%.2f%% "
                "jaw_along=%.2f%% jaw_across=%.2f%% offset_x=%+.2f%% offset_y=%+.2f%% n=%zu",
                g.jaw, g.brows, g.nose, g.eyes, g.mouth_outer, g.mouth_inner, g.jaw_along, g.jaw_across, g.offset_x,
                g.offset_y, g.faces);
  return b;
}

}  // namespace facet::tracker::train
