// facet-bench: per-stage timing of the Tracker (fixed-point and float) against dlib's 68-point
// shape_predictor on the same boxes, in the same run, plus re-detection on a 640×480 frame.
//   facet-bench            (dev faces and the franck clip from ../shared/data, or $FACET_DATA)
// Progress on stderr; per-stage table, then the summary last on stdout as one key=value line.
#include <algorithm>
#include <climits>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "facet/hal/args.h"
#include "eval/dlib_reference.h"
#include "facet/hal/data.h"
#include "facet/tracker/face_detector.h"
#include "facet/tracker/fixed_regressor.h"
#include "facet/tracker/tracker.h"
#include "train/face_set.h"
#include "train/pairs.h"

#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define FACET_TOGGLE_COLLECT() CALLGRIND_TOGGLE_COLLECT
#else
#define FACET_TOGGLE_COLLECT() ((void)0)
#endif

using namespace facet;
using namespace facet::tracker;

namespace {

constexpr const char* kHelp = R"(usage: facet-bench [options]
Times the Tracker per stage (detect, sample, regress, post-process, DEM) with the fixed-point and the
float cascade on the dev faces (each face tracked for --reps frames after its detection) and on the
first --video-frames frames of the franck clip, dlib's 68-point shape_predictor on the same boxes (the
facet detector's box of each dev face, the facet tracker's landmark box on the clip), and re-detection
on 640×480 frames holding one dev face: the whole-frame search (detect, a first detection) and the
search near a last box (detect_near, the face moved by 10 %/5 % of its size), found = IoU ≥ 0.25.
  --dev DIR           face folder (default <data>/faces-300w/dev)
  --video FILE        clip (default <data>/video/franck.mp4; "none" to skip)
  --faces N           dev faces used (default: all)
  --reps N            tracked frames per dev face (default 20)
  --video-frames N    clip frames (default 300)
  --model PATH        float model (default tracker/models/landmarks_reference.model)
  --qmodel PATH       fixed-point model (default tracker/models/landmarks_detect.qmodel)
  --track-model PATH  the fixed-point tracking cascade (default tracker/models/landmarks_track.qmodel);
                      none = the detection cascade also tracks (TrackerOptions::tracking_regressor_path)
  --dlib-model PATH   default /usr/share/dlib/shape_predictor_68_face_landmarks.dat
  --detect-only       only the re-detection on the 640×480 frames (summary: detect_ms, detect_near_ms)
  --det-width W       detector options for the re-detection part (defaults: DetectorOptions's):
  --det-neighbors N   max_width, min_neighbors, min_face_px and near_face_px
  --det-min-face N
  --det-near-face N
  --dump-clip FILE    write the clip's tracked frames for facet-cost (grey plane + the previous
                      frame's landmarks as the start), then exit
  --callgrind N       only N tracked frames of the fixed-point Tracker on the first clip frames, with
                      callgrind collection toggled on around each tracked track() call; run as
                      valgrind --tool=callgrind --collect-atstart=no build/bin/facet-bench --callgrind 100
                      and divide the Ir total by N (printed: callgrind_frames=N)
Last stdout line: fixed_frame_ms=<median> float_frame_ms=<median> dlib_ms=<median>
speedup_vs_dlib=<dlib_ms/fixed_frame_ms> detect_ms=<median> model_mb=<fixed model file, 10^6 bytes>
detect_near_ms=<median> fixed_plain_frame_ms=<median>; detect_ms is the whole-frame search;
fixed and float frames are the Tracker's defaults (test-time mirroring in every tracked frame);
fixed_plain_frame_ms is the fixed frame with TrackerOptions::mirror_tracking = false.
frame = one track() call in state tracking (sample + regress + post-process + DEM), wall clock.
)";

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct Stages {
  std::vector<double> frame, sample, regress, post, dem, detect;
  void add(const TrackResult& r, double wall_ms) {
    frame.push_back(wall_ms);
    sample.push_back(r.times_us.sample / 1000.0);
    regress.push_back(r.times_us.regress / 1000.0);
    post.push_back(r.times_us.post_process / 1000.0);
    dem.push_back(r.times_us.dem / 1000.0);
  }
};

