#include "trainer.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <thread>

namespace facet::tracker::train {

using MatF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic>;
using VecF = Eigen::VectorXf;
using Mat8 = Eigen::Matrix<uint8_t, Eigen::Dynamic, Eigen::Dynamic>;

void parallel_blocks(size_t n, int threads, const std::function<void(size_t, size_t, int)>& fn) {
  threads = std::max(1, threads);
  if (threads == 1 || n < 64) {
    fn(0, n, 0);
    return;
  }
  std::vector<std::thread> pool;
  for (int b = 0; b < threads; ++b) {
    const size_t begin = n * size_t(b) / size_t(threads), end = n * size_t(b + 1) / size_t(threads);
    pool.emplace_back([&fn, begin, end, b] { fn(begin, end, b); });
  }
  for (auto& t : pool) t.join();
}

std::vector<std::array<int, 3>> delaunay(std::span<const float> xy) {
  const int n = int(xy.size() / 2);
  std::vector<double> px(size_t(n) + 3), py(size_t(n) + 3);
  double minx = 1e30, miny = 1e30, maxx = -1e30, maxy = -1e30;
  for (int i = 0; i < n; ++i) {
    px[size_t(i)] = xy[2 * size_t(i)];
    py[size_t(i)] = xy[2 * size_t(i) + 1];
    minx = std::min(minx, px[size_t(i)]);
    maxx = std::max(maxx, px[size_t(i)]);
    miny = std::min(miny, py[size_t(i)]);
    maxy = std::max(maxy, py[size_t(i)]);
  }
  const double span = std::max(maxx - minx, maxy - miny) * 20 + 1, cx = (minx + maxx) / 2,
               cy = (miny + maxy) / 2;
  px[size_t(n)] = cx - span, py[size_t(n)] = cy - span;
  px[size_t(n) + 1] = cx + span, py[size_t(n) + 1] = cy - span;
  px[size_t(n) + 2] = cx, py[size_t(n) + 2] = cy + span;
  auto ccw = [&](std::array<int, 3> t) {
    const double cr = (px[size_t(t[1])] - px[size_t(t[0])]) * (py[size_t(t[2])] - py[size_t(t[0])]) -
                      (py[size_t(t[1])] - py[size_t(t[0])]) * (px[size_t(t[2])] - px[size_t(t[0])]);
    if (cr < 0) std::swap(t[1], t[2]);
    return t;
  };
  auto in_circle = [&](const std::array<int, 3>& t, int p) {
    const double ax = px[size_t(t[0])] - px[size_t(p)], ay = py[size_t(t[0])] - py[size_t(p)];
    const double bx = px[size_t(t[1])] - px[size_t(p)], by = py[size_t(t[1])] - py[size_t(p)];
    const double qx = px[size_t(t[2])] - px[size_t(p)], qy = py[size_t(t[2])] - py[size_t(p)];
    const double det = (ax * ax + ay * ay) * (bx * qy - qx * by) - (bx * bx + by * by) * (ax * qy - qx * ay) +
                       (qx * qx + qy * qy) * (ax * by - bx * ay);
    return det > 0;
  };
  std::vector<std::array<int, 3>> tris{ccw({n, n + 1, n + 2})};
  for (int p = 0; p < n; ++p) {
    std::vector<std::array<int, 3>> keep;
    std::vector<std::array<int, 2>> edges;
    for (const auto& t : tris) {
      if (in_circle(t, p)) {
        for (int e = 0; e < 3; ++e) edges.push_back({t[size_t(e)], t[size_t((e + 1) % 3)]});
      } else {
        keep.push_back(t);
      }
    }
    // Boundary of the cavity: edges that appear once (in either direction).
    for (size_t i = 0; i < edges.size(); ++i) {
      bool shared = false;
      for (size_t j = 0; j < edges.size(); ++j) {
        if (i != j && edges[i][0] == edges[j][1] && edges[i][1] == edges[j][0]) shared = true;
      }
      if (!shared) keep.push_back(ccw({edges[i][0], edges[i][1], p}));
    }
    tris.swap(keep);
  }
  std::vector<std::array<int, 3>> out;
  for (const auto& t : tris) {
    if (t[0] < n && t[1] < n && t[2] < n) out.push_back(t);
  }
  return out;
}

namespace {

// (x, y) in mean-shape units bound to the triangle with the nearest centroid; false when its
// barycentric coordinates would extrapolate far (|w| > 3).
bool attach_to_triangle(std::span<const float> mean, const std::vector<std::array<int, 3>>& triangles, float x,
                        float y, IndexedPoint& p) {
  size_t best = 0;
  float best_d = 1e30f;
  for (size_t t = 0; t < triangles.size(); ++t) {
    float cx = 0, cy = 0;
    for (int c : triangles[t]) {
      cx += mean[2 * size_t(c)] / 3;
      cy += mean[2 * size_t(c) + 1] / 3;
    }
    const float d = (cx - x) * (cx - x) + (cy - y) * (cy - y);
    if (d < best_d) best_d = d, best = t;
  }
  const auto& t = triangles[best];
  const float x0 = mean[2 * size_t(t[0])], y0 = mean[2 * size_t(t[0]) + 1];
  const float x1 = mean[2 * size_t(t[1])], y1 = mean[2 * size_t(t[1]) + 1];
  const float x2 = mean[2 * size_t(t[2])], y2 = mean[2 * size_t(t[2]) + 1];
  const float det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
  const float w1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) / det;
  const float w2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) / det;
  for (int j = 0; j < 3; ++j) p.corner[size_t(j)] = uint16_t(t[size_t(j)]);
  p.weight = {1 - w1 - w2, w1, w2};
  return std::max({std::fabs(p.weight[0]), std::fabs(w1), std::fabs(w2)}) <= 3.f;
}

}  // namespace

