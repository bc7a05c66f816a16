// facet-train: trains the cascaded fern regressor on a face folder (landmarks.tsv + images/).
//   facet-train --data ../shared/data/faces-300w/train --out tracker/models/landmarks_reference.model
//   facet-train quantize --in tracker/models/landmarks_reference.model --out tracker/models/landmarks_detect.qmodel [--rank R]
// Progress (stage, fern, ETA) on stderr; the summary last on stdout as one key=value line.
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <opencv2/imgproc.hpp>

#include "facet/hal/args.h"
#include "model/dde_space.h"
#include "facet/tracker/face_detector.h"
#include "model/fits_file.h"
#include "train/quantize.h"
#include "facet/tracker/regressor.h"
#include "train/face_set.h"
#include "train/pairs.h"
#include "train/trainer.h"

using namespace facet;
using namespace facet::tracker;

namespace {

constexpr const char* kHelp = R"(usage: facet-train --data DIR --out MODEL [options]
       facet-train quantize --in MODEL --out QMODEL [--rank R]
Trains the cascaded fern regressor on DIR (landmarks.tsv + images/).
  --data DIR        training faces (e.g. ../shared/data/faces-300w/train)
  --out MODEL       model file to write
  --space S         landmarks (ESR: regress the 68 points, default) or dde (regress P = (R, t, e, D);
                    needs --fits)
  --fits FILE       per-face model fits of DIR (facet-model fit), the DDE ground truth
  --face-model F    face model of the fits (default: the shipped tracker/models/face.fmodel)
  --dde-p-box P     dde pairs: share of guesses from the detector box (0.4), the rest perturb the truth
  --dde-p-identity P  dde pairs: share with another face's (or zero) identity (0.5)
  --stages T        cascade stages (10)          --ferns K   ferns per stage (500)
  --depth F         tests per fern (5)           --points P  shape-indexed points per stage (400)
  --beta B          bin shrinkage (1000)         --oversample N  pairs per image (10)
  --seed S          random seed (1)              --threads N  worker threads (2)
  --p-tracking P     share of tracking pairs (start = the truth, jittered) (0.2)
  --track-shape-mix M  tracking pairs start at the truth moved towards another face's shape by
                    U[0, M] (0)
  --track-jitter S  tracking pairs' similarity jitter: sigma of log scale, rotation (rad) and
                    translation (face widths) (0.03)
  --locality L      pixel-pair locality prior: correlation x exp(-distance/L), distance in mean-shape
                    units (face ~3 wide); 0 = none (0)
  --point-radius R[:R2]  draw each stage's points around the landmarks, within R times the mean
                    shape's outer-eye-corner distance at the first stage, going linearly to R2 at the
                    last (coarse to fine); default: uniform in the mean shape's padded box
  --learning-rate V  each fern's bin outputs are scaled by V in (0, 1] (boosting shrinkage; 1)
  --best-threshold  each test's threshold is the least-squares best split of the fern's residual
                    projection (default: a random quantile in [0.2, 0.8], as ESR)
  --split-margin M  with --best-threshold, at least this share of samples on each side (0.1)
  --limit N         use only the first N faces (quick runs)
  --extra-data DIR  more training faces in the same format, e.g. the profiled views of facet-profile
                    (build/profiled/train); extra columns after y67 are ignored
  --extra-oversample N  pairs per image of --extra-data (default: --oversample)
  --starts FILE     given starts for the --data faces: 68 points per face in the landmarks.tsv
                    layout (e.g. the out-of-fold predictions of another cascade, facet-eval images
                    --predictions); every face needs one, mirrored copies get the mirrored start
  --p-start P       with --starts: share of each face's pairs that start at its given start (1)
  --start-jitter S  with --starts: similarity jitter of those starts, as --track-jitter (0.02)
  --no-mirror       do not add mirrored faces
  --help            this text
Deterministic for a given seed and thread count.
quantize: the float model -> the fixed-point firmware model (tracker/bench/train/quantize.h):
  --rank R          basis vectors per stage for the bin outputs (32)
)";