struct Clip {
  std::vector<cv::Mat> bgr, grey;
};

// One tracker over the dev faces (reset, detect, then `reps` tracked frames each) and the clip.
// Tracked-frame stage times go to `s`; detection-frame detect times to s.detect. The boxes the
// tracker used (landmark boxes on the clip) go to `clip_boxes` when given.
bool run_tracker(bool fixed, bool mirror, const std::string& path, const std::string& track_path,
                 const std::vector<cv::Mat>& greys,
                 int reps, const Clip& clip, Stages& s, std::vector<cv::Rect2f>* clip_boxes) {
  TrackerOptions o;
  o.fixed_point = fixed;
  o.mirror_tracking = mirror;
  o.dem_async = false;  // the DEM stage measured in line: its full cost
  o.regressor_path = path;
  o.tracking_regressor_path = track_path;
  auto tracker = Tracker::create(o);
  if (!tracker) {
    std::cerr << "facet-bench: " << tracker.error().to_string() << "\n";
    return false;
  }
  uint64_t seq = 0;
  TrackResult last;
  auto one = [&](const cv::Mat& grey, bool& tracking) -> const TrackResult* {
    hal::Frame f;
    f.luma = {grey.data, grey.cols, grey.rows, int(grey.step)};
    f.sequence = seq;
    f.capture_ns = int64_t(seq++) * 33'333'333;
    const auto t0 = std::chrono::steady_clock::now();
    auto r = (*tracker)->track(f);
    const double ms = ms_since(t0);
    if (!r) return nullptr;
    last = *r;
    tracking = r->state == TrackState::kTracking;
    if (r->times_us.detect > 0) s.detect.push_back(r->times_us.detect / 1000.0);
    else if (tracking) s.add(*r, ms);
    return &last;
  };
  for (size_t i = 0; i < greys.size(); ++i) {
    (*tracker)->reset();
    bool tracking = false;
    for (int k = 0; k <= reps; ++k)
      if (!one(greys[i], tracking)) return false;
    if ((i + 1) % 20 == 0 || i + 1 == greys.size())
      std::fprintf(stderr, "\rfacet-bench: %s %zu/%zu faces", fixed ? "fixed" : "float", i + 1, greys.size());
  }
  std::fprintf(stderr, "\n");
  (*tracker)->reset();
  for (size_t i = 0; i < clip.grey.size(); ++i) {
    bool tracking = false;
    const TrackResult* r = one(clip.grey[i], tracking);
    if (!r) return false;
    if (clip_boxes) {
      cv::Rect2f b(0, 0, 0, 0);
      if (tracking) {
        float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
        for (const auto& p : r->landmarks) x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
        b = {x0, y0, x1 - x0, y1 - y0};
      }
      clip_boxes->push_back(b);
    }
  }
  return true;
}

void print_row(const char* name, const Stages& s) {
  std::printf("%-6s frames=%zu frame_ms=%.4f sample_ms=%.4f regress_ms=%.4f post_process_ms=%.4f dem_ms=%.4f detect_ms=%.3f\n",
              name, s.frame.size(), median(s.frame), median(s.sample), median(s.regress), median(s.post), median(s.dem),
              median(s.detect));
}

struct Redetection {
  std::vector<double> full_ms, near_ms;
  int full_found = 0, near_found = 0, faces = 0;
};