std::vector<IndexedPoint> random_points(std::span<const float> mean,
                                        const std::vector<std::array<int, 3>>& triangles, int n,
                                        float padding, std::mt19937_64& rng) {
  float minx = 1e30f, miny = 1e30f, maxx = -1e30f, maxy = -1e30f;
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    minx = std::min(minx, mean[2 * i]);
    maxx = std::max(maxx, mean[2 * i]);
    miny = std::min(miny, mean[2 * i + 1]);
    maxy = std::max(maxy, mean[2 * i + 1]);
  }
  const float pw = (maxx - minx) * padding, ph = (maxy - miny) * padding;
  std::uniform_real_distribution<float> ux(minx - pw, maxx + pw), uy(miny - ph, maxy + ph);
  std::vector<IndexedPoint> pts(static_cast<size_t>(n));
  for (auto& p : pts)
    for (;;) {
      const float x = ux(rng), y = uy(rng);
      if (attach_to_triangle(mean, triangles, x, y, p)) break;
    }
  return pts;
}

std::vector<IndexedPoint> landmark_points(std::span<const float> mean,
                                          const std::vector<std::array<int, 3>>& triangles, int n, float radius,
                                          std::mt19937_64& rng) {
  const float eye = std::hypot(mean[2 * 36] - mean[2 * 45], mean[2 * 36 + 1] - mean[2 * 45 + 1]);
  std::uniform_int_distribution<int> landmark(0, int(kNumLandmarks) - 1);
  std::uniform_real_distribution<float> u01(0, 1);
  std::vector<IndexedPoint> pts(static_cast<size_t>(n));
  for (auto& p : pts)
    for (;;) {
      const size_t l = size_t(landmark(rng));
      const float r = radius * eye * std::sqrt(u01(rng)), a = 2 * float(M_PI) * u01(rng);
      if (attach_to_triangle(mean, triangles, mean[2 * l] + r * std::cos(a), mean[2 * l + 1] + r * std::sin(a), p))
        break;
    }
  return pts;
}

namespace {

void normalise_shape(std::vector<float>& s) {
  double cx = 0, cy = 0;
  for (size_t i = 0; i < kNumLandmarks; ++i) cx += s[2 * i], cy += s[2 * i + 1];
  cx /= kNumLandmarks, cy /= kNumLandmarks;
  double r = 0;
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    s[2 * i] -= float(cx), s[2 * i + 1] -= float(cy);
    r += s[2 * i] * s[2 * i] + s[2 * i + 1] * s[2 * i + 1];
  }
  const float k = float(1 / std::sqrt(r / kNumLandmarks));
  for (float& v : s) v *= k;
}

}  // namespace