int run_quantize(const hal::Args& args) {
  const std::string in = args.get("in"), out = args.get("out");
  if (in.empty() || out.empty()) {
    std::cerr << "facet-train quantize: --in and --out are required (see --help)\n";
    return 2;
  }
  auto model = load_regressor(in);
  if (!model) {
    std::cerr << "facet-train: " << model.error().to_string() << "\n";
    return 1;
  }
  QuantizeOptions qo;
  qo.rank = int(args.integer("rank", 32, 1, 136));
  QuantizeReport rep;
  auto q = quantize(*model, qo, &rep);
  if (!q) {
    std::cerr << "facet-train: " << q.error().to_string() << "\n";
    return 1;
  }
  if (auto ok = save_fixed_regressor(*q, out); !ok) {
    std::cerr << "facet-train: " << ok.error().to_string() << "\n";
    return 1;
  }
  const double in_mb = double(serialize(*model).size()) / 1e6, out_mb = double(serialize(*q).size()) / 1e6;
  std::printf("model=%s rank=%d float_mb=%.2f fixed_mb=%.2f energy_kept=%.6f rms_bin_error=%.3g max_bin_error=%.3g "
              "max_weight_error_lsb=%d\n",
              out.c_str(), q->rank, in_mb, out_mb, rep.energy_kept, rep.rms_bin_error, rep.max_bin_error,
              rep.max_weight_error);
  return 0;
}

std::string fmt_time(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%d:%02d", int(s) / 60, int(s) % 60);
  return b;
}

// The training and pair options from the command line; throws std::runtime_error naming the
// option for a malformed or out-of-range value.
void read_train_options(const hal::Args& args, train::TrainOptions& topt, train::PairOptions& popt) {
  topt.stages = int(args.integer("stages", 10, 1, 100));
  topt.ferns = int(args.integer("ferns", 500, 1, 100000));
  topt.depth = int(args.integer("depth", 5, 1, 16));
  topt.points = int(args.integer("points", 400, 2, 65535));
  topt.beta = float(args.number("beta", 1000, 0, 1e12));
  topt.locality = float(args.number("locality", 0, 0, 1e6));
  if (args.has("point-radius")) {
    const std::string v = args.get("point-radius");
    char* end = nullptr;
    topt.point_radius_first = std::strtof(v.c_str(), &end);
    const bool two = *end == ':';
    if (two) topt.point_radius_last = std::strtof(end + 1, &end);  // else 0: the same at every stage
    if (*end != '\0' || !(topt.point_radius_first > 0 && topt.point_radius_first <= 2) ||
        (two && !(topt.point_radius_last > 0 && topt.point_radius_last <= 2))) {
      throw std::runtime_error("--point-radius '" + v + "': want R or R:R2, each in (0, 2]");
    }
  }
  topt.learning_rate = float(args.number("learning-rate", 1, 1e-6, 1));
  topt.best_threshold = args.has("best-threshold");
  topt.split_margin = float(args.number("split-margin", 0.1, 0, 0.4999));
  topt.seed = uint64_t(args.integer("seed", 1, 0, LLONG_MAX));
  topt.threads = int(args.integer("threads", 2, 1, 256));
  popt.oversample = int(args.integer("oversample", 10, 1, 10000));
  popt.p_tracking = float(args.number("p-tracking", 0.2, 0, 1));
  popt.track_shape_mix = float(args.number("track-shape-mix", 0, 0, 1));
  popt.track_jitter = float(args.number("track-jitter", 0.03, 0, 0.5));
  popt.seed = topt.seed * 7919 + 17;
}

}  // namespace

