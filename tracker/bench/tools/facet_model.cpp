// facet-model: builds the face model from ICT-FaceKit, calibrates it on annotated faces, and fits
// annotated faces to DDE ground truth (.fits). See --help.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <thread>
#include <string>
#include <vector>

#include "model/calibration.h"
#include "facet/hal/args.h"
#include "facet/hal/data.h"
#include "facet/tracker/face_model.h"
#include "model/fits_file.h"
#include "facet/tracker/fitter.h"
#include "facet/tracker/byte_io.h"
#include "facet/tracker/fmodel_format.h"
#include "facet/tracker/tracker.h"
#include "model/ict_converter.h"

using namespace facet;
using namespace facet::tracker;

namespace {

constexpr const char* kHelp = R"(usage: facet-model COMMAND [options]

commands:
  build --ict DIR --out FILE [--identity-modes K]
      Convert ICT-FaceKit (DIR holds FaceXModel/) into a .fmodel (Δ = 0, default contour fractions).
  calibrate --model FILE --data DIR --out FILE [--stride 4] [--threads N]
      Learn the landmark offsets Δ and contour fractions on every stride-th face of DIR/landmarks.tsv
      and write the calibrated model. The committed tracker/models/face.fmodel is
        facet-model build --ict ../shared/data/ict-facekit --out tracker/models/face.fmodel
        facet-model calibrate --model tracker/models/face.fmodel --data ../shared/data/faces-300w/train \
                              --out tracker/models/face.fmodel
  fit --data DIR --out FILE [--model FILE] [--debug-dir DIR] [--threads N] [--focal PX]
      [--lambda-identity X] [--lambda-expression X] [--limit N]
      Fit every face of DIR/landmarks.tsv (each image its own subject) and write a .fits file.
      Summary, last line on stdout: fit median=<m>% p95=<p>% converged=<c>% n=<n>
      (NME of the 3D part, D = 0, outer-eye normalised, pose-rule contour).
  info [--model FILE]
      Print the model's counts and size.

--model defaults to the shipped face.fmodel (in share/facet/models beside the tool).
)";

using hal::Args;

struct Face {
  std::string name;
  Landmarks2d points;
};

Result<std::vector<Face>> read_landmarks(const std::string& dir) {
  const std::string path = dir + "/landmarks.tsv";
  std::ifstream f(path);
  if (!f) return fail(ENOENT, "cannot open '" + path + "'");
  std::string line;
  std::getline(f, line);  // header
  std::vector<Face> out;
  int ln = 1;
  while (std::getline(f, line)) {
    ++ln;
    if (line.empty()) continue;
    std::stringstream ss(line);
    std::string name, source, orig, scale;
    std::getline(ss, name, '\t');
    std::getline(ss, source, '\t');
    std::getline(ss, orig, '\t');
    std::getline(ss, scale, '\t');
    Face face;
    face.name = name;
    for (int k = 0; k < kNumLandmarks; ++k)
      for (int c = 0; c < 2; ++c) {
        std::string tok;
        if (!std::getline(ss, tok, '\t')) return fail(EINVAL, path + ":" + std::to_string(ln) + ": fewer than 136 numbers");
        face.points(c, k) = std::strtod(tok.c_str(), nullptr);
      }
    out.push_back(std::move(face));
  }
  if (out.empty()) return fail(EINVAL, path + ": no faces");
  return out;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double x = p * double(v.size() - 1);
  const size_t i = size_t(x);
  const double w = x - double(i);
  return i + 1 < v.size() ? (1 - w) * v[i] + w * v[i + 1] : v[i];
}

int threads_of(const Args& a) {
  const int hw = int(std::max(1u, std::thread::hardware_concurrency()));
  return int(a.integer("threads", hw, 1, 256));
}

