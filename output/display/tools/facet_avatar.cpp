// facet-avatar: render the avatar to PNG, benchmark the renderer, record a DRM device's resources.
//
//   facet-avatar render [--weights jawOpen=1,eyeBlinkLeft=0.5] [--yaw D] [--pitch D] [--roll D]
//                       [--size 480x360] [--blend cpu|gpu] [--face-model PATH] --out x.png
//   facet-avatar bench  [--size 1280x720] [--frames 200] [--active 16] [--blend cpu|gpu]
//   facet-avatar kms-dump [--device /dev/dri/card0] [--out kms.json]
// Summary last on stdout as one key=value line; progress and errors on stderr.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "facet/hal/clock.h"
#include "facet/hal/args.h"
#include "facet/output/display/avatar_display.h"
#include "facet/output/display/backend.h"
#include "facet/output/display/display_mesh.h"
#include "facet/output/display/face_model_avatar.h"
#include "facet/output/display/kms_select.h"
#include "facet/output/display/prompt_overlay.h"
#include "facet/output/display/renderer.h"
#include "facet/output/video_writer.h"

namespace {

using namespace facet::output::display;
namespace tr = facet::tracker;

constexpr const char* kHelp = R"(facet-avatar: the facet avatar renderer (GLES 2 via EGL) as a tool.

