#include "face_set.h"

#include <cmath>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

namespace facet::tracker::train {

Result<FaceSet> load_face_set(const std::string& dir, bool load_images) {
  const std::string tsv = dir + "/landmarks.tsv";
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
    if (load_images) {
      const std::string img = dir + "/images/" + c[0] + ".jpg";
      cv::Mat m = cv::imread(img, cv::IMREAD_COLOR);
      if (m.empty()) return fail(ENOENT, "face set: cannot read image '" + img + "'");
      set.images.push_back(m);
    }
  }
  if (set.names.empty()) return fail(EINVAL, "face set: no faces in '" + tsv + "'");
  return set;
}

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

}  // namespace facet::tracker::train
