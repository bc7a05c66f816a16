// facet-profile: 3D-aware training augmentation — new views of every fitted face.
//   facet-profile --data ../shared/data/faces-300w/train --fits build/fits/train.fits
//                 --out build/profiled/train --sheet build/profiled/train_sheet.png
// Progress bar on stderr; the summary last on stdout as one key=value line.
#include <atomic>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "facet/hal/args.h"
#include "facet/tracker/dde_shape.h"
#include "facet/tracker/tracker.h"
#include "model/fits_file.h"
#include "train/face_set.h"
#include "train/profiler.h"

using namespace facet;
using namespace facet::tracker;

namespace {

constexpr const char* kHelp = R"(usage: facet-profile --data DIR --fits FILE --out DIR [options]
Renders new views of every face of DIR (landmarks.tsv + images/) from its model fit (FILE, written by
`facet-model fit`): the head rotated about its own centre, the original pixels warped with the
model's mesh (profiler.h). Writes OUT/landmarks.tsv (the input's columns plus yaw_offset,
pitch_offset, roll_offset after y67), OUT/images/<name>_v<k>.jpg (and _i<k>.jpg, the identity views)
and OUT/views.fits (each view's fit).
  --data DIR       the faces (e.g. ../shared/data/faces-300w/train)
  --fits FILE      their fits (e.g. build/fits/train.fits)
  --out DIR        output folder (e.g. build/profiled/train)
  --model FILE     face model (default: the shipped face.fmodel)
  --seed S         view jitter seed (1)           --threads N  worker threads (2)
  --limit N        only the first N faces         --quality Q  JPEG quality (95)
  --sheet PNG      also write a contact sheet: --sheet-faces faces (4) at every view, landmarks drawn;
                   --sheet-tile PX tile size (256), --sheet-names A,B,... these faces instead,
                   --sheet-columns 0,1,.. only these columns (0 = original, 1.. = views),
                   --sheet-mask tints the disoccluded (mirrored or filled) pixels magenta
  --max-yaw DEG    leave out views beyond this |yaw| (45)   --max-pitch DEG  ... |pitch| (25)
  --views Y:P:R,.. the nominal views instead of the set below (degrees; each still jittered: roll
                   U(-10,10), pitch U(-5,5) for views with a yaw), e.g. -8:0:0,8:0:0,0:-8:0,0:8:0
  --identity-views N  also N views per face at its own pose with another face shape: identity
                   u + A (u_j - u), u_j the fit of a random other face, A = --identity-mix (0.5);
                   the face's own D and expression are kept, the texture and the background move
                   with the bend (profiler.h ViewChange). Columns after the pose views on the sheet.
  --expression-views N  also N views per face at its own pose and identity with another expression:
                   half of them another face's fitted expression, 60 % with the eyes closed to
                   U(0.4, 1), both or one (profiler.h expression_view); the mouth interior is
                   shaded. Named <name>_e<k>; columns after the identity views on the sheet.
View set (per face; offsets added to the fit's Euler angles): yaw -30, -15, +15, +30 (each with a
pitch jitter U(-5,5)), pitch -15, +15; every view with a roll U(-10,10). Why: the train faces' |yaw|
median is 8.5 deg (fits of faces-300w/train; 34 of 1207 beyond 30, max 43), so ±30 reaches the
45 deg cap from a typical face without the large disocclusions of bigger turns, the ±15 steps fill
in between; pitch ±15 and roll cover the annotated range (fitted pitch -40..30) without inventing
poses annotators never saw. On faces-300w/train: 5.4 views per face, |yaw| of the views
<15: 2991, 15-30: 2264, >30: 1201 (the originals: 870 / 303 / 34).
Faces whose fit did not converge, whose identity is implausible (|u|^2 > 2K) or whose 3D part
misses the annotation by more than 8 % NME are skipped and counted.
Deterministic for a given seed (any thread count).
)";

std::string fmt_time(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%d:%02d", int(s) / 60, int(s) % 60);
  return b;
}

