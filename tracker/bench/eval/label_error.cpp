// facet-eval synthetic --per-user's label-error split (label_error.h).
#include "eval/label_error.h"

#include <Eigen/LU>
#include <cstdio>
#include <map>
#include <stdexcept>

namespace facet::tracker::tools {

const char* landmark_group_name(int group) {
  static constexpr const char* kNames[kNumGroups] = {"all", "jaw", "brows", "nose", "eyes", "mouth"};
  return group >= 0 && group < kNumGroups ? kNames[group] : "?";
}

bool in_landmark_group(int group, int k) {
  switch (group) {
    case kAll: return true;
    case kJaw: return k <= 16;
    case kBrows: return k >= 17 && k <= 26;
    case kNose: return k >= 27 && k <= 35;
    case kEyes: return k >= 36 && k <= 47;
    case kMouth: return k >= 48;
    default: return false;
  }
}

LabelErrorSplit split_label_error(std::span<const Landmarks2d> labels, std::span<const Landmarks2d> truth,
                                  std::span<const std::string> condition) {
  const size_t n = labels.size();
  if (n == 0 || truth.size() != n || condition.size() != n)
    throw std::invalid_argument("split_label_error: " + std::to_string(n) + " labels, " + std::to_string(truth.size()) +
                                " truths, " + std::to_string(condition.size()) + " conditions");
  // The frame's normalisation: x' = A_i (x − truth), A_i = R_i / d_i (eye line on +x, d_i its length).
  std::vector<Eigen::Matrix2d> a(n);
  std::vector<Landmarks2d> r(n);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d e = truth[i].col(45) - truth[i].col(36);
    const double d = e.norm();
    if (!(d > 0)) throw std::invalid_argument("split_label_error: frame " + std::to_string(i) + "'s truth has no eye distance");
    const double c = e.x() / d, s = e.y() / d;
    a[i] << c, s, -s, c;
    a[i] /= d;
    r[i] = 100 * a[i] * (labels[i] - truth[i]);
  }
  Landmarks2d b = Landmarks2d::Zero();
  for (const Landmarks2d& x : r) b += x / double(n);
  std::map<std::string, std::pair<Landmarks2d, int>> cond;
  for (size_t i = 0; i < n; ++i) {
    auto [it, fresh] = cond.try_emplace(condition[i], Landmarks2d::Zero(), 0);
    it->second.first += r[i] - b, ++it->second.second;
  }
  for (auto& [name, c] : cond) c.first /= double(c.second);

  LabelErrorSplit out;
  std::array<double, kNumGroups> sq_b{}, sq_c{}, sq_n{};
  std::array<int, kNumGroups> count{};
  for (size_t i = 0; i < n; ++i) {
    const Landmarks2d& c = cond.at(condition[i]).first;
    const Landmarks2d noise = r[i] - b - c;
    const Eigen::Matrix2d back = a[i].inverse() / 100;
    out.truth_plus_bias.push_back(truth[i] + back * b);
    out.truth_plus_systematic.push_back(truth[i] + back * (b + c));
    for (int g = 0; g < kNumGroups; ++g)
      for (int k = 0; k < kNumLandmarks; ++k) {
        if (!in_landmark_group(g, k)) continue;
        LabelErrorPart& p = out.groups[size_t(g)];
        p.nme += r[i].col(k).norm();
        p.bias_nme += b.col(k).norm();
        p.condition_nme += c.col(k).norm();
        p.noise_nme += noise.col(k).norm();
        p.without_noise_nme += (b.col(k) + c.col(k)).norm();
        sq_b[size_t(g)] += b.col(k).squaredNorm(), sq_c[size_t(g)] += c.col(k).squaredNorm(), sq_n[size_t(g)] += noise.col(k).squaredNorm();
        ++count[size_t(g)];
      }
  }
  for (int g = 0; g < kNumGroups; ++g) {
    LabelErrorPart& p = out.groups[size_t(g)];
    const double m = double(count[size_t(g)]), total = sq_b[size_t(g)] + sq_c[size_t(g)] + sq_n[size_t(g)];
    p.nme /= m, p.bias_nme /= m, p.condition_nme /= m, p.noise_nme /= m, p.without_noise_nme /= m;
    if (total > 0) p.bias_sq = sq_b[size_t(g)] / total, p.condition_sq = sq_c[size_t(g)] / total, p.noise_sq = sq_n[size_t(g)] / total;
  }
  return out;
}

std::array<LabelErrorPart, kNumGroups> mean_label_error(std::span<const LabelErrorSplit> faces) {
  std::array<LabelErrorPart, kNumGroups> m{};
  if (faces.empty()) return m;
  const double w = 1.0 / double(faces.size());
  for (const LabelErrorSplit& f : faces)
    for (size_t g = 0; g < m.size(); ++g) {
      const LabelErrorPart& p = f.groups[g];
      m[g].nme += w * p.nme, m[g].bias_nme += w * p.bias_nme, m[g].condition_nme += w * p.condition_nme;
      m[g].noise_nme += w * p.noise_nme, m[g].without_noise_nme += w * p.without_noise_nme;
      m[g].bias_sq += w * p.bias_sq, m[g].condition_sq += w * p.condition_sq, m[g].noise_sq += w * p.noise_sq;
    }
  return m;
}

std::string describe(const LabelErrorPart& p, int group) {
  char b[320];
  std::snprintf(b, sizeof b,
                "group=%s nme=%.2f%% bias=%.2f%% condition=%.2f%% noise=%.2f%% without_noise=%.2f%% sq_bias=%.0f%% "
                "sq_condition=%.0f%% sq_noise=%.0f%%",
                landmark_group_name(group), p.nme, p.bias_nme, p.condition_nme, p.noise_nme, p.without_noise_nme,
                100 * p.bias_sq, 100 * p.condition_sq, 100 * p.noise_sq);
  return b;
}

}  // namespace facet::tracker::tools