// See the call in main. Three timed calls per face and path; found counted on the first.
bool time_redetection(FaceDetector& det, const std::vector<cv::Mat>& greys,
                      const std::vector<std::vector<float>>& landmarks, Redetection& out) {
  cv::Mat canvas(480, 640, CV_8UC1), small;
  std::vector<float> placed(136);
  for (size_t i = 0; i < greys.size(); ++i) {
    canvas.setTo(cv::Scalar(96));
    const double k = 200.0 / greys[i].rows;
    cv::resize(greys[i], small, cv::Size(), k, k, cv::INTER_AREA);
    small = small(cv::Rect(0, 0, std::min(small.cols, 640), std::min(small.rows, 480)));
    const int ox = int((i * 97) % size_t(640 - small.cols + 1)), oy = int((i * 53) % size_t(480 - small.rows + 1));
    small.copyTo(canvas(cv::Rect(ox, oy, small.cols, small.rows)));
    for (size_t j = 0; j < 68; ++j)
      placed[2 * j] = float(landmarks[i][2 * j] * k + ox), placed[2 * j + 1] = float(landmarks[i][2 * j + 1] * k + oy);
    const FaceBox truth = train::landmark_bbox(placed);
    const FaceBox last{truth.x + 0.10f * truth.w, truth.y + 0.05f * truth.h, truth.w, truth.h};
    const hal::LumaView view{canvas.data, canvas.cols, canvas.rows, int(canvas.step)};
    auto hit = [&](const std::vector<FaceBox>& faces) {
      for (const FaceBox& b : faces)
        if (box_iou(b, truth) >= 0.25f) return true;
      return false;
    };
    for (int r = 0; r < 3; ++r) {
      auto t0 = std::chrono::steady_clock::now();
      auto full = det.detect(view);
      out.full_ms.push_back(ms_since(t0));
      t0 = std::chrono::steady_clock::now();
      auto near = det.detect_near(view, last);
      out.near_ms.push_back(ms_since(t0));
      if (!full || !near) {
        std::cerr << "facet-bench: " << (full ? near.error() : full.error()).to_string() << "\n";
        return false;
      }
      if (r == 0) out.full_found += hit(*full), out.near_found += hit(*near);
    }
    ++out.faces;
  }
  return true;
}

void print_redetection(const Redetection& d) {
  std::printf("detect_full frames=%zu found=%d/%d detect_full_640x480_ms=%.3f opencv_threads=%d\n", d.full_ms.size(),
              d.full_found, d.faces, median(d.full_ms), cv::getNumThreads());
  std::printf("detect_near frames=%zu found=%d/%d detect_near_640x480_ms=%.3f\n", d.near_ms.size(), d.near_found,
              d.faces, median(d.near_ms));
}

}  // namespace

