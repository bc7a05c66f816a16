#include "pairs.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace facet::tracker::train {
namespace {

float median(std::vector<float> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// Robust σ: 1.4826 × median absolute deviation.
float robust_sigma(const std::vector<float>& v, float med) {
  std::vector<float> d;
  for (float x : v) d.push_back(std::fabs(x - med));
  return 1.4826f * median(d);
}

}  // namespace

Similarity detector_case_placement(const FaceBox& b, const BoxStats& st, float spread, std::mt19937_64& rng,
                                   std::normal_distribution<float>& g) {
  BoxToShape m = st.box_to_shape;
  m.scale *= std::exp(spread * st.sigma_log_scale * g(rng));
  m.dx += spread * st.sigma_dx * g(rng);
  m.dy += spread * st.sigma_dy * g(rng);
  Similarity place = m.place(b.x, b.y, b.w, b.h);
  const float rot = spread * st.sigma_rot * g(rng), c = std::cos(rot), sn = std::sin(rot);
  const float a = place.a;
  place.a = a * c;
  place.b = a * sn;
  return place;
}

void augment(TrainSample& s, size_t image, size_t n, const PairOptions& o, std::mt19937_64& rng,
             std::uniform_real_distribution<float>& u01) {
  if (u01(rng) < o.p_blur) s.image = int(image + n);
  if (u01(rng) < o.p_photo) {
    const float gain = o.gain_lo + (o.gain_hi - o.gain_lo) * u01(rng);
    const float gamma = std::exp(o.log_gamma * (2 * u01(rng) - 1));
    const float bias = o.bias * (2 * u01(rng) - 1);
    for (int v = 0; v < 256; ++v) {
      const float y = 255.f * std::pow(float(v) / 255.f, gamma) * gain + bias;
      s.lut[size_t(v)] = uint8_t(std::clamp(std::lround(y), 0l, 255l));
    }
  }
  if (u01(rng) < o.p_noise) s.noise = o.noise_max * u01(rng);
}

FaceBox landmark_bbox(std::span<const float> p) {
  float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
  for (size_t i = 0; i < kNumLandmarks; ++i) {
    x0 = std::min(x0, p[2 * i]), x1 = std::max(x1, p[2 * i]);
    y0 = std::min(y0, p[2 * i + 1]), y1 = std::max(y1, p[2 * i + 1]);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

BoxStats measure_boxes(const std::vector<std::vector<float>>& truth,
                       const std::vector<std::optional<FaceBox>>& det, std::span<const float> mean) {
  std::vector<float> ls, dx, dy, rot, bs, bdx, bdy;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (!det[i]) continue;
    const FaceBox& b = *det[i];
    const Similarity s = fit_similarity(mean, truth[i]);
    ls.push_back(std::log(s.scale() / b.w));
    dx.push_back((s.tx - (b.x + 0.5f * b.w)) / b.w);
    dy.push_back((s.ty - (b.y + 0.5f * b.h)) / b.h);
    rot.push_back(std::atan2(s.b, s.a));
    const FaceBox l = landmark_bbox(truth[i]);
    bs.push_back(b.w / std::max(l.w, l.h));
    bdx.push_back((b.x + 0.5f * b.w - (l.x + 0.5f * l.w)) / l.w);
    bdy.push_back((b.y + 0.5f * b.h - (l.y + 0.5f * l.h)) / l.h);
  }
  BoxStats st;
  st.measured = int(ls.size());
  if (ls.empty()) return st;
  const float mls = median(ls), mdx = median(dx), mdy = median(dy);
  st.box_to_shape = {std::exp(mls), mdx, mdy};
  st.landmark_box_to_box = {median(bs), median(bdx), median(bdy)};
  st.sigma_log_scale = robust_sigma(ls, mls);
  st.sigma_dx = robust_sigma(dx, mdx);
  st.sigma_dy = robust_sigma(dy, mdy);
  st.sigma_rot = robust_sigma(rot, median(rot));
  return st;
}

std::string describe(const PairOptions& o) {
  std::ostringstream s;
  s << "pairs: " << o.oversample << " per image; initial shape: another face's with p=" << o.p_other_shape
    << " else the mean; tracking pairs (truth jittered, sigma " << o.track_jitter
    << ", shape moved towards another face's by U[0," << o.track_shape_mix << "]) p=" << o.p_tracking
    << "; detector-case jitter " << o.spread << "x the measured sigma; ";
  if (o.p_given > 0) s << "given starts (jittered, sigma " << o.given_jitter << ") p=" << o.p_given << "; ";
  s << describe_photometric(o);
  return s.str();
}

std::string describe_photometric(const PairOptions& o) {
  std::ostringstream s;
  s << "blur (Gaussian sigma 1.2) p=" << o.p_blur << "; gain U[" << o.gain_lo << "," << o.gain_hi << "], gamma exp(U[-" << o.log_gamma << "," << o.log_gamma
    << "]), bias U[-" << o.bias << "," << o.bias << "] p=" << o.p_photo << "; noise sigma U[0," << o.noise_max
    << "] p=" << o.p_noise;
  return s.str();
}

std::vector<TrainSample> landmark_pairs(const std::vector<std::vector<float>>& truth,
                                        const std::vector<FaceBox>& box, std::span<const float> mean,
                                        const BoxStats& st, const PairOptions& o) {
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<float> u01(0.f, 1.f);
  std::normal_distribution<float> g(0.f, 1.f);
  const size_t n = truth.size();
  // A shape moved into the mean frame by its least-squares similarity; returns that similarity.
  auto to_mean_frame = [&](const std::vector<float>& shape, std::vector<float>& out) {
    const Similarity s = fit_similarity(shape, mean);
    out.resize(2 * kNumLandmarks);
    for (size_t k = 0; k < kNumLandmarks; ++k) s.apply(shape[2 * k], shape[2 * k + 1], out[2 * k], out[2 * k + 1]);
    return s;
  };
  // Every face's shape in the mean frame, for "another face's shape" initialisations.
  std::vector<std::vector<float>> normalised(n);
  for (size_t i = 0; i < n; ++i) to_mean_frame(truth[i], normalised[i]);
  std::vector<std::vector<float>> given_normalised(n);
  std::vector<Similarity> given_place(n);  // mean frame -> the given start, exactly
  for (size_t i = 0; i < n && i < o.given_start.size(); ++i)
    if (!o.given_start[i].empty()) given_place[i] = to_mean_frame(o.given_start[i], given_normalised[i]).inverse();
  std::vector<TrainSample> out;
  out.reserve(n * size_t(o.oversample));
  std::vector<float> mixed;  // a tracking pair's start shape
  for (size_t i = 0; i < n; ++i) {
    const int pairs = i < o.per_image_oversample.size() ? o.per_image_oversample[i] : o.oversample;
    for (int r = 0; r < pairs; ++r) {
      TrainSample s;
      s.truth = truth[i];
      s.current.resize(2 * kNumLandmarks);
      s.image = int(i);
      Similarity place;
      std::span<const float> shape = mean;
      // Drawn only where a start is given, so models without given starts rebuild identically.
      const bool given = !given_normalised[i].empty() && u01(rng) < o.p_given;
      if (given || u01(rng) < o.p_tracking) {
        place = given ? given_place[i] : fit_similarity(mean, truth[i]);
        shape = given ? given_normalised[i] : normalised[i];
        if (!given && o.track_shape_mix > 0 && n > 1) {
          size_t j = size_t(u01(rng) * float(n)) % n;
          if (j == i) j = (j + 1) % n;
          const float mix = o.track_shape_mix * u01(rng);
          mixed.resize(2 * kNumLandmarks);
          for (size_t k = 0; k < 2 * kNumLandmarks; ++k)
            mixed[k] = normalised[i][k] + mix * (normalised[j][k] - normalised[i][k]);
          shape = mixed;
        }
        const float jitter = given ? o.given_jitter : o.track_jitter;
        const float ls = jitter * g(rng), rot = jitter * g(rng);
        const float k = std::exp(ls), c = std::cos(rot), sn = std::sin(rot);
        const float a = place.a * k, b = place.b * k, face = 3 * place.scale();  // ≈ face width
        place.a = a * c - b * sn;
        place.b = a * sn + b * c;
        const float cx = place.tx, cy = place.ty;
        place.tx = cx + jitter * g(rng) * face;
        place.ty = cy + jitter * g(rng) * face;
      } else {
        const FaceBox& b = box[i];
        if (u01(rng) < o.p_other_shape) {
          size_t j = size_t(u01(rng) * float(n)) % n;
          if (j == i) j = (j + 1) % n;
          shape = normalised[j];
        }
        place = detector_case_placement(b, st, o.spread, rng, g);
      }
      for (size_t k = 0; k < kNumLandmarks; ++k)
        place.apply(shape[2 * k], shape[2 * k + 1], s.current[2 * k], s.current[2 * k + 1]);
      augment(s, i, n, o, rng, u01);
      out.push_back(std::move(s));
    }
  }
  return out;
}


std::string describe(const DdePairOptions& d) {
  std::ostringstream s;
  s << "dde pairs: identity swap (another face's u, half of them u=0; D recomputed, the guess keeps the old D) p="
    << d.p_identity << "; guess from the detector box (mean-shape pose, e=0, D=0) p=" << d.p_box
    << ", else the truth perturbed: rotation sigma " << d.rot_sigma << " rad/axis, translation sigma " << d.trans_sigma
    << " x face width, depth log-sigma " << d.depth_sigma << ", another face's e p=" << d.p_expression
    << ", another face's D (size-scaled) p=" << d.p_displacement;
  return s.str();
}

std::vector<TrainSample> dde_pairs(const DdeSpace& space, const std::vector<std::vector<float>>& states,
                                   const std::vector<std::vector<float>>& truth, const std::vector<FaceBox>& box,
                                   std::span<const float> mean, const BoxStats& st, const PairOptions& o,
                                   const DdePairOptions& d) {
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<float> u01(0.f, 1.f);
  std::normal_distribution<float> g(0.f, 1.f);
  const size_t n = states.size();
  constexpr size_t kE = DdeSpace::kExpression, kD = DdeSpace::kDisplacement, kU = DdeSpace::kIdentity;
  const size_t dim = size_t(space.dim()), size = size_t(space.state_size());
  std::vector<float> scale(n);  // px per mean-shape unit
  for (size_t i = 0; i < n; ++i) scale[i] = fit_similarity(mean, truth[i]).scale();
  auto other = [&](size_t i) {
    size_t j = size_t(u01(rng) * float(n)) % n;
    return j == i ? (j + 1) % n : j;
  };
  std::vector<TrainSample> out;
  out.reserve(n * size_t(o.oversample));
  std::vector<float> placed(2 * kNumLandmarks), delta(dim, 0.f);
  for (size_t i = 0; i < n; ++i) {
    const int pairs = i < o.per_image_oversample.size() ? o.per_image_oversample[i] : o.oversample;
    for (int r = 0; r < pairs; ++r) {
      TrainSample s;
      s.image = int(i);
      s.truth = states[i];
      std::vector<float> old_d(s.truth.begin() + std::ptrdiff_t(kD), s.truth.begin() + std::ptrdiff_t(dim));
      if (n > 1 && u01(rng) < d.p_identity) {
        const bool zero = u01(rng) < 0.5f;
        const size_t j = other(i);
        for (size_t q = kU; q < size; ++q) s.truth[q] = zero ? 0.f : states[j][q];
        space.fit_displacement(s.truth, truth[i]);
      }
      s.current = s.truth;
      std::copy(old_d.begin(), old_d.end(), s.current.begin() + std::ptrdiff_t(kD));
      if (u01(rng) < d.p_box) {
        const Similarity place = detector_case_placement(box[i], st, o.spread, rng, g);
        for (size_t k = 0; k < kNumLandmarks; ++k) place.apply(mean[2 * k], mean[2 * k + 1], placed[2 * k], placed[2 * k + 1]);
        DdeShape p;
        PinholeCamera cam;
        Eigen::VectorXd u;
        space.unpack(s.truth, p, cam, u);
        s.current = space.initial_state(placed, cam, u);
      } else {
        std::fill(delta.begin(), delta.end(), 0.f);
        for (size_t q = 0; q < 3; ++q) delta[DdeSpace::kRotation + q] = d.rot_sigma * g(rng);
        // Image-plane translation in mean-shape units (face width ≈ 3 units).
        delta[DdeSpace::kTranslation] = 3 * d.trans_sigma * g(rng);
        delta[DdeSpace::kTranslation + 1] = 3 * d.trans_sigma * g(rng);
        delta[DdeSpace::kTranslation + 2] = d.depth_sigma * g(rng);
        std::vector<float> lm(2 * kNumLandmarks);
        space.landmarks(s.current, lm);
        space.apply(s.current, delta, fit_similarity(mean, lm));
        if (n > 1 && u01(rng) < d.p_expression) {
          const size_t j = other(i);
          std::copy(states[j].begin() + std::ptrdiff_t(kE), states[j].begin() + std::ptrdiff_t(kD),
                    s.current.begin() + std::ptrdiff_t(kE));
        }
        if (n > 1 && u01(rng) < d.p_displacement) {
          const size_t j = other(i);
          const float k = scale[i] / std::max(scale[j], 1e-6f);
          for (size_t q = kD; q < dim; ++q) s.current[q] = k * states[j][q];
        }
      }
      augment(s, i, n, o, rng, u01);
      out.push_back(std::move(s));
    }
  }
  return out;
}
}  // namespace facet::tracker::train

namespace facet::tracker::train {
std::optional<FaceBox> detect_face_for(FaceDetector& detector, const hal::LumaView& grey,
                                       std::span<const float> truth, int* faces_seen) {
  auto faces = detector.detect(grey);
  if (faces_seen) *faces_seen = faces ? int(faces->size()) : 0;
  if (!faces || faces->empty()) return std::nullopt;
  const FaceBox l = landmark_bbox(truth);
  float best = 0.25f;
  std::optional<FaceBox> pick;
  for (const FaceBox& b : *faces) {
    const float iou = box_iou(b, l);
    if (iou >= best) best = iou, pick = b;
  }
  return pick;
}
}  // namespace facet::tracker::train

namespace facet::tracker::train {

Result<void> prepare_training_images(const std::vector<cv::Mat>& bgr, const std::vector<std::vector<float>>& landmarks,
                                     bool mirror, FaceDetector& detector, TrainingImages& out) {
  if (bgr.size() != landmarks.size()) return fail(EINVAL, "training images: " + std::to_string(bgr.size()) +
                                                              " images but " + std::to_string(landmarks.size()) + " shapes");
  out = TrainingImages{};
  for (size_t i = 0; i < bgr.size(); ++i) {
    if (landmarks[i].size() != 2 * size_t(kNumLandmarks)) return fail(EINVAL, "training images: face " + std::to_string(i) + " has no 68 points");
    cv::Mat g;
    cv::cvtColor(bgr[i], g, cv::COLOR_BGR2GRAY);
    out.grey.push_back(g);
    out.truth.push_back(landmarks[i]);
  }
  const size_t n = out.grey.size();
  if (mirror) {
    for (size_t i = 0; i < n; ++i) {
      cv::Mat f;
      cv::flip(out.grey[i], f, 1);
      std::vector<float> m(2 * kNumLandmarks);
      mirror_landmarks(out.truth[i], f.cols, m);
      out.grey.push_back(f);
      out.truth.push_back(m);
    }
  }
  const size_t images = out.grey.size();
  for (size_t i = 0; i < images; ++i) {
    cv::Mat b;
    cv::GaussianBlur(out.grey[i], b, cv::Size(0, 0), 1.2);
    out.grey.push_back(b);
  }
  for (const cv::Mat& g : out.grey) out.views.push_back({g.data, g.cols, g.rows, int(g.step)});
  std::vector<std::optional<FaceBox>> found(images);
  for (size_t i = 0; i < images; ++i) {
    found[i] = detect_face_for(detector, out.views[i], out.truth[i]);
    out.detected += found[i].has_value();
  }
  out.mean = procrustes_mean(out.truth);
  out.stats = measure_boxes(out.truth, found, out.mean);
  if (out.stats.measured < 10)
    return fail(EINVAL, "the detector found only " + std::to_string(out.stats.measured) +
                            " faces; cannot measure the box mapping");
  RegressorModel probe;
  probe.landmark_box_to_box = out.stats.landmark_box_to_box;
  out.boxes.resize(images);
  for (size_t i = 0; i < images; ++i) {
    if (found[i]) {
      out.boxes[i] = *found[i];
    } else {
      const FaceBox l = landmark_bbox(out.truth[i]);
      box_from_landmark_box(probe, l.x, l.y, l.w, l.h, out.boxes[i].x, out.boxes[i].y, out.boxes[i].w, out.boxes[i].h);
    }
  }
  return {};
}

}  // namespace facet::tracker::train
