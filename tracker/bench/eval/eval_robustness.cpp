// facet-eval synthetic --script robustness (eval_robustness.h).
#include "eval/eval_robustness.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <opencv2/imgproc.hpp>

namespace facet::tracker::tools {
namespace {

constexpr int kLead = kEventLead, kTail = kEventTail, kBefore = kEventBefore, kEndWindow = 5, kSlide = 3;
constexpr double kRecovered = 1.2;  // × the NME before the event

bool is_occluder(EventKind k) { return k == EventKind::kHand || k == EventKind::kObject; }

// 0..1: how far an occluder has slid in at frame k of n (in over kSlide frames, out over kSlide).
double slide_in(int k, int n) {
  return std::clamp(std::min(double(k + 1) / kSlide, double(n - k) / kSlide), 0.0, 1.0);
}

cv::Point2d point(const Landmarks2d& p, int k) { return {p(0, k), p(1, k)}; }

cv::Point2d mean_point(const Landmarks2d& p, int first, int last) {
  cv::Point2d m(0, 0);
  for (int k = first; k <= last; ++k) m += point(p, k);
  return m / double(last - first + 1);
}

// Where an occluder sits when fully in (centre, half sizes, px), where it comes from (a unit
// vector pointing to its entry side) and the direction its fingers point.
struct Placement {
  cv::Point2d centre, half, from, fingers;
};

Placement place(const std::string& region, const Landmarks2d& p) {
  double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
  for (int k = 0; k < kNumLandmarks; ++k)
    x0 = std::min(x0, p(0, k)), x1 = std::max(x1, p(0, k)), y0 = std::min(y0, p(1, k)), y1 = std::max(y1, p(1, k));
  Placement pl;
  if (region == "mouth") {  // mouth and chin, from below, fingers across the face
    const cv::Point2d nose = point(p, 33), chin = point(p, 8);
    pl.centre = {0.5 * (p(0, 4) + p(0, 12)), 0.5 * (nose.y + chin.y) + 0.1 * (chin.y - nose.y)};
    pl.half = {0.55 * (p(0, 12) - p(0, 4)), 0.65 * (chin.y - nose.y)};
    pl.from = {0, 1};
    pl.fingers = {1, 0};
  } else if (region == "eye") {  // the image-left eye and its brow, from the side, fingers up
    const double w = std::fabs(p(0, 39) - p(0, 36));
    pl.centre = mean_point(p, 36, 41) + cv::Point2d(-0.1 * w, -0.2 * w);
    pl.half = {1.1 * w, 1.0 * w};
    pl.from = {-1, 0};
    pl.fingers = {0, -1};
  } else {  // "half": the image-left half of the face, from the side, fingers up
    pl.centre = {0.5 * (x0 + p(0, 27)) - 4, 0.5 * (y0 + y1)};
    pl.half = {0.5 * (p(0, 27) - x0) + 6, 0.62 * (y1 - y0)};
    pl.from = {-1, 0};
    pl.fingers = {0, -1};
  }
  return pl;
}

// The mean colour of the cheeks and nose (between the eyes and the mouth): the hand's skin tone.
cv::Scalar skin_tone(const cv::Mat& img, const Landmarks2d& p) {
  cv::Rect r(cv::Point(int(p(0, 36)), int(p(1, 29))), cv::Point(int(p(0, 45)), int(p(1, 33))));
  r &= cv::Rect(0, 0, img.cols, img.rows);
  return r.area() > 0 ? cv::mean(img(r)) : cv::Scalar(120, 140, 180);
}

// Paints `paint` (frame-sized BGR) into `img` where `mask` (8-bit) is set, blending its soft edge,
// and marks the landmarks under it (mask > 50 %) invisible.
void composite(cv::Mat& img, const cv::Mat& paint, cv::Mat mask, const Landmarks2d& p,
               std::array<bool, kNumLandmarks>& visible) {
  cv::GaussianBlur(mask, mask, {5, 5}, 1.5);
  for (int y = 0; y < img.rows; ++y) {
    cv::Vec3b* o = img.ptr<cv::Vec3b>(y);
    const cv::Vec3b* s = paint.ptr<cv::Vec3b>(y);
    const uint8_t* m = mask.ptr<uint8_t>(y);
    for (int x = 0; x < img.cols; ++x)
      if (m[x]) {
        const int a = m[x];
        for (int c = 0; c < 3; ++c) o[x][c] = uint8_t((o[x][c] * (255 - a) + s[x][c] * a + 127) / 255);
      }
  }
  for (int k = 0; k < kNumLandmarks; ++k) {
    const int x = int(std::lround(p(0, k))), y = int(std::lround(p(1, k)));
    if (x >= 0 && y >= 0 && x < mask.cols && y < mask.rows && mask.at<uint8_t>(y, x) > 127) visible[size_t(k)] = false;
  }
}

void draw_occluder(const ScriptEvent& e, int k, const cv::Mat& texture, SyntheticFrame& f,
                   std::array<bool, kNumLandmarks>& visible) {
  const Placement pl = place(e.region, f.landmarks);
  const double in = slide_in(k, e.frames);
  const double travel = 2.2 * (std::fabs(pl.from.x) * pl.half.x + std::fabs(pl.from.y) * pl.half.y);
  const cv::Point2d c = pl.centre + pl.from * (1 - in) * travel;
  cv::Mat mask = cv::Mat::zeros(f.image.size(), CV_8U);
  cv::Mat paint(f.image.size(), CV_8UC3);
  // The texture over the occluder's box (the whole frame is painted; the mask selects).
  cv::resize(texture, paint, f.image.size(), 0, 0, cv::INTER_LINEAR);
  if (e.kind == EventKind::kHand) {
    const cv::Point2d palm_half = pl.half * 0.8;
    cv::ellipse(mask, cv::Point(c), cv::Size(palm_half), 0, 0, 360, 255, -1, cv::LINE_AA);
    // Four fingers from the palm's far side, spread across it.
    const cv::Point2d across(-pl.fingers.y, pl.fingers.x);
    const double reach = std::fabs(pl.fingers.x) * palm_half.x + std::fabs(pl.fingers.y) * palm_half.y;
    const double spread = std::fabs(across.x) * palm_half.x + std::fabs(across.y) * palm_half.y;
    const int thick = std::max(3, int(0.42 * spread));
    for (int j = 0; j < 4; ++j) {
      const cv::Point2d base = c + across * (spread * (-0.6 + 0.4 * j)) + pl.fingers * (0.5 * reach);
      cv::line(mask, cv::Point(base), cv::Point(base + pl.fingers * (reach * (j == 0 || j == 3 ? 0.8 : 1.0))), 255, thick,
               cv::LINE_AA);
    }
    // Skin: the face's own tone, modulated by the texture's luma (real image grain).
    cv::Mat luma;
    cv::cvtColor(paint, luma, cv::COLOR_BGR2GRAY);
    const double mean_luma = std::max(1.0, cv::mean(luma)[0]);
    const cv::Scalar skin = skin_tone(f.image, f.landmarks);
    for (int y = 0; y < paint.rows; ++y)
      for (int x = 0; x < paint.cols; ++x) {
        const double g = std::clamp(0.75 + 0.5 * luma.at<uint8_t>(y, x) / mean_luma - 0.5, 0.6, 1.3);
        for (int ch = 0; ch < 3; ++ch) paint.at<cv::Vec3b>(y, x)[ch] = cv::saturate_cast<uint8_t>(skin[ch] * g);
      }
  } else {  // an object: the other photo's content itself, a slightly turned rectangle
    const cv::RotatedRect box(cv::Point2f(c), cv::Size2f(float(2 * pl.half.x), float(1.4 * pl.half.y)), 10);
    cv::Point2f q[4];
    box.points(q);
    std::vector<cv::Point> poly(q, q + 4);
    cv::fillConvexPoly(mask, poly, 255, cv::LINE_AA);
  }
  composite(f.image, paint, mask, f.landmarks, visible);
}

void apply_lighting(const ScriptEvent& e, int k, SyntheticFrame& f) {
  cv::Mat img;
  f.image.convertTo(img, CV_32FC3);
  if (e.kind == EventKind::kBrightness) {
    const double ramp = std::clamp(std::min(double(k + 1) / 2, double(e.frames - k) / 2), 0.0, 1.0);
    img *= 1 + (e.factor - 1) * ramp;
  } else {  // a shadow band (gain 0.4 at its centre) crossing the face from the image-left side
    double x0 = 1e9, x1 = -1e9;
    for (int j = 0; j < kNumLandmarks; ++j) x0 = std::min(x0, f.landmarks(0, j)), x1 = std::max(x1, f.landmarks(0, j));
    const double w = x1 - x0, t = (k + 0.5) / e.frames;
    const double cx = x0 - 0.5 * w + t * 2 * w, sigma = 0.3 * w;
    for (int x = 0; x < img.cols; ++x) {
      const double g = 1 - 0.6 * std::exp(-std::pow((x - cx) / sigma, 2));
      img.col(x) *= g;
    }
  }
  img.convertTo(f.image, CV_8UC3);
}

// The frame zoomed about the face's landmark centroid: in over 8 frames, held, out over the last 8.
// The truth's depth divides by the zoom (weak perspective: the face nearer by that factor).
void apply_lean(const ScriptEvent& e, int k, SyntheticFrame& f) {
  const double a = std::clamp(std::min(double(k + 1) / 8, double(e.frames - k) / 8), 0.0, 1.0);
  const double zoom = 1 + (e.factor - 1) * a;
  const Eigen::Vector2d c = f.landmarks.rowwise().mean();
  const cv::Mat m = (cv::Mat_<double>(2, 3) << zoom, 0, c.x() * (1 - zoom), 0, zoom, c.y() * (1 - zoom));
  cv::Mat out;
  cv::warpAffine(f.image, out, m, f.image.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  f.image = out;
  f.landmarks = ((f.landmarks.colwise() - c) * zoom).colwise() + c;
  f.truth.translation_mm.z() /= zoom;
}

double mean_of(const std::vector<double>& v) {
  if (v.empty()) return std::nan("");
  double s = 0;
  for (double x : v) s += x;
  return s / double(v.size());
}

// NME over the points whose visibility is `which` (% of the truth's outer-eye distance); NaN when
// there are none.
double nme_where(const FrameEval& e, const std::array<bool, kNumLandmarks>& visible, bool which) {
  const double eye = (e.truth_landmarks.col(36) - e.truth_landmarks.col(45)).norm();
  double sum = 0;
  int n = 0;
  for (int k = 0; k < kNumLandmarks; ++k)
    if (visible[size_t(k)] == which) sum += (e.truth_landmarks.col(k) - e.tracked_landmarks.col(k)).norm(), ++n;
  return n && eye > 0 ? 100 * sum / n / eye : std::nan("");
}

// The texture patch for a face: of the four 64×64 corners of another photo that stay clear of its
// face's landmark box, the one with the most texture (grey-level σ).
cv::Mat background_patch(const train::FaceSet& set, size_t other) {
  const cv::Mat& img = set.images[other];
  const auto& lm = set.landmarks[other];
  float x0 = 1e9f, y0 = 1e9f, x1 = -1e9f, y1 = -1e9f;
  for (size_t k = 0; k < kNumLandmarks; ++k)
    x0 = std::min(x0, lm[2 * k]), x1 = std::max(x1, lm[2 * k]), y0 = std::min(y0, lm[2 * k + 1]),
    y1 = std::max(y1, lm[2 * k + 1]);
  const int side = std::min({64, img.cols, img.rows});
  const cv::Rect face(cv::Point(int(x0), int(y0)), cv::Point(int(x1) + 1, int(y1) + 1));
  cv::Rect best(0, 0, side, side);
  double best_score = -1;
  for (int corner = 0; corner < 4; ++corner) {
    const cv::Rect r(corner % 2 ? img.cols - side : 0, corner / 2 ? img.rows - side : 0, side, side);
    cv::Mat grey;
    cv::cvtColor(img(r), grey, cv::COLOR_BGR2GRAY);
    cv::Scalar mean, sd;
    cv::meanStdDev(grey, mean, sd);
    // A corner reaching into the face counts only when no corner is clear of it.
    const double score = sd[0] - ((r & face).area() > 0 ? 1000 : 0);
    if (score > best_score) best_score = score, best = r;
  }
  return img(best).clone();
}

void print_event(const char* label, const std::string& who, const EventResult& r) {
  std::printf("%s %s %s nme_clean=%.2f nme_before=%.2f nme_during_visible=%.2f nme_during_hidden=%.2f nme_after=%.2f nme_end=%.2f "
              "recovery_frames=%d displaced=%d left_tracking=%d conf_before=%.2f conf_during=%.2f conf_after=%.2f depth_err_pct=%.2f\n",
              label, who.c_str(), r.name.c_str(), r.nme_clean, r.nme_before, r.nme_during_visible, r.nme_during_hidden, r.nme_after,
              r.nme_end, r.recovery_frames, int(r.displaced), int(r.left_tracking), r.conf_before, r.conf_during, r.conf_after,
              r.depth_err_pct);
}

}  // namespace

std::string ScriptEvent::name() const {
  char buf[64];
  switch (kind) {
    case EventKind::kHand: std::snprintf(buf, sizeof buf, "hand_%s_%d", region.c_str(), frames); break;
    case EventKind::kObject: std::snprintf(buf, sizeof buf, "object_%s_%d", region.c_str(), frames); break;
    case EventKind::kShadow: std::snprintf(buf, sizeof buf, "shadow_sweep_%d", frames); break;
    case EventKind::kBrightness: std::snprintf(buf, sizeof buf, "brightness_%.2f_%d", factor, frames); break;
    case EventKind::kFastYaw: std::snprintf(buf, sizeof buf, "fast_yaw_%d", frames); break;
    case EventKind::kFastRoll: std::snprintf(buf, sizeof buf, "fast_roll_%d", frames); break;
    case EventKind::kGone: std::snprintf(buf, sizeof buf, "gone_%d", frames); break;
    case EventKind::kLean: std::snprintf(buf, sizeof buf, "lean_%.2f_%d", factor, frames); break;
  }
  return buf;
}

RobustnessScript robustness_script() {
  RobustnessScript s;
  const std::vector<ScriptEvent> plan = {
      {EventKind::kHand, "mouth", 1, 0, 6},   {EventKind::kHand, "mouth", 1, 0, 15},  {EventKind::kHand, "mouth", 1, 0, 30},
      {EventKind::kHand, "eye", 1, 0, 6},     {EventKind::kHand, "eye", 1, 0, 15},    {EventKind::kHand, "half", 1, 0, 6},
      {EventKind::kHand, "half", 1, 0, 15},   {EventKind::kObject, "mouth", 1, 0, 15}, {EventKind::kShadow, "", 1, 0, 20},
      {EventKind::kBrightness, "", 0.45, 0, 15}, {EventKind::kBrightness, "", 1.7, 0, 15},
      {EventKind::kFastYaw, "", 1, 0, 12},    {EventKind::kFastRoll, "", 1, 0, 12},  {EventKind::kLean, "", 1.2, 0, 24},
      {EventKind::kGone, "", 1, 0, 15},
  };
  int t = kLead;  // warm-up: the first detection
  for (ScriptEvent e : plan) {
    e.start = t + kLead;
    s.events.push_back(e);
    t = e.start + e.frames + kTail;
  }
  s.steps.resize(size_t(t));
  for (size_t i = 0; i < s.steps.size(); ++i) {
    s.steps[i].segment = "still";
    s.steps[i].yaw = 3 * std::sin(2 * std::numbers::pi * double(i) / 50);
  }
  for (const ScriptEvent& e : s.events) {
    for (int k = 0; k < e.frames; ++k) {
      SequenceStep& st = s.steps[size_t(e.start + k)];
      st.segment = e.name();
      // Out over 3 frames, held, back over 3: 8°/frame, fast for a tracker at 30 fps.
      const double a = std::clamp(std::min(double(k + 1) / 3, double(e.frames - 1 - k) / 3), 0.0, 1.0);
      if (e.kind == EventKind::kFastYaw) st.yaw += 25 * a;
      if (e.kind == EventKind::kFastRoll) st.roll = 20 * a;
    }
  }
  return s;
}

void apply_events(const RobustnessScript& script, size_t i, const cv::Mat& texture, SyntheticFrame& frame,
                  std::array<bool, kNumLandmarks>& visible) {
  for (const ScriptEvent& e : script.events) {
    const int k = int(i) - e.start;
    if (k < 0 || k >= e.frames) continue;
    if (is_occluder(e.kind)) draw_occluder(e, k, texture, frame, visible);
    else if (e.kind == EventKind::kShadow || e.kind == EventKind::kBrightness) apply_lighting(e, k, frame);
    else if (e.kind == EventKind::kLean) apply_lean(e, k, frame);
    else if (e.kind == EventKind::kGone) {
      cv::resize(texture, frame.image, frame.image.size(), 0, 0, cv::INTER_LINEAR);
      visible.fill(false);
    }
  }
}

std::vector<EventResult> score_events(const RobustnessScript& script, const std::vector<FrameEval>& evals,
                                      const std::vector<std::array<bool, kNumLandmarks>>& visible) {
  std::vector<EventResult> out;
  auto tracked_nme = [&](int i, std::vector<double>& v) {
    if (i >= 0 && i < int(evals.size()) && evals[size_t(i)].tracked) v.push_back(evals[size_t(i)].nme);
  };
  // The face's clean level: the frames before the first event (after the warm-up).
  std::vector<double> clean_frames;
  if (!script.events.empty())
    for (int i = script.events.front().start - kBefore; i < script.events.front().start; ++i) tracked_nme(i, clean_frames);
  const double clean = mean_of(clean_frames);
  for (const ScriptEvent& e : script.events) {
    EventResult r;
    r.name = e.name();
    r.nme_clean = clean;
    std::vector<double> before, during, hidden, after, end, cb, cd, ca;
    for (int i = e.start - kBefore; i < e.start; ++i) tracked_nme(i, before), cb.push_back(evals[size_t(i)].confidence);
    for (int i = e.start; i < e.start + e.frames; ++i) {
      const FrameEval& f = evals[size_t(i)];
      cd.push_back(f.confidence);
      r.left_tracking |= !f.tracked;
      if (f.tracked) {
        const double v = nme_where(f, visible[size_t(i)], true), h = nme_where(f, visible[size_t(i)], false);
        if (!std::isnan(v)) during.push_back(v);
        if (!std::isnan(h)) hidden.push_back(h);
      }
    }
    const int after0 = e.start + e.frames;
    r.nme_before = mean_of(before);
    for (int k = 0; k < kTail; ++k) {
      const int i = after0 + k;
      if (i >= int(evals.size())) break;
      const FrameEval& f = evals[size_t(i)];
      ca.push_back(f.confidence);
      tracked_nme(i, after);
      if (k >= kTail - kEndWindow) tracked_nme(i, end);
      if (r.recovery_frames < 0 && f.tracked && f.nme <= kRecovered * clean) r.recovery_frames = k;
    }
    r.nme_during_visible = mean_of(during);
    r.nme_during_hidden = mean_of(hidden);
    r.nme_after = mean_of(after);
    r.nme_end = mean_of(end);
    r.displaced = !(end.size() == size_t(kEndWindow) && r.nme_end <= kRecovered * clean);
    r.conf_before = mean_of(cb), r.conf_during = mean_of(cd), r.conf_after = mean_of(ca);
    if (e.kind == EventKind::kLean) {
      std::vector<double> ratio, err;
      double f0 = 0;
      for (int i = e.start - kBefore; i < e.start; ++i)
        if (const FrameEval& f = evals[size_t(i)]; f.tracked) ratio.push_back(f.tracked_z_mm / f.truth_z_mm), f0 = f.focal_px;
      const double r0 = mean_of(ratio);
      for (int i = e.start; i < e.start + e.frames; ++i)
        if (const FrameEval& f = evals[size_t(i)]; f.tracked && f.focal_px > 0)
          err.push_back(100 * std::fabs(f.tracked_z_mm * f0 / f.focal_px / f.truth_z_mm / r0 - 1));
      r.depth_err_pct = mean_of(err);
    }
    out.push_back(r);
  }
  return out;
}

int run_robustness(const RobustnessRun& run) {
  const RobustnessScript script = robustness_script();
  std::vector<FrameEval> all;
  std::map<std::string, std::vector<EventResult>> by_event;
  std::vector<std::string> order;
  int occlusions = 0, recovered5 = 0, displaced = 0, others = 0, others_recovered5 = 0;
  for (size_t fi = 0; fi < run.faces.size(); ++fi) {
    const Candidate& c = run.faces[fi];
    SequenceRenderer renderer(run.profiler, run.set.images[c.index], c.fit, run.mode);
    const cv::Mat texture = background_patch(run.set, (c.index + 1) % run.set.images.size());
    std::vector<std::array<bool, kNumLandmarks>> visible(script.steps.size());
    const FrameDisturbance disturb = [&](size_t i, SyntheticFrame& f) {
      visible[i].fill(true);
      apply_events(script, i, texture, f, visible[i]);
    };
    auto evals = track_sequence(run.tracker, renderer, script.steps, c.fit.name, 25, &run.out, disturb);
    if (!evals) {
      std::fprintf(stderr, "facet-eval synthetic: %s\n", evals.error().to_string().c_str());
      return 1;
    }
    const std::vector<EventResult> events = score_events(script, *evals, visible);
    for (size_t j = 0; j < events.size(); ++j) {
      const EventResult& r = events[j];
      print_event("event", c.fit.name, r);
      if (!by_event.count(r.name)) order.push_back(r.name);
      by_event[r.name].push_back(r);
      const bool ok5 = r.recovery_frames >= 0 && r.recovery_frames <= 5;
      if (is_occluder(script.events[j].kind)) occlusions += 1, recovered5 += ok5, displaced += r.displaced;
      else others += 1, others_recovered5 += ok5, displaced += r.displaced;
    }
    all.insert(all.end(), evals->begin(), evals->end());
  }
  for (const std::string& name : order) {
    const auto& rs = by_event[name];
    std::vector<double> b, d, h, a, e, rec, cb, cd, ca, de;
    int ok5 = 0, disp = 0, left = 0;
    for (const EventResult& r : rs) {
      b.push_back(r.nme_before), d.push_back(r.nme_during_visible), a.push_back(r.nme_after), e.push_back(r.nme_end);
      if (!std::isnan(r.nme_during_hidden)) h.push_back(r.nme_during_hidden);
      cb.push_back(r.conf_before), cd.push_back(r.conf_during), ca.push_back(r.conf_after);
      if (!std::isnan(r.depth_err_pct)) de.push_back(r.depth_err_pct);
      if (r.recovery_frames >= 0) rec.push_back(r.recovery_frames);
      ok5 += r.recovery_frames >= 0 && r.recovery_frames <= 5;
      disp += r.displaced, left += r.left_tracking;
    }
    std::printf("event_type %s events=%zu nme_before=%.2f nme_during_visible=%.2f nme_during_hidden=%.2f nme_after=%.2f "
                "nme_end=%.2f recovered_within_5=%d mean_recovery_frames=%.1f displaced=%d left_tracking=%d conf_before=%.2f "
                "conf_during=%.2f conf_after=%.2f depth_err_pct=%.2f\n",
                name.c_str(), rs.size(), mean_of(b), mean_of(d), mean_of(h), mean_of(a), mean_of(e), ok5, mean_of(rec), disp, left,
                mean_of(cb), mean_of(cd), mean_of(ca), mean_of(de));
  }
  print_confidence_auc(all);
  const SyntheticSummary s = summarise(all);
  std::printf("occlusion_recovered_within_5=%.1f%% (%d/%d) other_recovered_within_5=%.1f%% (%d/%d) displaced=%d "
              "nme=%.2f%% tracked=%.1f%% frames=%d\n",
              100.0 * recovered5 / std::max(1, occlusions), recovered5, occlusions,
              100.0 * others_recovered5 / std::max(1, others), others_recovered5, others, displaced, s.nme_mean,
              100.0 * s.tracked / std::max(1, s.frames), s.frames);
  return s.tracked ? 0 : 1;
}

}  // namespace facet::tracker::tools