int main(int argc, char** argv) try {
  hal::Args args(argc, argv, {"help", "no-mirror", "best-threshold"},
                   {"beta", "data", "dde-p-box", "dde-p-identity", "depth", "extra-data", "extra-oversample",
                    "face-model", "ferns", "fits", "in", "learning-rate", "limit", "locality", "out", "oversample",
                    "p-start", "p-tracking", "point-radius", "points", "rank", "seed", "space", "split-margin",
                    "stages", "start-jitter", "starts", "threads", "track-jitter", "track-shape-mix"});
  if (args.has("help")) {
    std::cout << kHelp;
    return 0;
  }
  if (!args.positional.empty() && args.positional[0] == "quantize") return run_quantize(args);
  const std::string data = args.get("data"), out = args.get("out");
  if (data.empty() || out.empty()) {
    std::cerr << "facet-train: --data and --out are required (see --help)\n";
    return 2;
  }
  train::TrainOptions topt;
  train::PairOptions popt;
  read_train_options(args, topt, popt);
  const std::string space_name = args.get("space", "landmarks");
  if (space_name != "landmarks" && space_name != "dde") {
    std::cerr << "facet-train: --space must be landmarks or dde\n";
    return 2;
  }
  const bool dde = space_name == "dde";
  if (dde && (args.get("fits").empty() || !args.get("extra-data").empty())) {
    std::cerr << "facet-train: --space dde needs --fits and does not take --extra-data\n";
    return 2;
  }
  const auto t0 = std::chrono::steady_clock::now();

  auto set = train::load_face_set(data, true);
  if (!set) {
    std::cerr << "facet-train: " << set.error().to_string() << "\n";
    return 1;
  }
  size_t n = set->names.size();
  if (args.has("limit")) n = std::min(n, size_t(args.integer("limit", (long long)n, 1, LLONG_MAX)));
  const bool mirror = !args.has("no-mirror");
  std::cerr << "facet-train: " << n << " faces from " << data << (mirror ? " + mirrored copies" : "") << "\n";
  // Extra faces (profiled views) follow the originals; they get their own pair count.
  size_t n_extra = 0;
  const int extra_oversample = int(args.integer("extra-oversample", popt.oversample, 0, 10000));
  if (const std::string extra = args.get("extra-data"); !extra.empty()) {
    auto more = train::load_face_set(extra, true);
    if (!more) {
      std::cerr << "facet-train: " << more.error().to_string() << "\n";
      return 1;
    }
    n_extra = more->names.size();
    set->images.resize(n);
    set->landmarks.resize(n);
    set->images.insert(set->images.end(), more->images.begin(), more->images.end());
    set->landmarks.insert(set->landmarks.end(), more->landmarks.begin(), more->landmarks.end());
    std::cerr << "facet-train: + " << n_extra << " extra faces from " << extra << " (" << extra_oversample
              << " pairs per image)\n";
  }
  const size_t n_orig = n;
  n += n_extra;

  // Grey images: originals, mirrors, then the blurred copy of each (index + count); detector boxes.
  auto det = FaceDetector::create();
  if (!det) {
    std::cerr << "facet-train: " << det.error().to_string() << "\n";
    return 1;
  }
  set->images.resize(n);
  set->landmarks.resize(n);
  train::TrainingImages ti;
  if (auto ok = train::prepare_training_images(set->images, set->landmarks, mirror, *det, ti); !ok) {
    std::cerr << "facet-train: " << ok.error().to_string() << "\n";
    return 1;
  }
  const std::vector<cv::Mat>& grey = ti.grey;
  const std::vector<std::vector<float>>& truth = ti.truth;
  const size_t images = ti.count();  // originals and mirrors (the blurred copies follow)
  // DDE: every image's fitted state (the fit of its name; mirrored images get the mirrored fit).
  std::optional<FaceModel> face_model;
  std::optional<DdeSpace> dde_space;
  std::vector<std::vector<float>> states;
  if (dde) {
    auto m = FaceModel::load(args.get("face-model", default_face_model_path()));
    if (!m) {
      std::cerr << "facet-train: " << m.error().to_string() << "\n";
      return 1;
    }
    face_model.emplace(std::move(*m));
    dde_space.emplace(*face_model);
    auto fits = read_fits(args.get("fits"));
    if (!fits) {
      std::cerr << "facet-train: " << fits.error().to_string() << "\n";
      return 1;
    }
    std::map<std::string, const FitRecord*> by_name;
    for (const FitRecord& r : *fits) by_name[r.name] = &r;
    double worst = 0;
    for (size_t i = 0; i < n; ++i) {
      auto it = by_name.find(set->names[i]);
      if (it == by_name.end()) {
        std::cerr << "facet-train: no fit for face " << set->names[i] << " in " << args.get("fits") << "\n";
        return 1;
      }
      PinholeCamera cam = it->second->camera;
      cam.width = grey[i].cols;
      cam.height = grey[i].rows;
      std::vector<float> st = dde_space->pack(it->second->shape, cam, it->second->identity);
      std::vector<float> lm(2 * kNumLandmarks);
      dde_space->landmarks(st, lm);
      worst = std::max(worst, train::nme_percent(truth[i], lm));
      dde_space->fit_displacement(st, truth[i]);
      states.push_back(std::move(st));
    }
    if (mirror)
      for (size_t i = 0; i < n; ++i) states.push_back(mirror_state(*dde_space, states[i], truth[n + i]));
    std::fprintf(stderr, "facet-train: %zu fitted states (%zu mirrored); worst stored-fit landmark NME %.3f%% "
                 "(D then recomputed against the annotation)\n", states.size(), mirror ? n : size_t(0), worst);
  }
  const std::vector<hal::LumaView>& views = ti.views;
  const std::vector<float>& mean = ti.mean;
  const train::BoxStats& st = ti.stats;
  const std::vector<FaceBox>& boxes = ti.boxes;
  const int detected = ti.detected;
  std::fprintf(stderr,
               "facet-train: detector %s found %d of %zu crops; box->shape scale %.4f dx %.4f dy %.4f "
               "(sigma log-scale %.4f dx %.4f dy %.4f rot %.4f rad); landmark box->box scale %.4f dx %.4f dy %.4f\n",
               det->cascade_path().c_str(), detected, images, st.box_to_shape.scale, st.box_to_shape.dx,
               st.box_to_shape.dy, st.sigma_log_scale, st.sigma_dx, st.sigma_dy, st.sigma_rot,
               st.landmark_box_to_box.scale, st.landmark_box_to_box.dx, st.landmark_box_to_box.dy);

  if (const std::string starts = args.get("starts"); !starts.empty()) {
    if (dde) {
      std::cerr << "facet-train: --starts is for the landmark space only\n";
      return 2;
    }
    auto given = train::read_landmarks_file(starts);
    if (!given) {
      std::cerr << "facet-train: --starts: " << given.error().to_string() << "\n";
      return 1;
    }
    std::map<std::string, const std::vector<float>*> by_name;
    for (size_t i = 0; i < given->names.size(); ++i) by_name[given->names[i]] = &given->landmarks[i];
    popt.given_start.assign(images, {});
    for (size_t i = 0; i < n_orig; ++i) {
      auto it = by_name.find(set->names[i]);
      if (it == by_name.end()) {
        std::cerr << "facet-train: --starts: no start for face " << set->names[i] << " in " << starts << "\n";
        return 1;
      }
      popt.given_start[i] = *it->second;
      if (mirror) {
        popt.given_start[n + i].resize(2 * kNumLandmarks);
        mirror_landmarks(popt.given_start[i], grey[i].cols, popt.given_start[n + i]);
      }
    }
    popt.p_given = float(args.number("p-start", 1, 0, 1));
    popt.given_jitter = float(args.number("start-jitter", 0.02, 0, 0.5));
  }
  if (n_extra > 0) {
    popt.per_image_oversample.assign(images, popt.oversample);
    for (size_t i = 0; i < images; ++i)
      if (i % n >= n_orig) popt.per_image_oversample[i] = extra_oversample;
  }
  std::vector<train::TrainSample> samples;
  train::DdePairOptions dopt;
  dopt.p_box = float(args.number("dde-p-box", dopt.p_box, 0, 1));
  dopt.p_identity = float(args.number("dde-p-identity", dopt.p_identity, 0, 1));
  if (dde) {
    samples = train::dde_pairs(*dde_space, states, truth, boxes, mean, st, popt, dopt);
    std::cerr << "facet-train: " << samples.size() << " " << train::describe(dopt) << "; " << popt.oversample
              << " per image, detector-case jitter " << popt.spread << "x the measured sigma; "
              << train::describe_photometric(popt) << "\n";
  } else {
    samples = train::landmark_pairs(truth, boxes, mean, st, popt);
    std::cerr << "facet-train: " << samples.size() << " " << train::describe(popt) << "\n";
  }
  std::fprintf(stderr,
               "facet-train: T=%d K=%d F=%d P=%d points=%s beta=%g locality=%g learning_rate=%g thresholds=%s "
               "seed=%llu threads=%d\n",
               topt.stages, topt.ferns, topt.depth, topt.points,
               topt.point_radius_first > 0 ? ("around the landmarks, radius " + std::to_string(topt.point_radius_first) +
                                              " to " + std::to_string(topt.point_radius_last > 0 ? topt.point_radius_last
                                                                                                 : topt.point_radius_first) +
                                              " eye distances")
                                                 .c_str()
                                           : "uniform in the padded box",
               double(topt.beta), double(topt.locality),
               double(topt.learning_rate),
               topt.best_threshold ? ("best split, margin " + std::to_string(topt.split_margin)).c_str()
                                   : "random quantile",
               (unsigned long long)topt.seed, topt.threads);

  LandmarkSpace landmark_space;
  const ShapeSpace& space = dde ? static_cast<const ShapeSpace&>(*dde_space) : landmark_space;
  std::vector<float> scale(size_t(space.dim()), 1.f);
  if (dde) {
    // Measured on every 4th fitted state (the effect varies little between faces).
    std::vector<std::vector<float>> probe_states;
    for (size_t i = 0; i < states.size(); i += 4) probe_states.push_back(states[i]);
    scale = dde_output_scale(*dde_space, probe_states, mean);
    auto range = [&](int a, int b) {
      float lo = 1e30f, hi = 0;
      for (int j = a; j < b; ++j) lo = std::min(lo, scale[size_t(j)]), hi = std::max(hi, scale[size_t(j)]);
      char buf[64];
      std::snprintf(buf, sizeof buf, "[%.4g, %.4g]", double(lo), double(hi));
      return std::string(buf);
    };
    std::cerr << "facet-train: output scales (1 / landmark effect in mean-shape units, over " << probe_states.size()
              << " fits): rotation " << range(0, 3) << " rad, translation xy " << range(3, 5) << ", depth "
              << range(5, 6) << ", e " << range(DdeSpace::kExpression, DdeSpace::kDisplacement) << ", D "
              << range(DdeSpace::kDisplacement, DdeSpace::kDim) << "\n";
  }
  const auto tt = std::chrono::steady_clock::now();
  auto last = tt;
  const int total = topt.stages * topt.ferns;
  auto progress = [&](int stage, int fern) {
    const auto now = std::chrono::steady_clock::now();
    const int done = stage * topt.ferns + fern + 1;
    if (done != total && now - last < std::chrono::milliseconds(500)) return;
    last = now;
    const double el = std::chrono::duration<double>(now - tt).count();
    const double eta = el / done * (total - done);
    const int w = 30, fill = int(double(w) * done / total);
    std::fprintf(stderr, "\r[%s%s] stage %d/%d fern %d/%d elapsed %s ETA %s ", std::string(size_t(fill), '#').c_str(),
                 std::string(size_t(w - fill), '.').c_str(), stage + 1, topt.stages, fern + 1, topt.ferns,
                 fmt_time(el).c_str(), fmt_time(eta).c_str());
    if (done == total) std::fprintf(stderr, "\n");
  };
  std::vector<train::StageReport> report;
  auto model = train::train_regressor(views, samples, space, mean, scale, topt, &report, progress);
  if (!model) {
    std::cerr << "facet-train: " << model.error().to_string() << "\n";
    return 1;
  }
  model->kind = dde ? ShapeKind::kDde : ShapeKind::kLandmarks2d;
  model->box_to_shape = st.box_to_shape;
  model->landmark_box_to_box = st.landmark_box_to_box;
  for (size_t t = 0; t < report.size(); ++t)
    std::fprintf(stderr, "facet-train: stage %zu residual %.5f -> %.5f (mean-shape units, RMS per component)\n",
                 t + 1, report[t].residual_before, report[t].residual_after);
  // Training-set error of the cascade output (pairs, in % of the outer-eye distance).
  double nme = 0;
  {
    std::vector<float> lt(2 * kNumLandmarks), lc(2 * kNumLandmarks);
    for (const auto& s : samples) {
      space.landmarks(s.truth, lt);
      space.landmarks(s.current, lc);
      nme += train::nme_percent(lt, lc);
    }
  }
  nme /= double(samples.size());
  if (auto ok = save_regressor(*model, out); !ok) {
    std::cerr << "facet-train: " << ok.error().to_string() << "\n";
    return 1;
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double mb = double(std::filesystem::file_size(out)) / 1e6;
  std::printf("model=%s space=%s faces=%zu extra_faces=%zu images=%zu pairs=%zu detected=%d stages=%d ferns=%d depth=%d points=%d "
              "train_nme=%.2f%% seconds=%.0f model_mb=%.1f\n",
              out.c_str(), space_name.c_str(), n_orig, n_extra, images, samples.size(), detected, topt.stages, topt.ferns, topt.depth, topt.points,
              nme, secs, mb);
  return 0;
} catch (const std::exception& e) {
  std::cerr << "facet-train: " << e.what() << "\n";
  return 2;
}