float best_split(std::span<const int> d, const Eigen::Ref<const Eigen::VectorXf>& target, float margin) {
  // d are integer grey-level differences in [-255, 255]: one histogram pass, then every cut.
  constexpr int kLo = -255, kBins = 511;
  std::vector<double> sum(kBins, 0.0);
  std::vector<int64_t> count(kBins, 0);
  double total = 0;
  for (size_t i = 0; i < d.size(); ++i) {
    const int b = std::clamp(d[i], kLo, -kLo) - kLo;
    sum[size_t(b)] += target(Eigen::Index(i));
    ++count[size_t(b)];
    total += target(Eigen::Index(i));
  }
  const double n = double(d.size()), lo = margin * n, hi = (1 - margin) * n;
  double best = -1, s = 0;  // every reduction is >= 0, so best < 0 = no admissible cut
  int64_t k = 0;
  int cut = 0;
  for (int b = 0; b + 1 < kBins; ++b) {
    s += sum[size_t(b)];
    k += count[size_t(b)];
    if (double(k) < lo || double(k) > hi || k == 0 || double(k) == n) continue;
    // Reduction of the squared error when each side is replaced by its mean.
    const double r = s * s / double(k) + (total - s) * (total - s) / (n - double(k));
    if (r > best) best = r, cut = b;
  }
  if (best < 0) {  // every value in one cut's reach: fall back to the median
    std::vector<int> m(d.begin(), d.end());
    std::nth_element(m.begin(), m.begin() + std::ptrdiff_t(m.size() / 2), m.end());
    return float(m[m.size() / 2]) + 0.5f;
  }
  return float(cut + kLo) + 0.5f;
}

std::vector<float> procrustes_mean(const std::vector<std::vector<float>>& shapes) {
  std::vector<float> mean = shapes.at(0);
  normalise_shape(mean);
  for (int iter = 0; iter < 10; ++iter) {
    std::vector<double> acc(2 * kNumLandmarks, 0.0);
    for (const auto& s : shapes) {
      const Similarity to_mean = fit_similarity(s, mean);
      for (size_t i = 0; i < kNumLandmarks; ++i) {
        float x, y;
        to_mean.apply(s[2 * i], s[2 * i + 1], x, y);
        acc[2 * i] += x, acc[2 * i + 1] += y;
      }
    }
    for (size_t i = 0; i < acc.size(); ++i) mean[i] = float(acc[i] / double(shapes.size()));
    normalise_shape(mean);
  }
  return mean;
}

