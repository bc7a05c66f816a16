// facet-cost: the repeatable cost figure of the fixed-point regressor: runs the
// fixed-point cascade (1 start, as while tracking) on every frame of a clip dump written by
// `facet-bench --dump-clip FILE`, so that callgrind counts instructions per tracked frame:
//   valgrind --tool=callgrind --toggle-collect='facet::tracker::FixedRegressor::run_median*'
//     build/bin/facet-cost [--frames N] FILE [QMODEL]    (one command line)
// Links only the regressor core (no OpenCV: valgrind 3.19 cannot run libhwy's static init, which
// OpenCV's image codecs pull in). Summary last on stdout: frames=<n> checksum=<xor of the results>.
// With --refit before the arguments, each frame's result also goes through the DDE post-processing
// (refit.h with the Tracker's shipped_refit_options(): R, t, e refitted with the prior and the temporal
// term, the mean identity, the tracker's initial focal length); count it with --toggle-collect='facet::tracker::Refitter::fit*'.
// --depth-prior L (with --refit) sets RefitOptions::lambda_depth (0 = off) to count the depth prior's share;
// --rigid-depth 0|1 (with --refit) sets RefitOptions::rigid_depth (the rigid points' depth) the same way.
// With --gaze (needs --refit), the frame's eyes too (gaze.h: both pupils, the eye rotations);
// count it with --toggle-collect='facet::tracker::GazeEstimator::update*'.
// With --mirror, each frame runs as the Tracker's default tracked frame: the cascade on the frame
// and as on its mirror image, averaged (regressor.h run_mirror_averaged); both runs are counted by
// the run_median toggle.
#include <algorithm>
#include <cstdio>
#include <optional>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "facet/tracker/fixed_regressor.h"
#include "facet/tracker/gaze.h"
#include "facet/hal/args.h"
#include "facet/tracker/refit.h"
#include "facet/tracker/tracker.h"

using namespace facet;
using namespace facet::tracker;

int main(int argc, char** argv) try {
  const hal::Args args(argc, argv, {"refit", "mirror", "gaze", "help"}, {"frames", "depth-prior", "rigid-depth"});
  const bool refit = args.has("refit"), mirror = args.has("mirror"), gaze = args.has("gaze");
  if (args.positional.empty() || args.positional.size() > 2 || args.has("help")) {
    std::printf("usage: facet-cost [--refit [--gaze] [--depth-prior L] [--rigid-depth 0|1]] [--mirror] [--frames N] CLIP_DUMP [QMODEL]   (see the comment at the top of facet_cost.cpp)\n");
    return args.has("help") ? 0 : 2;
  }
  const std::string clip = args.positional[0];
  auto model = load_fixed_regressor(args.positional.size() > 1 ? args.positional[1] : default_fixed_regressor_path());
  if (!model) {
    std::fprintf(stderr, "facet-cost: %s\n", model.error().message.c_str());
    return 1;
  }
  std::FILE* in = std::fopen(clip.c_str(), "rb");
  char magic[6];
  int32_t hdr[3];
  if (!in || std::fread(magic, 1, 6, in) != 6 || std::memcmp(magic, "FCLIP1", 6) != 0 || std::fread(hdr, 4, 3, in) != 3 ||
      hdr[0] <= 0 || hdr[1] <= 0) {
    std::fprintf(stderr, "facet-cost: '%s' is not a facet-bench clip dump\n", clip.c_str());
    return 1;
  }
  const FixedRegressor reg(std::move(*model));
  std::optional<FaceModel> face;
  if (refit) {
    auto fm = FaceModel::load(default_face_model_path());
    if (!fm) {
      std::fprintf(stderr, "facet-cost: %s\n", fm.error().message.c_str());
      return 1;
    }
    face.emplace(std::move(*fm));
  }
  std::optional<Refitter> refitter;
  RefitOptions refit_options = shipped_refit_options();  // what the Tracker runs
  for (const char* option : {"depth-prior", "rigid-depth"})
    if (args.has(option) && !face) {
      std::fprintf(stderr, "facet-cost: --%s needs --refit\n", option);
      return 2;
    }
  refit_options.lambda_depth = args.number("depth-prior", refit_options.lambda_depth, 0, 1e6);
  refit_options.rigid_depth = args.integer("rigid-depth", refit_options.rigid_depth, 0, 1) != 0;
  if (face) refitter.emplace(*face, refit_options);
  if (gaze && !face) {
    std::fprintf(stderr, "facet-cost: --gaze needs --refit\n");
    return 2;
  }
  std::optional<GazeEstimator> eyes;
  if (gaze) eyes.emplace(*face);
  const Eigen::VectorXd identity = face ? Eigen::VectorXd::Zero(face->num_identity()) : Eigen::VectorXd();
  const PinholeCamera camera{1.2 * std::max(hdr[0], hdr[1]), hdr[0], hdr[1]};
  RegressorWorkspace ws;
  ws.prepare(reg.model(), 1);
  std::vector<uint8_t> grey(size_t(hdr[0]) * size_t(hdr[1]));
  std::vector<float> start(2 * kNumLandmarks), out(2 * kNumLandmarks);
  uint32_t checksum = 0;
  double nme_sum = 0;
  int frames = 0;
  const int limit = int(args.integer("frames", hdr[2], 1, 1 << 30));
  for (int i = 0; i < hdr[2] && i < limit; ++i) {
    if (std::fread(grey.data(), 1, grey.size(), in) != grey.size() || std::fread(start.data(), 4, start.size(), in) != start.size())
      break;
    const hal::LumaView view{grey.data(), hdr[0], hdr[1], hdr[0]};
    if (mirror) {
      run_mirror_averaged(view, start, out, ws,
                          [&](std::span<const float> st, std::span<float> o) { reg.run_median(view, st, 1, o, ws); });
    } else {
      reg.run_median(view, start, 1, out, ws);
    }
    for (float v : out) checksum ^= uint32_t(to_q16(v));
    if (refitter) {
      Landmarks2d pts;
      for (int k = 0; k < kNumLandmarks; ++k) pts(0, k) = out[2 * size_t(k)], pts(1, k) = out[2 * size_t(k) + 1];
      double nme = 0;
      const DdeShape p = refitter->fit(pts, identity, camera, &nme);
      checksum ^= uint32_t(to_q16(float(p.translation_mm.z())));
      if (eyes) {
        const std::array<EyeGaze, 2> g = eyes->update(view, pts, p, identity, camera);
        checksum ^= uint32_t(to_q16(g[0].yaw_deg + g[1].pitch_deg));
      }
      nme_sum += nme;
    }
    ++frames;
  }
  std::fclose(in);
  if (refitter) std::printf("refit_nme_3d=%.3f ", nme_sum / std::max(frames, 1));
  std::printf("frames=%d checksum=%08x\n", frames, checksum);
  return frames > 0 ? 0 : 1;
} catch (const std::exception& e) {
  std::fprintf(stderr, "facet-cost: %s\n", e.what());
  return 2;
}