int cmd_build(const Args& a) {
  const std::string ict = a.get("ict"), out = a.get("out");
  if (ict.empty() || out.empty()) { std::fprintf(stderr, "build: --ict and --out are required\n"); return 2; }
  IctBuildOptions opt;
  opt.num_identity = int(a.integer("identity-modes", 50, 1, 1000));
  IctBuildStats stats;
  std::fprintf(stderr, "build: reading %s\n", ict.c_str());
  auto m = build_from_ict(ict, opt, &stats);
  if (!m) { std::fprintf(stderr, "build: %s\n", m.error().to_string().c_str()); return 1; }
  const auto bytes = FmodelCodec::serialize(*m);
  if (auto w = io::write_file(bytes, out, "facet-model"); !w) { std::fprintf(stderr, "build: %s\n", w.error().to_string().c_str()); return 1; }
  std::fprintf(stderr, "build: %d vertices, %d triangles (%d polygons of dropped parts), %zu expression deltas\n",
               stats.vertices, stats.triangles, stats.dropped_polygons, stats.expression_nonzeros);
  std::printf("build out=%s bytes=%zu crc32=%08x identity_modes=%d\n", out.c_str(), bytes.size(), crc32(bytes),
              m->num_identity());
  return 0;
}

std::vector<FitObservation> observations(const std::vector<Face>& faces, const PinholeCamera& cam) {
  std::vector<FitObservation> obs;
  for (const Face& f : faces) obs.push_back({f.points, cam});
  return obs;
}

int cmd_calibrate(const Args& a) {
  const std::string in = a.get("model"), data = a.get("data"), out = a.get("out");
  if (in.empty() || data.empty() || out.empty()) {
    std::fprintf(stderr, "calibrate: --model, --data and --out are required\n");
    return 2;
  }
  auto m = FaceModel::load(in);
  if (!m) { std::fprintf(stderr, "calibrate: %s\n", m.error().to_string().c_str()); return 1; }
  auto faces = read_landmarks(data);
  if (!faces) { std::fprintf(stderr, "calibrate: %s\n", faces.error().to_string().c_str()); return 1; }
  const int stride = int(a.integer("stride", 4, 1, 1000000));
  std::vector<Face> subset;
  for (size_t i = 0; i < faces->size(); i += size_t(stride)) subset.push_back((*faces)[i]);
  // Start from Δ = 0 so that recalibrating an already calibrated model gives the same result.
  FmodelCodec::offsets(*m).setZero();
  CalibrationOptions opt;
  opt.threads = threads_of(a);
  auto st = calibrate(*m, observations(subset, PinholeCamera{}), opt,
                      [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); });
  if (!st) { std::fprintf(stderr, "calibrate: %s\n", st.error().to_string().c_str()); return 1; }
  const auto bytes = FmodelCodec::serialize(*m);
  if (auto w = io::write_file(bytes, out, "facet-model"); !w) { std::fprintf(stderr, "calibrate: %s\n", w.error().to_string().c_str()); return 1; }
  std::printf("calibrate faces=%zu nme_before=%.3f%% nme_after=%.3f%% offset_median_mm=%.3f offset_max_mm=%.3f bytes=%zu crc32=%08x\n",
              subset.size(), st->median_nme_before, st->median_nme_after, st->median_offset_mm, st->max_offset_mm,
              bytes.size(), crc32(bytes));
  return 0;
}

void draw_debug(const std::string& dir, const std::string& tag, const std::string& data, const Face& face,
                const Landmarks2d& fitted, double nme) {
  cv::Mat img = cv::imread(data + "/images/" + face.name + ".jpg", cv::IMREAD_COLOR);
  if (img.empty()) return;
  constexpr int kUp = 3;
  cv::resize(img, img, cv::Size(), kUp, kUp, cv::INTER_CUBIC);
  auto pt = [](const Eigen::Vector2d& p) { return cv::Point2d((p.x() + 0.5) * kUp - 0.5, (p.y() + 0.5) * kUp - 0.5); };
  for (int k = 0; k < kNumLandmarks; ++k) {
    cv::line(img, pt(face.points.col(k)), pt(fitted.col(k)), cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    cv::circle(img, pt(face.points.col(k)), 3, cv::Scalar(0, 255, 0), -1, cv::LINE_AA);   // annotation: green
    cv::circle(img, pt(fitted.col(k)), 3, cv::Scalar(0, 0, 255), -1, cv::LINE_AA);        // model: red
  }
  char text[128];
  std::snprintf(text, sizeof text, "%s NME %.2f%%", face.name.c_str(), nme);
  cv::putText(img, text, cv::Point(6, 20), cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 255, 255), 1, cv::LINE_AA);
  cv::imwrite(dir + "/" + tag + "_" + face.name + ".png", img);
}

