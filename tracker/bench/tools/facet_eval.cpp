// facet-eval: accuracy of the regressor on face folders (images), tracking on clips (video) and
// pose/expression accuracy on synthetic sequences with known truth (synthetic).
//   facet-eval images DIR [--init detector|box] [--compare dlib] [--predictions FILE] [--plot F.svg|png]
// Summary last on stdout: NME=<mean>% median=<m>% fail8=<f>% n=<n> detected=<d>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <fstream>
#include <iostream>
#include <map>
#include <opencv2/imgproc.hpp>

#include "eval/ced_plot.h"
#include "facet/hal/args.h"
#include "eval/dlib_reference.h"
#include "eval/eval_synthetic.h"
#include "eval/evaluation_tracker.h"
#include "eval/eval_video.h"
#include "facet/tracker/cascade.h"
#include "facet/tracker/dde_shape.h"
#include "model/dde_space.h"
#include "facet/tracker/face_detector.h"
#include "model/fits_file.h"
#include "facet/tracker/fixed_regressor.h"
#include "train/quantize.h"
#include "facet/tracker/regressor.h"
#include "train/face_set.h"
#include "train/pairs.h"

using namespace facet;
using namespace facet::tracker;

namespace {

constexpr const char* kHelp = R"(usage: facet-eval images DIR [options]
       facet-eval video FILE [options]
       facet-eval synthetic [options]
images: single-image accuracy on a face folder (landmarks.tsv + images/).
  --init detector|box  initial box: the face detector, falling back (counted) to a box derived from the
                       ground-truth landmark box (default detector); box = always the derived box
  --inits N            initial placements per face, median of the results (default 9, as the
                       Tracker after a detection)
  --no-mirror          no test-time mirroring (default: the cascade also runs on the mirror image
                       and the two results are averaged, as the Tracker after a detection;
                       regressor.h run_mirror_averaged; landmark models only)
  --track-model M      the tracking cascade (e.g. the shipped landmarks_track.qmodel): the passes after
                       the first run it instead of --model, as the Tracker's next frames on a still
                       face (the Tracker itself runs only --model on a detection's frame)
  --passes N           runs of a cascade per face (default 1; 2 with --track-model): each pass after
                       the first starts from the previous result with one start (mirrored unless
                       --no-mirror), as the Tracker's next frame on a still face; landmark models only
  --pass-first-stage K  the passes after the first run stages [K, T) only
  --compare dlib       also run Debian's dlib 68-point predictor (its HOG detector, GT-box fallback)
  --dlib-model PATH    default /usr/share/dlib/shape_predictor_68_face_landmarks.dat
  --predictions FILE   write facet's 68 points per face (landmarks.tsv layout)
  --dlib-predictions FILE  with --compare dlib: dlib's 68 points per face, the same layout
  --per-face FILE      per-face NME table (none by default)
  --plot FILE.svg|png  CED curves of facet (and dlib)
  --model PATH         regressor model (default: the shipped landmarks_detect.qmodel, the firmware's
                       detection cascade; with --float landmarks_reference.model)
  --face-model F       face model for a DDE model (default: the shipped tracker/models/face.fmodel); a DDE
                       model runs from one start (u = 0, f = 1.2 x the larger image side), --inits ignored
  --float              run a float --model as the float reference (default: the fixed-point runtime;
                       a float --model is quantised in memory at --rank R, default 32)
  --groups             also where the error is: per landmark group (jaw, brows, nose, eyes, outer and
                       inner mouth), the jaw's error along / across its contour, and the mean signed
                       offset in the face's frame (x along the eye line, y down the face), all in % of
                       the eye-corner distance; one line "groups ..." (and "dlib_groups ...") before
                       the yaw bins
  --yaw-bins FITS      also the NME per |yaw| bin (<15, 15-30, >30 deg; yaw of each face's fit in FITS,
                       written by facet-model fit), one line "yaw_bins ..." before the summary
video: see facet-eval video --help.  synthetic: see facet-eval synthetic --help.
Last stdout line: NME=<mean>% median=<m>% fail8=<f>% n=<n> detected=<d>; with --compare dlib the line
before it is dlib's, prefixed by "dlib ".
)";

struct Summary {
  double mean = 0, median = 0, fail8 = 0;
  size_t n = 0;
};

Summary summarise(std::vector<double> e) {
  Summary s;
  s.n = e.size();
  if (e.empty()) return s;
  for (double v : e) s.mean += v, s.fail8 += v > 8;
  s.mean /= double(e.size());
  s.fail8 = 100 * s.fail8 / double(e.size());
  std::sort(e.begin(), e.end());
  s.median = e.size() % 2 ? e[e.size() / 2] : 0.5 * (e[e.size() / 2 - 1] + e[e.size() / 2]);
  return s;
}

void print_summary(const char* prefix, const Summary& s, int detected) {
  std::printf("%sNME=%.2f%% median=%.2f%% fail8=%.1f%% n=%zu detected=%d\n", prefix, s.mean, s.median, s.fail8,
              s.n, detected);
}

int run_images(const hal::Args& args) {
  if (args.positional.size() < 2) {
    std::cerr << "facet-eval images: DIR missing (see --help)\n";
    return 2;
  }
  const std::string dir = args.positional[1];
  const std::string init = args.get("init", "detector");
  if (init != "detector" && init != "box") {
    std::cerr << "facet-eval: --init must be detector or box\n";
    return 2;
  }
  const int inits = int(args.integer("inits", 9, 1, 64));
  const bool mirror = !args.has("no-mirror");
  const int pass_first = int(args.integer("pass-first-stage", 0, 0, 1000));
  // The firmware's fixed-point cascade unless --float (a fixed-point file runs as it is either way).
  const bool use_float = args.has("float");
  const std::string model_path = args.get("model", use_float ? default_regressor_path() : default_fixed_regressor_path());
  // Float or fixed-point cascade: the placement tables of the model, and one call for a face.
  Regressor reg;
  FixedRegressor fixed;
  bool use_fixed = !use_float;
  {
    std::ifstream f(model_path, std::ios::binary);
    char magic[8] = {};
    f.read(magic, 8);
    use_fixed |= is_fixed_regressor(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(magic), 8));
  }
  QuantizeOptions qo;
  qo.rank = int(args.integer("rank", 32, 1, 136));
  if (use_fixed) {
    auto q = load_fixed_model(model_path, qo);
    if (!q) {
      std::cerr << "facet-eval: " << q.error().to_string() << "\n";
      return 1;
    }
    fixed = FixedRegressor(std::move(*q));
  } else {
    auto model = load_regressor(model_path);
    if (!model) {
      std::cerr << "facet-eval: " << model.error().to_string() << "\n";
      return 1;
    }
    reg = Regressor(std::move(*model));
  }
  // A DDE model (ShapeKind::kDde) regresses P through the face model: its state needs the per-face
  // camera and identity, initialised as the Tracker does (u = 0, f = 1.2 × the larger image side).
  const bool dde = !use_fixed && reg.model().kind == ShapeKind::kDde;
  std::optional<FaceModel> face_model;
  std::optional<DdeSpace> dde_space;
  if (dde) {
    auto m = FaceModel::load(args.get("face-model", default_face_model_path()));
    if (!m) {
      std::cerr << "facet-eval: " << m.error().to_string() << "\n";
      return 1;
    }
    face_model.emplace(std::move(*m));
    dde_space.emplace(*face_model);
    if (dde_space->dim() != reg.model().dim) {
      std::cerr << "facet-eval: DDE model dim " << reg.model().dim << " != " << dde_space->dim() << "\n";
      return 1;
    }
  }
  // The tracking cascade for the passes after the first (as the Tracker's tracked frames).
  std::optional<Cascade> track;
  if (args.has("track-model")) {
    auto t = load_cascade(args.get("track-model"), use_fixed, qo);
    if (!t) {
      std::cerr << "facet-eval: --track-model: " << t.error().to_string() << "\n";
      return 1;
    }
    track.emplace(std::move(*t));
  }
  const int passes = int(args.integer("passes", track ? 2 : 1, 1, 10));
  const BoxToShape& box_to_shape = use_fixed ? fixed.model().box_to_shape : reg.model().box_to_shape;
  const BoxToShape& landmark_box_to_box = use_fixed ? fixed.model().landmark_box_to_box : reg.model().landmark_box_to_box;
  const std::vector<float>& mean_shape = use_fixed ? fixed.model().mean_shape : reg.model().mean_shape;
  auto set = train::load_face_set(dir, true);
  if (!set) {
    std::cerr << "facet-eval: " << set.error().to_string() << "\n";
    return 1;
  }
  auto det = FaceDetector::create();
  if (!det) {
    std::cerr << "facet-eval: " << det.error().to_string() << "\n";
    return 1;
  }
  const bool with_dlib = args.get("compare") == "dlib";
  if (args.has("compare") && !with_dlib) {
    std::cerr << "facet-eval: --compare takes only 'dlib'\n";
    return 2;
  }
  if (args.has("dlib-predictions") && !with_dlib) {
    std::cerr << "facet-eval: --dlib-predictions needs --compare dlib\n";
    return 2;
  }
  tools::DlibReference dlib;
  if (with_dlib) {
    std::string err;
    if (!dlib.load(args.get("dlib-model", "/usr/share/dlib/shape_predictor_68_face_landmarks.dat"), err)) {
      std::cerr << "facet-eval: " << err << "\n";
      return 1;
    }
  }
  LandmarkSpace space;
  RegressorWorkspace ws;
  if (use_fixed) ws.prepare(fixed.model(), inits);
  else ws.prepare(reg.model(), inits);
  RegressorWorkspace track_ws;
  if (track) track->prepare(track_ws, 1);
  const size_t n = set->names.size();
  std::vector<std::vector<float>> preds(n), dlib_preds(n);
  std::vector<double> nme(n), dlib_nme(n);
  std::vector<int> detected_flag(n), dlib_detected(n);
  int detected = 0, dlib_found = 0;
  double regress_us = 0;
  for (size_t i = 0; i < n; ++i) {
    cv::Mat grey;
    cv::cvtColor(set->images[i], grey, cv::COLOR_BGR2GRAY);
    const hal::LumaView view{grey.data, grey.cols, grey.rows, int(grey.step)};
    const auto& truth = set->landmarks[i];
    FaceBox box;
    std::optional<FaceBox> found;
    if (init == "detector") found = train::detect_face_for(*det, view, truth);
    if (found) {
      box = *found;
      ++detected;
      detected_flag[i] = 1;
    } else {
      const FaceBox l = train::landmark_bbox(truth);
      box_from_landmark_box(landmark_box_to_box, l.x, l.y, l.w, l.h, box.x, box.y, box.w, box.h);
    }
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<float> start(2 * kNumLandmarks), out(2 * kNumLandmarks);
    initial_landmarks(box_to_shape, mean_shape, box.x, box.y, box.w, box.h, start);
    if (dde) {
      // One start: run_median's per-coordinate median is defined for landmark states only.
      PinholeCamera cam;
      cam.width = grey.cols;
      cam.height = grey.rows;
      cam.focal_px = 1.2 * std::max(grey.cols, grey.rows);
      std::vector<float> state = dde_space->initial_state(start, cam, Eigen::VectorXd::Zero(face_model->num_identity()));
      reg.run(view, *dde_space, state, ws);
      dde_space->landmarks(state, out);
    } else {
      for (int pass = 0; pass < passes; ++pass) {
        // Later passes: one start from the previous result, stages [pass_first, T), the tracking
        // cascade when given.
        const bool later = pass > 0;
        if (later) start = out;
        const int starts = later ? 1 : inits, first = later ? pass_first : 0;
        RegressorWorkspace& w = track && later ? track_ws : ws;
        auto cascade = [&](std::span<const float> st, std::span<float> o) {
          if (track && later) track->run_median(view, st, starts, o, w, first);
          else if (use_fixed) fixed.run_median(view, st, starts, o, w, first);
          else reg.run_median(view, space, st, starts, o, w, first);
        };
        if (mirror) run_mirror_averaged(view, start, out, w, cascade);
        else cascade(start, out);
      }
    }
    regress_us += std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    preds[i] = out;
    nme[i] = train::nme_percent(truth, out);
    if (with_dlib) {
      bool hit = false;
      const cv::Rect2f b = dlib.box_for(set->images[i], truth, hit);
      dlib_found += hit;
      dlib_detected[i] = hit;
      dlib_preds[i] = dlib.predict(set->images[i], b);
      dlib_nme[i] = train::nme_percent(truth, dlib_preds[i]);
    }
    if ((i + 1) % 20 == 0 || i + 1 == n) std::fprintf(stderr, "\rfacet-eval: %zu/%zu faces", i + 1, n);
  }
  std::fprintf(stderr, "\nfacet-eval: regressor %.0f us per face (%d initialisation%s%s), model %s (%s)\n",
               regress_us / double(n), dde ? 1 : inits, !dde && inits > 1 ? "s" : "", !dde && mirror ? ", mirrored" : "",
               model_path.c_str(),
               use_fixed ? "fixed-point" : dde ? "float, DDE" : "float");
  for (const auto& [option, points] : {std::pair{"predictions", &preds}, std::pair{"dlib-predictions", &dlib_preds}}) {
    if (!args.has(option)) continue;
    if (auto ok = train::write_predictions(args.get(option), *set, *points); !ok) {
      std::cerr << "facet-eval: " << ok.error().to_string() << "\n";
      return 1;
    }
  }
  if (const std::string pf = args.get("per-face"); !pf.empty()) {
    std::ofstream f(pf);
    f << "name\tfacet_nme\tdetected" << (with_dlib ? "\tdlib_nme\tdlib_detected" : "") << "\n";
    for (size_t i = 0; i < n; ++i) {
      f << set->names[i] << '\t' << nme[i] << '\t' << detected_flag[i];
      if (with_dlib) f << '\t' << dlib_nme[i] << '\t' << dlib_detected[i];
      f << '\n';
    }
    if (!f) {
      std::cerr << "facet-eval: cannot write " << pf << "\n";
      return 1;
    }
  }
  if (args.has("plot")) {
    std::vector<tools::CedCurve> curves;
    char label[96];
    const Summary fs = summarise(nme);
    std::snprintf(label, sizeof label, "facet  mean %.2f%%  median %.2f%%", fs.mean, fs.median);
    curves.push_back({label, nme});
    if (with_dlib) {
      const Summary ds = summarise(dlib_nme);
      std::snprintf(label, sizeof label, "dlib   mean %.2f%%  median %.2f%%", ds.mean, ds.median);
      curves.push_back({label, dlib_nme});
    }
    std::string err;
    if (!tools::write_ced_plot(args.get("plot"), curves, 10.0, "CED on " + dir + " (" + std::to_string(n) + " faces)", err)) {
      std::cerr << "facet-eval: " << err << "\n";
      return 1;
    }
  }
  if (args.has("groups")) {
    std::printf("groups %s\n", train::describe(train::group_errors(set->landmarks, preds)).c_str());
    if (with_dlib) std::printf("dlib_groups %s\n", train::describe(train::group_errors(set->landmarks, dlib_preds)).c_str());
  }
  if (args.has("yaw-bins")) {
    auto fits = read_fits(args.get("yaw-bins"));
    if (!fits) {
      std::cerr << "facet-eval: " << fits.error().to_string() << "\n";
      return 1;
    }
    std::map<std::string, double> yaw;
    for (const FitRecord& r : *fits) yaw[r.name] = std::fabs(euler_deg_from_rotation(r.shape.rotation).x());
    std::vector<double> bins[3];
    size_t missing = 0;
    for (size_t i = 0; i < n; ++i) {
      auto it = yaw.find(set->names[i]);
      if (it == yaw.end()) { ++missing; continue; }
      bins[it->second < 15 ? 0 : it->second <= 30 ? 1 : 2].push_back(nme[i]);
    }
    const char* names[3] = {"lt15", "15to30", "gt30"};
    std::printf("yaw_bins");
    for (int b = 0; b < 3; ++b) {
      const Summary s = summarise(bins[b]);
      std::printf(" %s_NME=%.2f%% %s_n=%zu", names[b], s.mean, names[b], s.n);
    }
    std::printf(" missing=%zu\n", missing);
  }
  if (with_dlib) print_summary("dlib ", summarise(dlib_nme), dlib_found);
  print_summary("", summarise(nme), detected);
  return 0;
}

}  // namespace