Result<RegressorModel> train_regressor(std::span<const hal::LumaView> images,
                                       std::vector<TrainSample>& samples, const ShapeSpace& space,
                                       std::span<const float> mean_shape,
                                       std::span<const float> output_scale,
                                       const TrainOptions& opt, std::vector<StageReport>* report,
                                       const TrainProgress& progress) {
  const size_t N = samples.size(), D = size_t(space.dim()), P = size_t(opt.points);
  const int F = opt.depth, B = 1 << F;
  if (N < 2) return fail(EINVAL, "train: need at least 2 samples");
  if (output_scale.size() != D) return fail(EINVAL, "train: output_scale size != space dim");
  if (mean_shape.size() != 2 * kNumLandmarks) return fail(EINVAL, "train: mean shape size");
  for (const auto& s : samples) {
    if (s.image < 0 || size_t(s.image) >= images.size()) return fail(EINVAL, "train: sample image index");
    if (s.truth.size() != size_t(space.state_size()) || s.current.size() != s.truth.size())
      return fail(EINVAL, "train: sample state size");
  }
  RegressorModel m;
  m.stages = opt.stages;
  m.ferns = opt.ferns;
  m.depth = F;
  m.points = opt.points;
  m.dim = int(D);
  m.mean_shape.assign(mean_shape.begin(), mean_shape.end());
  m.output_scale.assign(output_scale.begin(), output_scale.end());
  m.point.reserve(size_t(opt.stages) * P);
  m.test.reserve(size_t(opt.stages) * size_t(opt.ferns) * size_t(F));
  m.bins.reserve(size_t(opt.stages) * size_t(opt.ferns) * size_t(B) * D);

  std::mt19937_64 rng(opt.seed);
  const auto triangles = delaunay(mean_shape);
  const int T = opt.threads;
  Mat8 raw(N, P);       // sampled grey levels (after augmentation), exact integers
  MatF vc(N, P);        // the same, centred per point
  MatF resid(N, D);     // scaled residual, updated fern by fern
  MatF resid0(N, D);    // at stage start
  std::vector<Similarity> frames(N);
  std::vector<int> bin_of(N);

  for (int t = 0; t < opt.stages; ++t) {
    std::vector<IndexedPoint> pts;
    if (opt.point_radius_first > 0) {
      const float f = opt.stages > 1 ? float(t) / float(opt.stages - 1) : 0.f;
      const float last = opt.point_radius_last > 0 ? opt.point_radius_last : opt.point_radius_first;
      pts = landmark_points(mean_shape, triangles, opt.points, opt.point_radius_first + f * (last - opt.point_radius_first), rng);
    } else {
      pts = random_points(mean_shape, triangles, opt.points, opt.padding, rng);
    }
    m.point.insert(m.point.end(), pts.begin(), pts.end());
    MatF prior;  // locality weight of every pair, when the prior is on
    if (opt.locality > 0) {
      std::vector<float> at(2 * P);  // the points placed on the mean shape
      place_points(pts.data(), int(P), mean_shape, at.data());
      prior.resize(Eigen::Index(P), Eigen::Index(P));
      for (size_t a = 0; a < P; ++a)
        for (size_t b = 0; b < P; ++b)
          prior(Eigen::Index(a), Eigen::Index(b)) =
              std::exp(-std::hypot(at[2 * a] - at[2 * b], at[2 * a + 1] - at[2 * b + 1]) / opt.locality);
    }
    // Sample every point on every sample, and the normalised residual.
    parallel_blocks(N, T, [&](size_t b, size_t e, int) {
      std::vector<float> lm(2 * kNumLandmarks), xy(2 * P), r(D);
      std::vector<uint8_t> v(P);
      for (size_t i = b; i < e; ++i) {
        const TrainSample& s = samples[i];
        space.landmarks(s.current, lm);
        frames[i] = fit_similarity(mean_shape, lm);
        place_points(pts.data(), int(P), lm, xy.data());
        sample_points(images[size_t(s.image)], xy.data(), int(P), v.data());
        std::mt19937_64 nrng(opt.seed ^ (uint64_t(t) << 40) ^ (i * 0x9E3779B97F4A7C15ull));
        std::normal_distribution<float> noise(0.f, 1.f);
        for (size_t p = 0; p < P; ++p) {
          float g = s.lut[v[p]];
          if (s.noise > 0) g += s.noise * noise(nrng);
          raw(Eigen::Index(i), Eigen::Index(p)) = uint8_t(std::clamp(std::lround(g), 0l, 255l));
        }
        space.residual(s.truth, s.current, frames[i], r);
        for (size_t d = 0; d < D; ++d) resid(Eigen::Index(i), Eigen::Index(d)) = r[d] / output_scale[d];
      }
    });
    if (report) {
      StageReport sr;
      sr.residual_before = resid.rowwise().norm().mean() / std::sqrt(double(D));
      report->push_back(sr);
    }
    resid0 = resid;
    // Pixel means and covariance (once per stage).
    VecF mu = raw.cast<float>().colwise().mean().transpose();
    parallel_blocks(N, T, [&](size_t b, size_t e, int) {
      vc.middleRows(Eigen::Index(b), Eigen::Index(e - b)) =
          raw.middleRows(Eigen::Index(b), Eigen::Index(e - b)).cast<float>().rowwise() - mu.transpose();
    });
    std::vector<MatF> part(size_t(std::max(T, 1)), MatF::Zero(P, P));
    parallel_blocks(N, T, [&](size_t b, size_t e, int blk) {
      const auto rows = vc.middleRows(Eigen::Index(b), Eigen::Index(e - b));
      part[size_t(blk)].noalias() = rows.transpose() * rows;
    });
    MatF cov = part[0];
    for (size_t k = 1; k < part.size(); ++k) cov += part[k];
    cov /= float(N);

    for (int k = 0; k < opt.ferns; ++k) {
      MatF Y(D, F);
      std::normal_distribution<float> g(0.f, 1.f);
      for (Eigen::Index i = 0; i < Y.size(); ++i) Y.data()[i] = g(rng);
      // Projections c_f = r·Y_f and their covariance with every point.
      MatF c(N, F);
      std::vector<MatF> cpart(size_t(std::max(T, 1)), MatF::Zero(P, F));
      parallel_blocks(N, T, [&](size_t b, size_t e, int blk) {
        const Eigen::Index bb = Eigen::Index(b), n = Eigen::Index(e - b);
        c.middleRows(bb, n).noalias() = resid.middleRows(bb, n) * Y;
        cpart[size_t(blk)].noalias() = vc.middleRows(bb, n).transpose() * c.middleRows(bb, n);
      });
      MatF cp = cpart[0];
      for (size_t q = 1; q < cpart.size(); ++q) cp += cpart[q];
      cp /= float(N);
      std::vector<FernTest> tests(static_cast<size_t>(F));
      for (int f = 0; f < F; ++f) {
        // Best pair by correlation; var(c) is common to all pairs, so it is left out.
        float best = -1;
        int bm = 0, bn = 1;
        for (size_t a = 0; a < P; ++a) {
          for (size_t b2 = 0; b2 < P; ++b2) {
            if (a == b2) continue;
            const float num = cp(Eigen::Index(a), f) - cp(Eigen::Index(b2), f);
            if (num <= 0) continue;
            const float den = cov(Eigen::Index(a), Eigen::Index(a)) + cov(Eigen::Index(b2), Eigen::Index(b2)) -
                              2 * cov(Eigen::Index(a), Eigen::Index(b2));
            if (den <= 1e-3f) continue;
            float corr = num / std::sqrt(den);
            if (opt.locality > 0) corr *= prior(Eigen::Index(a), Eigen::Index(b2));
            if (corr <= best) continue;
            bool used = false;
            for (int q = 0; q < f; ++q) {
              if ((tests[size_t(q)].a == a && tests[size_t(q)].b == b2) ||
                  (tests[size_t(q)].a == b2 && tests[size_t(q)].b == a))
                used = true;
            }
            if (used) continue;
            best = corr, bm = int(a), bn = int(b2);
          }
        }
        std::vector<int> d(N);
        for (size_t i = 0; i < N; ++i)
          d[i] = int(raw(Eigen::Index(i), bm)) - int(raw(Eigen::Index(i), bn));
        // Drawn in both modes, so the random stream (and the shipped models' rebuild) stays the same.
        std::uniform_real_distribution<double> uq(0.2, 0.8);
        const size_t q = std::min(N - 1, size_t(uq(rng) * double(N)));
        float threshold;
        if (opt.best_threshold) {
          threshold = best_split(d, c.col(f), opt.split_margin);
        } else {
          std::nth_element(d.begin(), d.begin() + std::ptrdiff_t(q), d.end());
          threshold = float(d[q]) + 0.5f;
        }
        tests[size_t(f)] = {uint16_t(bm), uint16_t(bn), threshold};
      }
      // Bins: shrunk means of the residuals that fall in them.
      std::vector<MatF> sums(size_t(std::max(T, 1)), MatF::Zero(D, B));
      std::vector<std::vector<int>> counts(size_t(std::max(T, 1)), std::vector<int>(size_t(B), 0));
      parallel_blocks(N, T, [&](size_t b, size_t e, int blk) {
        std::vector<uint8_t> v(P);
        for (size_t i = b; i < e; ++i) {
          int bin = 0;
          for (int f = 0; f < F; ++f) {
            const auto& ft = tests[size_t(f)];
            const float dd = float(int(raw(Eigen::Index(i), ft.a)) - int(raw(Eigen::Index(i), ft.b)));
            bin |= int(dd > ft.threshold) << f;
          }
          bin_of[i] = bin;
          sums[size_t(blk)].col(bin) += resid.row(Eigen::Index(i)).transpose();
          ++counts[size_t(blk)][size_t(bin)];
        }
      });
      MatF out = MatF::Zero(D, B);
      for (size_t q = 0; q < sums.size(); ++q) out += sums[q];
      for (int bin = 0; bin < B; ++bin) {
        int cnt = 0;
        for (size_t q = 0; q < counts.size(); ++q) cnt += counts[q][size_t(bin)];
        out.col(bin) *= opt.learning_rate / (float(cnt) + opt.beta);
      }
      parallel_blocks(N, T, [&](size_t b, size_t e, int) {
        for (size_t i = b; i < e; ++i) resid.row(Eigen::Index(i)) -= out.col(bin_of[i]).transpose();
      });
      m.test.insert(m.test.end(), tests.begin(), tests.end());
      for (int bin = 0; bin < B; ++bin)
        for (size_t dd = 0; dd < D; ++dd) m.bins.push_back(out(Eigen::Index(dd), bin));
      if (progress) progress(t, k);
    }
    // Move every sample by the stage's total output.
    parallel_blocks(N, T, [&](size_t b, size_t e, int) {
      std::vector<float> delta(D);
      for (size_t i = b; i < e; ++i) {
        for (size_t d = 0; d < D; ++d)
          delta[d] = (resid0(Eigen::Index(i), Eigen::Index(d)) - resid(Eigen::Index(i), Eigen::Index(d))) *
                     output_scale[d];
        space.apply(samples[i].current, delta, frames[i]);
      }
    });
    if (report) report->back().residual_after = resid.rowwise().norm().mean() / std::sqrt(double(D));
  }
  if (auto ok = validate(m); !ok) return fail(EINVAL, "train: produced an invalid model: " + ok.error().message);
  return m;
}

}  // namespace facet::tracker::train