int cmd_fit(const Args& a) {
  const std::string data = a.get("data"), out = a.get("out"), model_path = a.get("model", default_face_model_path());
  if (data.empty() || out.empty()) { std::fprintf(stderr, "fit: --data and --out are required\n"); return 2; }
  auto m = FaceModel::load(model_path);
  if (!m) { std::fprintf(stderr, "fit: %s\n", m.error().to_string().c_str()); return 1; }
  auto faces = read_landmarks(data);
  if (!faces) { std::fprintf(stderr, "fit: %s\n", faces.error().to_string().c_str()); return 1; }
  if (a.has("limit")) faces->resize(std::min(faces->size(), size_t(a.integer("limit", 0, 1, 1000000000))));
  PinholeCamera cam;
  cam.focal_px = a.number("focal", 1000, 1, 1e6);
  FitOptions fo;
  fo.lambda_identity = a.number("lambda-identity", 5, 0, 1e9);
  fo.lambda_expression = a.number("lambda-expression", 100, 0, 1e9);
  const int n = int(faces->size());
  std::vector<FitRecord> recs(static_cast<size_t>(n));
  const size_t nz = static_cast<size_t>(n);
  std::vector<double> secs(nz, 0), nme(nz, -1), slide(nz, 0);
  std::vector<Landmarks2d> fitted(nz);
  std::atomic<int> done{0}, failed{0};
  std::mutex mu;
  std::fprintf(stderr, "fit: %d faces, model %s (K=%d), f=%.0f px, lambda_u=%g lambda_e=%g, %d threads\n", n,
               model_path.c_str(), m->num_identity(), cam.focal_px, fo.lambda_identity, fo.lambda_expression, threads_of(a));
  parallel_for(n, threads_of(a), [&](int i) {
    const Face& face = (*faces)[size_t(i)];
    const auto t0 = std::chrono::steady_clock::now();
    auto r = fit_image(*m, FitObservation{face.points, cam}, fo);
    secs[size_t(i)] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!r) {
      ++failed;
      std::lock_guard<std::mutex> l(mu);
      std::fprintf(stderr, "fit: %s: %s\n", face.name.c_str(), r.error().to_string().c_str());
      return;
    }
    FitRecord& rec = recs[size_t(i)];
    rec.name = face.name;
    rec.camera = cam;
    rec.shape = r->images[0].shape;
    rec.identity = r->identity;
    rec.contour = r->images[0].contour;
    rec.nme_3d = float(r->images[0].nme_3d);
    rec.nme_sliding = float(r->images[0].nme_sliding);
    rec.converged = r->converged;
    rec.iterations = uint32_t(r->iterations);
    nme[size_t(i)] = r->images[0].nme_3d;
    slide[size_t(i)] = r->images[0].nme_sliding;
    fitted[size_t(i)] = face.points - rec.shape.displacement;
    const int d = ++done;
    if (d % 100 == 0 || d == n) {
      std::lock_guard<std::mutex> l(mu);
      std::fprintf(stderr, "fit: %d/%d\n", d, n);
    }
  });
  if (failed > 0) std::fprintf(stderr, "fit: %d faces failed\n", int(failed));
  std::vector<FitRecord> ok;
  std::vector<double> v3, vs, ue, esum, yaw;
  int conv = 0;
  double iters = 0, tsum = 0;
  for (int i = 0; i < n; ++i) {
    tsum += secs[size_t(i)];
    if (nme[size_t(i)] < 0) continue;
    const FitRecord& r = recs[size_t(i)];
    ok.push_back(r);
    v3.push_back(nme[size_t(i)]);
    vs.push_back(slide[size_t(i)]);
    ue.push_back(r.identity.squaredNorm());
    esum.push_back(r.shape.expression.sum());
    yaw.push_back(std::fabs(euler_deg_from_rotation(r.shape.rotation).x()));
    conv += r.converged;
    iters += r.iterations;
  }
  if (auto w = write_fits(out, ok); !w) { std::fprintf(stderr, "fit: %s\n", w.error().to_string().c_str()); return 1; }
  const std::string dbg = a.get("debug-dir");
  if (!dbg.empty() && !v3.empty()) {
    std::filesystem::create_directories(dbg);
    // A spread of the error distribution: best, quartiles, median, p95 and the worst face.
    std::vector<int> order;
    for (int i = 0; i < n; ++i)
      if (nme[size_t(i)] >= 0) order.push_back(i);
    std::sort(order.begin(), order.end(), [&](int x, int y) { return nme[size_t(x)] < nme[size_t(y)]; });
    for (double q : {0.0, 0.25, 0.5, 0.75, 0.95, 1.0}) {
      const int i = order[size_t(q * double(order.size() - 1))];
      char tag[16];
      std::snprintf(tag, sizeof tag, "q%03d", int(std::lround(q * 100)));
      draw_debug(dbg, tag, data, (*faces)[size_t(i)], fitted[size_t(i)], nme[size_t(i)]);
    }
    std::fprintf(stderr, "fit: debug images in %s (green annotation, red model)\n", dbg.c_str());
  }
  const double nok = double(std::max<size_t>(1, ok.size()));
  double me = 0;
  for (double x : esum) me += x;
  double mu2 = 0;
  for (double x : ue) mu2 += x;
  std::printf("fit_details out=%s faces=%d failed=%d nme3d_mean=%.3f%% sliding_median=%.3f%% sliding_p95=%.3f%% "
              "identity_energy_mean=%.2f identity_energy_per_mode=%.3f expr_sum_mean=%.3f expr_abs_mean=%.4f "
              "iterations_mean=%.1f ms_per_face=%.2f yaw_abs_median_deg=%.1f yaw_abs_max_deg=%.1f\n",
              out.c_str(), n, int(failed), [&] { double s = 0; for (double x : v3) s += x; return s / nok; }(),
              percentile(vs, 0.5), percentile(vs, 0.95), mu2 / nok, mu2 / nok / std::max(1, m->num_identity()),
              me / nok, me / nok / kNumIctExpressions, iters / nok, 1000.0 * tsum / std::max(1, n),
              percentile(yaw, 0.5), percentile(yaw, 1.0));
  std::printf("fit median=%.2f%% p95=%.2f%% converged=%.1f%% n=%zu\n", percentile(v3, 0.5), percentile(v3, 0.95),
              100.0 * conv / nok, ok.size());
  return failed > 0 ? 1 : 0;
}