int main(int argc, char** argv) try {
  const std::string sub = argc > 1 ? argv[1] : "";
  std::vector<std::string> flags = {"help"}, options;
  if (sub == "images") {
    flags.insert(flags.end(), {"float", "fixed", "no-mirror", "groups"});
    options = {"init", "inits", "track-model", "passes", "pass-first-stage", "compare", "dlib-model", "predictions",
               "dlib-predictions", "per-face", "plot", "model", "face-model", "rank", "yaw-bins"};
  } else if (sub == "video" || sub == "synthetic") {
    flags.insert(flags.end(), tools::kEvaluationTrackerFlags.begin(), tools::kEvaluationTrackerFlags.end());
    options = tools::kEvaluationTrackerOptions;
    if (sub == "video") {
      options.insert(options.end(), {"frames", "weights", "overlay", "dlib-model"});
    } else {
      flags.push_back("raw");
      options.insert(options.end(), {"data", "faces", "face", "render", "segment", "focal", "yaw", "pitch", "roll",
                                     "frames-dir", "video", "per-frame", "landmarks"});
    }
  }
  hal::Args args(argc, argv, flags, options);
  if (args.positional.empty()) {
    std::cout << kHelp;
    return args.has("help") ? 0 : 2;
  }
  if (args.positional[0] == "images") {
    if (args.has("help")) {
      std::cout << kHelp;
      return 0;
    }
    return run_images(args);
  }
  if (args.positional[0] == "video") return tools::run_video(args);
  if (args.positional[0] == "synthetic") return tools::run_synthetic(args);
  std::cerr << "facet-eval: unknown subcommand '" << args.positional[0] << "' (images, video, synthetic)\n";
  return 2;
} catch (const std::exception& e) {
  std::cerr << "facet-eval: " << e.what() << "\n";
  return 2;
}