  facet-avatar render [options] --out FILE.png
      Renders one frame offscreen (EGL surfaceless, e.g. Mesa llvmpipe).
      --weights LIST     ARKit weights, e.g. jawOpen=1,eyeBlinkLeft=0.5 (others 0)
      --yaw/--pitch/--roll DEG   head pose relative to looking into the camera (DESIGN §2:
                         yaw + = subject turns to their left, pitch + = chin up,
                         roll + = toward the left shoulder)
      --size WxH         default 480x360
      --distance MM      framing distance, default 650 (smaller = closer)
      --blend cpu|gpu    default cpu
      --pip              add the picture-in-picture test pattern
      --face-model PATH  default: the shipped tracker/models/face.fmodel
      --mesh display|full  the display level of detail (default) or the full ICT mesh
      --cull on|off      back-face culling (default on)
      --prompt TEXT      the calibration's prompt overlay (prompt_overlay.h) with this instruction;
      --heading TEXT  --detail TEXT  --progress F (0..1; default none)  --tone normal|good|bad
      --font PATH        its TTF (default DejaVu Sans Bold of fonts-dejavu-core)
  facet-avatar bench [options]
      Frame time offscreen (set LP_NUM_THREADS for llvmpipe's thread count).
      --size WxH (1280x720)  --frames N (200)  --active N (16 shapes moving)  --blend cpu|gpu
      --mesh display|full  --cull on|off  --prompt TEXT (the overlay too, progress moving; --font)
      Prints wall-clock frame times (mean, median, p95) and the CPU time per frame of the
      process (cpu_ms: all llvmpipe threads), of the calling thread (main_cpu_ms: blending,
      upload, llvmpipe's vertex stage, triangle set-up and binning) and the rest (raster_cpu_ms:
      llvmpipe's rasteriser threads) — CPU times are not inflated by other jobs on the machine.
  facet-avatar kms-dump [--device /dev/dri/card0] [--out kms.json]
      Records the DRM resources as JSON in the layout of tests/output/display/fixtures/.
  The golden images of tests/output/display/golden/ are made by `render` (docs/display.md).
)";

using facet::hal::Args;

bool parse_size(const std::string& s, int& w, int& h) {
  KmsRequest r;
  if (!parse_kms_mode(s, r, "--size")) return false;
  w = r.width, h = r.height;
  return true;
}

int fail_exit(const std::string& msg) {
  std::cerr << "facet-avatar: " << msg << "\n";
  std::cout << "ok=0 error=\"" << msg << "\"\n";
  return 1;
}

// The display mesh (display_mesh.h) unless --mesh full.
facet::Result<AvatarMesh> load_mesh(const Args& a) {
  const std::string which = a.get("mesh", "display");
  if (which == "full") return load_avatar_mesh(a.get("face-model"));
  if (which != "display") return facet::fail(EINVAL, "--mesh: expected full or display, not '" + which + "'");
  DisplayMeshStats st;
  const int64_t t0 = facet::hal::monotonic_ns();
  auto m = load_display_mesh(a.get("face-model"), {}, &st);
  if (m)
    std::cerr << "display mesh: " << st.vertices_in << " -> " << st.vertices << " vertices, "
              << st.triangles_in << " -> " << st.triangles << " triangles (" << st.dropped_triangles
              << " never visible, " << st.collapses << " collapses) in "
              << double(facet::hal::monotonic_ns() - t0) / 1e6 << " ms\n";
  return m;
}

// The prompt overlay of --prompt/--heading/--detail/--progress/--tone, or none (nullptr) without --prompt.
facet::Result<std::unique_ptr<OverlayRenderer>> make_overlay(const Args& a, int height, PromptOverlay& o) {
  if (!a.has("prompt")) return std::unique_ptr<OverlayRenderer>();
  set_text(o.instruction, a.get("prompt"));
  set_text(o.heading, a.get("heading"));
  set_text(o.detail, a.get("detail"));
  if (a.has("progress")) o.progress = float(a.number("progress", 0, 0, 1));
  const std::string tone = a.get("tone", "normal");
  if (tone != "normal" && tone != "good" && tone != "bad")
    return facet::fail(EINVAL, "--tone: expected normal, good or bad, not '" + tone + "'");
  o.tone = tone == "good" ? PromptOverlay::Tone::kGood : tone == "bad" ? PromptOverlay::Tone::kBad : PromptOverlay::Tone::kNormal;
  auto font = find_font(a.get("font"));
  if (!font) return facet::unexpected(font.error());
  auto atlas = build_glyph_atlas(*font, prompt_text_sizes(height));
  if (!atlas) return facet::unexpected(atlas.error());
  return OverlayRenderer::create(std::move(*atlas), RendererOptions{}.pip_fraction);
}

int cmd_render(const Args& a) {
  int w = 480, h = 360;
  if (!parse_size(a.get("size", "480x360"), w, h)) return fail_exit("--size: expected WxH");
  const std::string out = a.get("out");
  if (out.empty()) return fail_exit("render: --out FILE.png is required");
  AvatarInput in;
  std::string list = a.get("weights");
  for (size_t p = 0; !list.empty() && p <= list.size();) {
    size_t comma = list.find(',', p);
    if (comma == std::string::npos) comma = list.size();
    const std::string item = list.substr(p, comma - p);
    const size_t eq = item.find('=');
    const int idx = tr::arkit_index(item.substr(0, eq));
    if (eq == std::string::npos || idx < 0) return fail_exit("--weights: bad item '" + item + "'");
    char* end = nullptr;
    const float w = std::strtof(item.c_str() + eq + 1, &end);
    if (end == item.c_str() + eq + 1 || *end || !(w >= 0 && w <= 1))
      return fail_exit("--weights: '" + item + "': the weight must be a number in [0, 1]");
    in.weights[size_t(idx)] = w;
    p = comma + 1;
  }
  in.rotation = head_rotation_deg(float(a.number("yaw", 0, -180, 180)), float(a.number("pitch", 0, -180, 180)),
                          float(a.number("roll", 0, -180, 180)));
  AvatarFraming framing;
  framing.distance_mm = float(a.number("distance", 650, 1, 100000));
  frame_avatar(in.rotation, {0, 0, 0}, framing, in);  // centred

  auto mesh = load_mesh(a);
  if (!mesh) return fail_exit(mesh.error().to_string());
  auto be = OffscreenBackend::create(w, h);
  if (!be) return fail_exit(be.error().to_string());
  RendererOptions ro;
  ro.blend = a.get("blend", "cpu") == "gpu" ? BlendMode::kGpu : BlendMode::kCpu;
  ro.cull_back_faces = a.get("cull", "on") != "off";
  auto r = AvatarRenderer::create(*mesh, ro);
  if (!r) return fail_exit(r.error().to_string());
  PromptOverlay prompt;
  auto overlay = make_overlay(a, h, prompt);
  if (!overlay) return fail_exit(overlay.error().to_string());

  // PiP test pattern: a gradient frame with the landmarks on a circle.
  auto storage = std::make_shared<facet::hal::HeapStorage>(320 * 240);
  facet::hal::Frame frame;
  std::array<tr::Point2f, tr::kNumLandmarks> lm{};
  if (a.has("pip")) {
    for (int y = 0; y < 240; ++y)
      for (int x = 0; x < 320; ++x) storage->bytes[size_t(y * 320 + x)] = uint8_t((x + y) * 255 / 560);
    frame.luma = {storage->bytes.get(), 320, 240, 320};
    for (int k = 0; k < tr::kNumLandmarks; ++k)
      lm[size_t(k)] = {160 + 80 * std::cos(float(k) * 0.0924f), 120 + 80 * std::sin(float(k) * 0.0924f)};
    in.pip_frame = &frame;
    in.pip_landmarks = &lm;
  }
  if (auto ok = (*be)->begin_frame(); !ok) return fail_exit(ok.error().to_string());
  if (auto ok = (*r)->draw(in, w, h); !ok) return fail_exit(ok.error().to_string());
  if (*overlay)
    if (auto ok = (*overlay)->draw(prompt, w, h); !ok) return fail_exit(ok.error().to_string());
  if (auto ok = (*be)->end_frame(); !ok) return fail_exit(ok.error().to_string());
  cv::Mat img(h, w, CV_8UC3);
  if (auto ok = (*be)->read_bgr({img.data, img.total() * 3}); !ok) return fail_exit(ok.error().to_string());
  // The PNG through output's media module (facet/output/video_writer.h): kms-dump never loads it.
  if (auto ok = facet::output::write_png(out, img.data, w, h, int(img.step[0])); !ok) {
    return fail_exit(ok.error().to_string());
  }
  std::cout << "ok=1 out=" << out << " size=" << w << "x" << h << " vertices=" << mesh->num_vertices()
            << " triangles=" << mesh->num_triangles() << "\n";
  return 0;
}

// CPU time of the process (all of llvmpipe's threads) or of the calling thread: unlike the wall
// clock, not inflated by other jobs on a shared machine.
int64_t cpu_ns(clockid_t clock) {
  timespec ts{};
  clock_gettime(clock, &ts);
  return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

int cmd_bench(const Args& a) {
  int w = 1280, h = 720;
  if (!parse_size(a.get("size", "1280x720"), w, h)) return fail_exit("--size: expected WxH");
  const int frames = int(a.integer("frames", 200, 10, 1000000));
  const int active = int(a.integer("active", 16, 0, tr::kNumBlendshapes - 1));
  const bool gpu = a.get("blend", "cpu") == "gpu";
  auto mesh = load_mesh(a);
  if (!mesh) return fail_exit(mesh.error().to_string());
  auto be = OffscreenBackend::create(w, h);
  if (!be) return fail_exit(be.error().to_string());
  RendererOptions ro;
  ro.blend = gpu ? BlendMode::kGpu : BlendMode::kCpu;
  ro.cull_back_faces = a.get("cull", "on") != "off";
  auto r = AvatarRenderer::create(*mesh, ro);
  if (!r) return fail_exit(r.error().to_string());
  PromptOverlay prompt;
  auto overlay = make_overlay(a, h, prompt);
  if (!overlay) return fail_exit(overlay.error().to_string());

  // `active` shapes in motion (the tracked ones first: skip tongueOut, index 51).
  std::vector<double> frame_ms, blend_us, upload_us, submit_us, finish_us, cpu_ms, main_cpu_ms, overlay_us;
  AvatarInput in;
  for (int f = -10; f < frames; ++f) {  // 10 warm-up frames
    for (int s = 0; s < active; ++s)
      in.weights[size_t(s)] = 0.5f + 0.45f * std::sin(0.11f * float(f) + float(s));
    in.rotation = head_rotation_deg(20 * std::sin(0.05f * float(f)), 8 * std::sin(0.07f * float(f)), 0);
    frame_avatar(in.rotation, {0, 0, 0}, {}, in);
    const int64_t t0 = facet::hal::monotonic_ns();
    const int64_t c0 = cpu_ns(CLOCK_PROCESS_CPUTIME_ID), m0 = cpu_ns(CLOCK_THREAD_CPUTIME_ID);
    if (auto ok = (*be)->begin_frame(); !ok) return fail_exit(ok.error().to_string());
    if (auto ok = (*r)->draw(in, w, h); !ok) return fail_exit(ok.error().to_string());
    const int64_t to = facet::hal::monotonic_ns();
    if (*overlay) {
      prompt.progress = float((f + 10) % 100) / 100.0f;
      std::snprintf(prompt.detail.data(), prompt.detail.size(), "accepted %d of 5", (f + 10) % 6);
      if (auto ok = (*overlay)->draw(prompt, w, h); !ok) return fail_exit(ok.error().to_string());
    }
    const int64_t t1 = facet::hal::monotonic_ns();
    if (auto ok = (*be)->end_frame(); !ok) return fail_exit(ok.error().to_string());  // glFinish
    const int64_t t2 = facet::hal::monotonic_ns();
    const int64_t c1 = cpu_ns(CLOCK_PROCESS_CPUTIME_ID), m1 = cpu_ns(CLOCK_THREAD_CPUTIME_ID);
    if (f < 0) continue;
    cpu_ms.push_back(double(c1 - c0) / 1e6);
    main_cpu_ms.push_back(double(m1 - m0) / 1e6);
    const auto& t = (*r)->last_times();
    frame_ms.push_back(double(t2 - t0) / 1e6);
    blend_us.push_back(t.blend_us);
    upload_us.push_back(t.upload_us);
    submit_us.push_back(t.draw_us);
    finish_us.push_back(double(t2 - t1) / 1e3);
    overlay_us.push_back(double(t1 - to) / 1e3);
    if (f % 50 == 0) std::cerr << "bench: frame " << f << "/" << frames << "\n";
  }
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s / double(v.size());
  };
  auto pct = [](std::vector<double> v, double p) {
    std::sort(v.begin(), v.end());
    return v[size_t(p * double(v.size() - 1))];
  };
  const double cpu = mean(cpu_ms), main_cpu = mean(main_cpu_ms);
  const char* threads = std::getenv("LP_NUM_THREADS");
  char line[640];
  std::snprintf(line, sizeof line,
                "size=%dx%d mesh=%s triangles=%d cull=%s blend=%s active=%d lp_threads=%s frames=%d "
                "frame_ms=%.2f p95_ms=%.2f fps=%.1f "
                "median_ms=%.2f blend_us=%.0f upload_us=%.0f submit_us=%.0f gpu_finish_us=%.0f cpu_ms=%.2f "
                "main_cpu_ms=%.2f raster_cpu_ms=%.2f overlay=%s overlay_submit_us=%.0f",
                w, h, a.get("mesh", "display").c_str(), mesh->num_triangles(), ro.cull_back_faces ? "on" : "off",
                gpu ? "gpu" : "cpu", active, threads ? threads : "default", frames, mean(frame_ms),
                pct(frame_ms, 0.95), 1000.0 / mean(frame_ms), pct(frame_ms, 0.5), mean(blend_us),
                mean(upload_us), mean(submit_us), mean(finish_us), cpu, main_cpu, cpu - main_cpu,
                *overlay ? "on" : "off", mean(overlay_us));
  std::cout << line << "\n";
  return 0;
}

int cmd_kms_dump(const Args& a) {
  const std::string dev = a.get("device", "/dev/dri/card0");
  const int fd = open(dev.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) return fail_exit("cannot open " + dev + ": " + std::strerror(errno));
  auto res = read_kms_resources(fd);
  close(fd);
  if (!res) return fail_exit(res.error().to_string());
  nlohmann::json j = kms_resources_to_json(*res);
  j["comment"] = "recorded by facet-avatar kms-dump from " + dev;
  const std::string out = a.get("out", "kms.json");
  std::FILE* f = std::fopen(out.c_str(), "w");
  if (!f) return fail_exit("cannot write " + out);
  const std::string text = j.dump(1) + "\n";
  const bool written = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  if (std::fclose(f) != 0 || !written) return fail_exit("cannot write " + out);
  auto sel = select_kms_output(*res, {});
  std::cout << "ok=1 device=" << dev << " out=" << out << " connectors=" << res->connectors.size()
            << " selection=" << (sel ? std::to_string(sel->connector) : "none") << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Args a(argc, argv, {"help", "pip"},
                 {"size", "out", "weights", "yaw", "pitch", "roll", "distance", "blend", "cull", "mesh", "face-model",
                  "frames", "active", "device", "prompt", "heading", "detail", "progress", "tone", "font"});
    if (a.has("help") || a.positional.empty()) {
      std::cout << kHelp;
      return a.has("help") ? 0 : 1;
    }
    const std::string& cmd = a.positional[0];
    if (a.positional.size() > 1) return fail_exit("unexpected argument '" + a.positional[1] + "'");
    if (cmd == "render") return cmd_render(a);
    if (cmd == "bench") return cmd_bench(a);
    if (cmd == "kms-dump") return cmd_kms_dump(a);
    return fail_exit("unknown command '" + cmd + "' (render, bench, kms-dump; --help)");
  } catch (const std::exception& e) {  // an unknown option, a missing value, a malformed number
    return fail_exit(e.what());
  }
}