int cmd_info(const Args& a) {
  const std::string path = a.get("model", default_face_model_path());
  auto m = FaceModel::load(path);
  if (!m) { std::fprintf(stderr, "info: %s\n", m.error().to_string().c_str()); return 1; }
  size_t nnz = 0;
  for (int j = 0; j < kNumIctExpressions; ++j) nnz += m->expression_vertices(j).size();
  std::printf("info model=%s bytes=%zu version=%u identity_modes=%d vertices=%d triangles=%d expression_deltas=%zu "
              "offset_max_mm=%.3f\n",
              path.c_str(), size_t(std::filesystem::file_size(path)), m->version(), m->num_identity(), m->num_vertices(),
              m->num_triangles(), nnz, m->landmark_offsets().size() ? m->landmark_offsets().cwiseAbs().maxCoeff() : 0.0);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Args a(argc, argv, {"help", "h"},
                 {"ict", "out", "identity-modes", "model", "data", "stride", "threads", "limit", "focal", "lambda-identity",
                  "lambda-expression", "debug-dir"});
    if (a.positional.empty() || a.has("help") || a.has("h")) {
      std::fputs(kHelp, a.positional.empty() && !a.has("help") && !a.has("h") ? stderr : stdout);
      return a.positional.empty() && !a.has("help") && !a.has("h") ? 2 : 0;
    }
    const std::string& cmd = a.positional[0];
    if (a.positional.size() > 1) {
      std::fprintf(stderr, "facet-model: unexpected argument '%s' (see --help)\n", a.positional[1].c_str());
      return 2;
    }
    if (cmd == "build") return cmd_build(a);
    if (cmd == "calibrate") return cmd_calibrate(a);
    if (cmd == "fit") return cmd_fit(a);
    if (cmd == "info") return cmd_info(a);
    std::fprintf(stderr, "facet-model: unknown command '%s' (see --help)\n", cmd.c_str());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "facet-model: %s\n", e.what());
    return 2;
  }
}