int main(int argc, char** argv) try {
  hal::Args args(argc, argv, {"help", "detect-only"},
                   {"dev", "video", "faces", "reps", "video-frames", "model", "qmodel", "track-model", "dlib-model",
                    "det-width", "det-neighbors", "det-min-face", "det-near-face", "dump-clip", "callgrind"});
  if (args.has("help")) {
    std::cout << kHelp;
    return 0;
  }
  const std::string data = hal::data_dir();
  const std::string dev = args.get("dev", data.empty() ? "" : data + "/faces-300w/dev");
  const std::string video = args.get("video", data.empty() ? "none" : data + "/video/franck.mp4");
  const std::string model = args.get("model", default_regressor_path());
  const std::string qmodel = args.get("qmodel", default_fixed_regressor_path());
  const int reps = int(args.integer("reps", 20, 1, 1000000));
  if (args.has("dump-clip")) {
    // "FCLIP1" w h n, then per frame: w·h grey bytes, 136 f32 start landmarks.
    TrackerOptions o;
    o.regressor_path = qmodel;
    auto tracker = Tracker::create(o);
    cv::VideoCapture cap(video);
    std::FILE* out = std::fopen(args.get("dump-clip").c_str(), "wb");
    if (!tracker || !cap.isOpened() || !out) {
      std::cerr << "facet-bench: cannot create the tracker, open '" << video << "' or write the dump\n";
      return 1;
    }
    cv::Mat bgr, grey;
    std::vector<float> prev(136);
    bool tracking = false;
    int n = 0, seen = 0;
    std::fwrite("FCLIP1", 1, 6, out);
    int32_t hdr[3] = {0, 0, 0};
    std::fwrite(hdr, 4, 3, out);
    while (cap.read(bgr)) {
      cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
      if (tracking) {
        std::fwrite(grey.data, 1, size_t(grey.total()), out);
        std::fwrite(prev.data(), 4, 136, out);
        hdr[0] = grey.cols, hdr[1] = grey.rows, hdr[2] = ++n;
      }
      hal::Frame f;
      f.luma = {grey.data, grey.cols, grey.rows, int(grey.step)};
      f.sequence = uint64_t(seen++);
      auto r = (*tracker)->track(f);
      if (!r) return 1;
      tracking = r->state == TrackState::kTracking;
      for (size_t i = 0; i < 68; ++i) prev[2 * i] = r->landmarks[i].x, prev[2 * i + 1] = r->landmarks[i].y;
    }
    std::fseek(out, 6, SEEK_SET);
    std::fwrite(hdr, 4, 3, out);
    std::fclose(out);
    std::printf("dumped_frames=%d clip_frames=%d\n", n, seen);
    return 0;
  }
  if (args.has("callgrind")) {
    // Repeatable cost figure: instructions per tracked frame (clip frames, fixed-point Tracker).
    const int want = int(args.integer("callgrind", 100, 1, 1000000));
    TrackerOptions o;
    o.regressor_path = qmodel;
    auto tracker = Tracker::create(o);
    cv::VideoCapture cap(video);
    if (!tracker || !cap.isOpened()) {
      std::cerr << "facet-bench: cannot create the tracker or open '" << video << "'\n";
      return 1;
    }
    cv::Mat bgr, grey;
    int counted = 0, seen = 0, with_detect = 0;
    bool tracking = false;
    while (counted < want && cap.read(bgr)) {
      cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
      hal::Frame f;
      f.luma = {grey.data, grey.cols, grey.rows, int(grey.step)};
      f.sequence = uint64_t(seen);
      f.capture_ns = int64_t(seen++) * 33'333'333;
      // A frame that starts in state tracking runs no detector (detect_every = 0).
      const bool counted_frame = tracking && seen > 10;
      if (counted_frame) FACET_TOGGLE_COLLECT();
      auto r = (*tracker)->track(f);
      if (counted_frame) FACET_TOGGLE_COLLECT();
      if (!r) return 1;
      counted += counted_frame;
      with_detect += counted_frame && r->times_us.detect > 0;  // lost inside the call: re-detected
      tracking = r->state == TrackState::kTracking;
    }
    std::printf("callgrind_frames=%d with_redetection=%d clip_frames=%d\n", counted, with_detect, seen);
    return 0;
  }
  if (dev.empty()) {
    std::cerr << "facet-bench: no data folder (set FACET_DATA or place ../shared/data)\n";
    return 1;
  }
  auto set = train::load_face_set(dev, true);
  if (!set) {
    std::cerr << "facet-bench: " << set.error().to_string() << "\n";
    return 1;
  }
  const size_t n = std::min(set->names.size(), size_t(args.integer("faces", (long long)set->names.size(), 1, LLONG_MAX)));
  std::vector<cv::Mat> greys(n);
  for (size_t i = 0; i < n; ++i) cv::cvtColor(set->images[i], greys[i], cv::COLOR_BGR2GRAY);
  Redetection redetect;
  DetectorOptions det_options;
  det_options.max_width = int(args.integer("det-width", det_options.max_width, 16, 100000));
  det_options.min_neighbors = int(args.integer("det-neighbors", det_options.min_neighbors, 0, 100));
  det_options.min_face_px = int(args.integer("det-min-face", det_options.min_face_px, 1, 100000));
  det_options.near_face_px = int(args.integer("det-near-face", det_options.near_face_px, 1, 100000));
  if (args.has("detect-only")) {
    auto det = FaceDetector::create(det_options);
    if (!det) {
      std::cerr << "facet-bench: " << det.error().to_string() << "\n";
      return 1;
    }
    if (!time_redetection(*det, greys, set->landmarks, redetect)) return 1;
    print_redetection(redetect);
    std::printf("detect_ms=%.3f detect_near_ms=%.3f\n", median(redetect.full_ms), median(redetect.near_ms));
    return 0;
  }
  Clip clip;
  if (video != "none") {
    cv::VideoCapture cap(video);
    if (!cap.isOpened()) {
      std::cerr << "facet-bench: cannot open '" << video << "'\n";
      return 1;
    }
    const long frames = long(args.integer("video-frames", 300, 1, 100000000));
    cv::Mat bgr;
    while (long(clip.bgr.size()) < frames && cap.read(bgr)) {
      clip.bgr.push_back(bgr.clone());
      clip.grey.emplace_back();
      cv::cvtColor(bgr, clip.grey.back(), cv::COLOR_BGR2GRAY);
    }
  }
  std::fprintf(stderr, "facet-bench: %zu dev faces × %d tracked frames, %zu clip frames\n", n, reps, clip.grey.size());

  Stages fixed, fixed_plain, flt;
  std::vector<cv::Rect2f> clip_boxes;
  const std::string track_model = args.get("track-model");
  if (!run_tracker(true, true, qmodel, track_model, greys, reps, clip, fixed, &clip_boxes)) return 1;
  if (!run_tracker(true, false, qmodel, track_model, greys, reps, clip, fixed_plain, nullptr)) return 1;
  if (!run_tracker(false, true, model, "", greys, reps, clip, flt, nullptr)) return 1;

  // dlib on the same boxes: the facet detector's box per dev face, the fixed tracker's boxes on the clip.
  tools::DlibReference dlib;
  std::string err;
  if (!dlib.load(args.get("dlib-model", "/usr/share/dlib/shape_predictor_68_face_landmarks.dat"), err)) {
    std::cerr << "facet-bench: " << err << "\n";
    return 1;
  }
  auto det = FaceDetector::create();
  if (!det) {
    std::cerr << "facet-bench: " << det.error().to_string() << "\n";
    return 1;
  }
  std::vector<double> dlib_ms;
  auto time_dlib = [&](const cv::Mat& bgr, const cv::Rect2f& b, int times) {
    for (int k = 0; k < times; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const std::vector<float> p = dlib.predict(bgr, b);
      dlib_ms.push_back(ms_since(t0));
      if (p.size() != 136) throw std::runtime_error("dlib returned " + std::to_string(p.size()) + " values");
    }
  };
  for (size_t i = 0; i < n; ++i) {
    const hal::LumaView view{greys[i].data, greys[i].cols, greys[i].rows, int(greys[i].step)};
    auto box = train::detect_face_for(*det, view, set->landmarks[i]);
    if (!box) continue;
    time_dlib(set->images[i], cv::Rect2f(box->x, box->y, box->w, box->h), 5);
  }
  for (size_t i = 0; i < clip.bgr.size(); ++i)
    if (clip_boxes[i].width > 8) time_dlib(clip.bgr[i], clip_boxes[i], 1);
  std::fprintf(stderr, "facet-bench: dlib %zu predictions\n", dlib_ms.size());

  // Re-detection: each dev face (its crop shrunk to 200 px high) placed in a 640×480 grey frame.
  // Full frame: the first detection (detect). Near: a search around the face's landmark box moved
  // by (10 %, 5 %) of its size, as the tracker's last box of a face that moved after the loss
  // (detect_near). Found = a box with IoU ≥ 0.25 with the placed face's landmark box.
  auto redet = FaceDetector::create(det_options);
  if (!redet) {
    std::cerr << "facet-bench: " << redet.error().to_string() << "\n";
    return 1;
  }
  if (!time_redetection(*redet, greys, set->landmarks, redetect)) return 1;
  const double model_mb = double(std::filesystem::file_size(qmodel)) / 1e6;
  print_row("fixed", fixed);
  print_row("fixed-plain", fixed_plain);
  print_row("float", flt);
  std::printf("dlib   predictions=%zu predict_ms=%.4f\n", dlib_ms.size(), median(dlib_ms));
  print_redetection(redetect);
  const double fx = median(fixed.frame), dl = median(dlib_ms);
  std::printf("fixed_frame_ms=%.4f float_frame_ms=%.4f dlib_ms=%.4f speedup_vs_dlib=%.2f detect_ms=%.3f model_mb=%.2f "
              "detect_near_ms=%.3f fixed_plain_frame_ms=%.4f\n",
              fx, median(flt.frame), dl, fx > 0 ? dl / fx : 0.0, median(redetect.full_ms), model_mb,
              median(redetect.near_ms), median(fixed_plain.frame));
  return 0;
} catch (const std::exception& e) {
  std::cerr << "facet-bench: " << e.what() << "\n";
  return 2;
}