void draw_landmarks(cv::Mat& img, const Landmarks2d& p) {
  for (int k = 0; k < kNumLandmarks; ++k) {
    const cv::Scalar col = k < kNumJawLandmarks ? cv::Scalar(0, 255, 255) : cv::Scalar(0, 255, 0);
    cv::circle(img, cv::Point2d(p(0, k), p(1, k)), 2, col, -1, cv::LINE_AA);
  }
}

struct FaceResult {
  std::vector<std::string> rows;
  std::vector<FitRecord> fits;
  train::FitCheck check = train::FitCheck::kOk;
  int dropped_views = 0;
  std::string error;
  std::vector<cv::Mat> sheet_tiles;  // original + every nominal view (empty Mat: left out)
};

}  // namespace

int main(int argc, char** argv) try {
  hal::Args args(argc, argv, {"help", "sheet-mask"},
                   {"data", "fits", "out", "model", "seed", "limit", "sheet", "sheet-columns", "sheet-faces", "sheet-names",
                    "sheet-tile", "max-yaw", "max-pitch", "views", "identity-views", "identity-mix", "expression-views",
                    "quality", "threads"});
  if (args.has("help")) {
    std::cout << kHelp;
    return 0;
  }
  const std::string data = args.get("data"), fits_path = args.get("fits"), out = args.get("out");
  if (data.empty() || fits_path.empty() || out.empty()) {
    std::cerr << "facet-profile: --data, --fits and --out are required (see --help)\n";
    return 2;
  }
  const uint64_t seed = uint64_t(args.integer("seed", 1, 0, LLONG_MAX));
  const int threads = int(args.integer("threads", 2, 1, 256));
  const int quality = int(args.integer("quality", 95, 1, 100));
  const std::string sheet_path = args.get("sheet");
  const int sheet_faces = int(args.integer("sheet-faces", 4, 0, 100000));
  const bool sheet_mask = args.has("sheet-mask");
  train::ViewSetOptions vopt;
  vopt.max_abs_yaw = args.number("max-yaw", 45, 0, 90);
  vopt.max_abs_pitch = args.number("max-pitch", 25, 0, 90);
  if (args.has("views")) {
    // "yaw:pitch:roll,yaw:pitch:roll,..." in degrees.
    vopt.nominal.clear();
    std::stringstream list(args.get("views"));
    std::string item;
    while (std::getline(list, item, ',')) {
      train::ViewOffset v;
      char c1 = 0, c2 = 0;
      std::stringstream one(item);
      if (!(one >> v.yaw >> c1 >> v.pitch >> c2 >> v.roll) || c1 != ':' || c2 != ':' || !one.eof()) {
        std::cerr << "facet-profile: --views: '" << item << "' is not yaw:pitch:roll (degrees)\n";
        return 2;
      }
      vopt.nominal.push_back(v);
    }
    if (vopt.nominal.empty() || vopt.nominal.size() > 32) {
      std::cerr << "facet-profile: --views needs 1 to 32 views\n";
      return 2;
    }
  }
  const int identity_views = int(args.integer("identity-views", 0, 0, 1000));
  const double identity_mix = args.number("identity-mix", 0.5, 0, 1);
  if (identity_views < 0 || identity_views > 16) {
    std::cerr << "facet-profile: --identity-views must be 0 to 16\n";
    return 2;
  }
  const int expression_views = int(args.integer("expression-views", 0, 0, 1000));
  if (expression_views < 0 || expression_views > 16) {
    std::cerr << "facet-profile: --expression-views must be 0 to 16\n";
    return 2;
  }
  if (!(identity_mix > 0 && identity_mix <= 1)) {
    std::cerr << "facet-profile: --identity-mix must be in (0, 1]\n";
    return 2;
  }
  const auto t0 = std::chrono::steady_clock::now();

  auto model = FaceModel::load(args.get("model", default_face_model_path()));
  if (!model) {
    std::cerr << "facet-profile: " << model.error().to_string() << "\n";
    return 1;
  }
  auto set = train::load_face_set(data, false);
  if (!set) {
    std::cerr << "facet-profile: " << set.error().to_string() << "\n";
    return 1;
  }
  auto fits = read_fits(fits_path);
  if (!fits) {
    std::cerr << "facet-profile: " << fits.error().to_string() << "\n";
    return 1;
  }
  std::map<std::string, size_t> fit_of;
  for (size_t i = 0; i < fits->size(); ++i) fit_of[(*fits)[i].name] = i;
  size_t n = set->names.size();
  if (args.has("limit")) n = std::min(n, size_t(args.integer("limit", (long long)n, 1, LLONG_MAX)));

  // The faces whose fit the profiler accepts (face index, fit index): the identity donors and the
  // contact sheet's candidates.
  std::vector<std::pair<size_t, size_t>> accepted_fits;
  for (size_t i = 0; i < n; ++i)
    if (auto it = fit_of.find(set->names[i]); it != fit_of.end() && train::check_fit((*fits)[it->second]) == train::FitCheck::kOk)
      accepted_fits.emplace_back(i, it->second);
  std::vector<size_t> donors;  // fit indices
  for (const auto& [i, f] : accepted_fits) donors.push_back(f);
  if ((identity_views > 0 || expression_views > 0) && donors.size() < 2) {
    std::cerr << "facet-profile: --identity-views and --expression-views need at least 2 faces with accepted fits\n";
    return 1;
  }

  // Contact-sheet faces: spread over the source |yaw| (quantiles of the fitted faces).
  std::vector<size_t> sheet_idx;
  if (!sheet_path.empty()) {
    std::vector<std::pair<double, size_t>> by_yaw;
    for (const auto& [i, f] : accepted_fits)
      by_yaw.emplace_back(std::fabs(euler_deg_from_rotation((*fits)[f].shape.rotation).x()), i);
    std::sort(by_yaw.begin(), by_yaw.end());
    std::stringstream names(args.get("sheet-names"));
    for (std::string nm; std::getline(names, nm, ',');)
      for (size_t i = 0; i < n; ++i)
        if (set->names[i] == nm) sheet_idx.push_back(i);
    for (int s = 0; s < sheet_faces && !by_yaw.empty() && !args.has("sheet-names"); ++s) {
      const double q = sheet_faces == 1 ? 0.5 : 0.1 + 0.85 * s / (sheet_faces - 1);
      sheet_idx.push_back(by_yaw[size_t(q * double(by_yaw.size() - 1))].second);
      std::cerr << "facet-profile: contact sheet row " << s + 1 << ": " << set->names[sheet_idx.back()] << "\n";
    }
  }

  std::filesystem::create_directories(out + "/images");
  const train::Profiler profiler(*model);
  const auto& nominal = vopt.nominal;
  std::vector<FaceResult> results(n);
  std::atomic<size_t> next{0}, done{0};
  std::mutex mu;
  auto last = std::chrono::steady_clock::now();
  auto progress = [&](bool final) {
    const auto now = std::chrono::steady_clock::now();
    std::lock_guard<std::mutex> l(mu);
    if (!final && now - last < std::chrono::milliseconds(500)) return;
    last = now;
    const size_t d = done;
    const double el = std::chrono::duration<double>(now - t0).count();
    const double eta = d ? el / double(d) * double(n - d) : 0;
    const int bw = 30, fill = int(double(bw) * double(d) / double(std::max<size_t>(1, n)));
    std::fprintf(stderr, "\r[%s%s] %zu/%zu faces elapsed %s ETA %s ", std::string(size_t(fill), '#').c_str(),
                 std::string(size_t(bw - fill), '.').c_str(), d, n, fmt_time(el).c_str(), fmt_time(eta).c_str());
    if (final) std::fprintf(stderr, "\n");
  };

  auto work = [&]() {
    for (size_t i = next++; i < n; i = next++) {
      FaceResult& r = results[i];
      const std::string& name = set->names[i];
      auto it = fit_of.find(name);
      if (it == fit_of.end()) {
        r.error = "no fit for '" + name + "' in " + fits_path;
      } else if (const FitRecord& fit = (*fits)[it->second]; (r.check = train::check_fit(fit)) == train::FitCheck::kOk) {
        // A generator per face, seeded from (seed, face index): independent of the thread count.
        std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + i);
        const auto chosen = train::choose_views(fit, vopt, rng);
        std::vector<train::ViewChange> changes;
        std::vector<int> col;
        for (size_t v = 0; v < chosen.size(); ++v)
          if (chosen[v]) changes.emplace_back().offset = *chosen[v], col.push_back(int(v));
        r.dropped_views = int(chosen.size() - changes.size());
        // Drawn after the pose views' jitter, so those stay what they are without identity views.
        auto other_fit = [&] {  // a random accepted fit of another face
          size_t j = it->second;
          while (j == it->second) j = donors[size_t(rng() % donors.size())];
          return j;
        };
        for (int k = 0; k < identity_views; ++k) {
          const size_t j = other_fit();
          changes.emplace_back().identity = fit.identity + identity_mix * ((*fits)[j].identity - fit.identity);
          col.push_back(int(nominal.size()) + k);
        }
        // Then the expression views (after the identity views' draws, which stay what they were).
        for (int k = 0; k < expression_views; ++k) {
          const size_t j = other_fit();
          changes.emplace_back().expression = train::expression_view(fit.shape.expression, (*fits)[j].shape.expression, rng);
          col.push_back(int(nominal.size()) + identity_views + k);
        }
        const cv::Mat img = cv::imread(data + "/images/" + name + ".jpg", cv::IMREAD_COLOR);
        auto views = img.empty() ? Result<std::vector<train::ProfiledView>>(fail(ENOENT, "cannot read image of " + name))
                                 : profiler.render_changes(img, fit, changes);
        if (!views) {
          r.error = views.error().to_string();
        } else {
          const bool on_sheet = std::find(sheet_idx.begin(), sheet_idx.end(), i) != sheet_idx.end();
          if (on_sheet) {
            r.sheet_tiles.assign(nominal.size() + size_t(identity_views + expression_views) + 1, cv::Mat());
            r.sheet_tiles[0] = img.clone();
            draw_landmarks(r.sheet_tiles[0], fit.shape.displacement +
                                                 project_3d(*model, fit.identity, fit.camera, fit.shape, fit.contour));
          }
          for (size_t v = 0; v < views->size(); ++v) {
            const train::ProfiledView& pv = (*views)[v];
            const int extra = col[v] - int(nominal.size());  // >= 0: an identity or expression view
            const std::string vname = extra >= identity_views ? name + "_e" + std::to_string(extra - identity_views)
                                      : extra >= 0            ? name + "_i" + std::to_string(extra)
                                                              : name + "_v" + std::to_string(col[v]);
            cv::imwrite(out + "/images/" + vname + ".jpg", pv.image, {cv::IMWRITE_JPEG_QUALITY, quality});
            std::string row = vname;
            if (!set->meta[i].empty()) row += "\t" + set->meta[i];
            char buf[48];
            for (int k = 0; k < kNumLandmarks; ++k) {
              std::snprintf(buf, sizeof buf, "\t%.3f\t%.3f", pv.landmarks(0, k), pv.landmarks(1, k));
              row += buf;
            }
            std::snprintf(buf, sizeof buf, "\t%.2f\t%.2f\t%.2f", pv.offset.yaw, pv.offset.pitch, pv.offset.roll);
            row += buf;
            r.rows.push_back(std::move(row));
            FitRecord f = pv.fit;
            f.name = vname;
            r.fits.push_back(std::move(f));
            if (on_sheet) {
              cv::Mat t = pv.image.clone();
              if (sheet_mask) t.setTo(cv::Scalar(255, 0, 255), pv.filled);
              draw_landmarks(t, pv.landmarks);
              r.sheet_tiles[size_t(col[v]) + 1] = t;
            }
          }
        }
      }
      ++done;
      progress(false);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(work);
  for (auto& t : pool) t.join();
  progress(true);

  // Outputs in face order (deterministic whatever the thread interleaving).
  std::ofstream tsv(out + "/landmarks.tsv");
  tsv << set->header << "\tyaw_offset\tpitch_offset\troll_offset\n";
  std::vector<FitRecord> view_fits;
  std::map<train::FitCheck, int> skipped;
  int errors = 0, dropped = 0;
  size_t views = 0;
  for (size_t i = 0; i < n; ++i) {
    const FaceResult& r = results[i];
    if (!r.error.empty()) {
      ++errors;
      std::cerr << "facet-profile: " << r.error << "\n";
      continue;
    }
    if (r.check != train::FitCheck::kOk) {
      ++skipped[r.check];
      continue;
    }
    dropped += r.dropped_views;
    for (const auto& row : r.rows) tsv << row << "\n";
    views += r.rows.size();
    view_fits.insert(view_fits.end(), r.fits.begin(), r.fits.end());
  }
  tsv.close();
  if (!tsv) {
    std::cerr << "facet-profile: cannot write " << out << "/landmarks.tsv\n";
    return 1;
  }
  if (auto w = write_fits(out + "/views.fits", view_fits); !w) {
    std::cerr << "facet-profile: " << w.error().to_string() << "\n";
    return 1;
  }
  if (!sheet_path.empty()) {
    const int tile = int(args.integer("sheet-tile", 256, 16, 4096));
    std::vector<int> columns;
    std::stringstream cs(args.get("sheet-columns"));
    for (std::string c; std::getline(cs, c, ',');) columns.push_back(std::atoi(c.c_str()));
    const int last_column = int(nominal.size()) + identity_views + expression_views;
    if (columns.empty())
      for (int c = 0; c <= last_column; ++c) columns.push_back(c);
    const int cols = int(columns.size());
    cv::Mat sheet(tile * int(sheet_idx.size()) + 24, tile * cols, CV_8UC3, cv::Scalar(40, 40, 40));
    // Column titles from the nominal offsets: "yaw-30", "pitch+15", "yaw+10 pitch-5", ...
    auto head = [&](int column) -> std::string {
      if (column == 0) return "original";
      if (const int extra = column - int(nominal.size()); extra > identity_views)
        return "expression " + std::to_string(extra - identity_views);
      else if (extra > 0)
        return "identity " + std::to_string(extra);
      const train::ViewOffset& v = nominal[size_t(column - 1)];
      std::string h;
      char part[32];
      for (const auto& [name, deg] : {std::pair{"yaw", v.yaw}, {"pitch", v.pitch}, {"roll", v.roll}}) {
        if (deg == 0) continue;
        std::snprintf(part, sizeof part, "%s%s%+.0f", h.empty() ? "" : " ", name, deg);
        h += part;
      }
      return h.empty() ? "jitter only" : h;
    };
    for (int c = 0; c < cols; ++c)
      if (columns[size_t(c)] >= 0 && columns[size_t(c)] <= last_column)
        cv::putText(sheet, head(columns[size_t(c)]), cv::Point(c * tile + 6, 17), cv::FONT_HERSHEY_SIMPLEX, 0.55,
                    cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    for (size_t r = 0; r < sheet_idx.size(); ++r) {
      const auto& tiles = results[sheet_idx[r]].sheet_tiles;
      for (int c = 0; c < cols; ++c) {
        const int src = columns[size_t(c)];
        if (src < 0 || src >= int(tiles.size()) || tiles[size_t(src)].empty()) continue;
        cv::Mat t;
        cv::resize(tiles[size_t(src)], t, cv::Size(tile, tile), 0, 0, cv::INTER_NEAREST);
        t.copyTo(sheet(cv::Rect(c * tile, 24 + int(r) * tile, tile, tile)));
      }
    }
    if (!cv::imwrite(sheet_path, sheet)) {
      std::cerr << "facet-profile: cannot write " << sheet_path << "\n";
      return 1;
    }
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int accepted = int(n) - errors - [&] { int s = 0; for (auto& [k, v] : skipped) s += v; return s; }();
  std::printf("out=%s faces=%zu profiled=%d views=%zu identity_views=%d expression_views=%d views_per_face=%.2f dropped_views=%d "
              "skipped_not_converged=%d skipped_identity=%d skipped_poor_fit=%d skipped_bad_camera=%d errors=%d seconds=%.0f\n",
              out.c_str(), n, accepted, views, accepted * identity_views, accepted * expression_views, accepted ? double(views) / accepted : 0.0, dropped,
              skipped[train::FitCheck::kNotConverged], skipped[train::FitCheck::kImplausibleIdentity],
              skipped[train::FitCheck::kPoorFit], skipped[train::FitCheck::kBadCamera], errors, secs);
  return errors ? 1 : 0;
} catch (const std::exception& e) {
  std::cerr << "facet-profile: " << e.what() << "\n";
  return 2;
}
