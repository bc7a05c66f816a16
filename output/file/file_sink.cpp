// Sink "file": JSON Lines + overlay video (options and fields in facet/output/file_sink.h).
#include "facet/output/file_sink.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>
#include <opencv2/imgproc.hpp>

#include "facet/output/pose.h"
#include "facet/output/sink.h"
#include "facet/output/video_writer.h"
#include "options.h"

namespace facet::output {

using nlohmann::json;

json result_to_json(const tracker::TrackResult& r) {
  json j;
  j["seq"] = r.seq;
  j["capture_ns"] = r.capture_ns;
  j["done_ns"] = r.done_ns;
  j["state"] = std::string(tracker::to_string(r.state));
  j["faces_seen"] = r.faces_seen;
  j["confidence"] = r.confidence;
  if (r.state == tracker::TrackState::kTracking) {
    j["rotation"] = {r.rotation[0], r.rotation[1], r.rotation[2], r.rotation[3]};
    j["translation_mm"] = {r.translation_mm[0], r.translation_mm[1], r.translation_mm[2]};
    PoseConverter pc;
    HeadPose p = pc.convert(r);
    j["pose"] = {{"yaw", p.euler.yaw}, {"pitch", p.euler.pitch}, {"roll", p.euler.roll}};
  } else {  // no face, no pose: not the identity rotation read as a head turned away
    j["rotation"] = nullptr;
    j["translation_mm"] = nullptr;
    j["pose"] = nullptr;
  }
  json b = json::object();
  for (int i = 0; i < tracker::kNumBlendshapes; ++i)
    b[std::string(tracker::kArkitNames[size_t(i)])] = r.blendshapes[size_t(i)];
  j["blendshapes"] = std::move(b);
  json l = json::array();
  for (const auto& pt : r.landmarks) l.push_back({pt.x, pt.y});
  j["landmarks"] = std::move(l);
  j["focal_px"] = r.focal_px;
  j["frame_width"] = r.frame_width;
  j["frame_height"] = r.frame_height;
  const auto& t = r.times_us;
  j["times_us"] = {{"detect", t.detect}, {"sample", t.sample}, {"regress", t.regress},
                   {"post_process", t.post_process}, {"dem", t.dem}};
  return j;
}

namespace {

template <typename T>
bool read_number(const json& j, const char* key, T& out, std::string& err) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_number()) {
    err = std::string(key) + ": missing or not a number";
    return false;
  }
  out = it->get<T>();
  return true;
}

template <size_t N>
bool read_floats(const json& j, const char* key, std::array<float, N>& out, std::string& err) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_array() || it->size() != N) {
    err = std::string(key) + ": must be an array of " + std::to_string(N) + " numbers";
    return false;
  }
  for (size_t i = 0; i < N; ++i) {
    if (!(*it)[i].is_number()) {
      err = std::string(key) + "[" + std::to_string(i) + "]: not a number";
      return false;
    }
    out[i] = (*it)[i].get<float>();
  }
  return true;
}

// A pose field: the numbers, or null (a result without a pose keeps the defaults).
template <size_t N>
bool read_pose_floats(const json& j, const char* key, std::array<float, N>& out, std::string& err) {
  auto it = j.find(key);
  if (it != j.end() && it->is_null()) return true;
  return read_floats(j, key, out, err);
}

}  // namespace

Result<tracker::TrackResult> result_from_json(const json& j) {
  tracker::TrackResult r;
  std::string err;
  if (!j.is_object()) return fail(EINVAL, "result: not a JSON object");
  bool ok = read_number(j, "seq", r.seq, err) && read_number(j, "capture_ns", r.capture_ns, err) &&
            read_number(j, "done_ns", r.done_ns, err) &&
            read_number(j, "faces_seen", r.faces_seen, err) &&
            read_number(j, "confidence", r.confidence, err) &&
            read_pose_floats(j, "rotation", r.rotation, err) &&
            read_pose_floats(j, "translation_mm", r.translation_mm, err) &&
            read_number(j, "focal_px", r.focal_px, err) &&
            read_number(j, "frame_width", r.frame_width, err) &&
            read_number(j, "frame_height", r.frame_height, err);
  if (!ok) return fail(EINVAL, "result." + err);
  auto st = j.find("state");
  if (st == j.end() || !st->is_string()) return fail(EINVAL, "result.state: missing or not a string");
  if (*st == "searching") r.state = tracker::TrackState::kSearching;
  else if (*st == "tracking") r.state = tracker::TrackState::kTracking;
  else if (*st == "lost") r.state = tracker::TrackState::kLost;
  else return fail(EINVAL, "result.state: unknown state " + st->dump());
  auto b = j.find("blendshapes");
  if (b == j.end() || !b->is_object()) return fail(EINVAL, "result.blendshapes: missing or not an object");
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) {
    auto v = b->find(std::string(tracker::kArkitNames[size_t(i)]));
    if (v == b->end() || !v->is_number())
      return fail(EINVAL, "result.blendshapes." + std::string(tracker::kArkitNames[size_t(i)]) + ": missing");
    r.blendshapes[size_t(i)] = v->get<float>();
  }
  auto l = j.find("landmarks");
  if (l == j.end() || !l->is_array() || l->size() != size_t(tracker::kNumLandmarks))
    return fail(EINVAL, "result.landmarks: must be 68 [x, y] pairs");
  for (size_t i = 0; i < l->size(); ++i) {
    const json& p = (*l)[i];
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
      return fail(EINVAL, "result.landmarks[" + std::to_string(i) + "]: not an [x, y] pair");
    r.landmarks[i] = {p[0].get<float>(), p[1].get<float>()};
  }
  auto t = j.find("times_us");
  if (t == j.end() || !t->is_object()) return fail(EINVAL, "result.times_us: missing");
  if (!(read_number(*t, "detect", r.times_us.detect, err) && read_number(*t, "sample", r.times_us.sample, err) &&
        read_number(*t, "regress", r.times_us.regress, err) &&
        read_number(*t, "post_process", r.times_us.post_process, err) &&
        read_number(*t, "dem", r.times_us.dem, err)))
    return fail(EINVAL, "result.times_us." + err);
  return r;
}

namespace {

// The frame as a BGR image (a copy, so the camera buffer is not held).
cv::Mat frame_to_bgr(const hal::Frame& f) {
  cv::Mat bgr;
  const int w = f.native_width, h = f.native_height;
  const bool has_native = !f.native.empty() && w > 0 && h > 0;
  auto* data = const_cast<uint8_t*>(f.native.data());
  if (has_native && f.native_format == hal::PixelFormat::kBgr && f.native.size() >= size_t(w) * h * 3) {
    cv::Mat(h, w, CV_8UC3, data).copyTo(bgr);
  } else if (has_native && f.native_format == hal::PixelFormat::kYuyv && f.native.size() >= size_t(w) * h * 2) {
    cv::cvtColor(cv::Mat(h, w, CV_8UC2, data), bgr, cv::COLOR_YUV2BGR_YUYV);
  } else if (has_native && f.native_format == hal::PixelFormat::kNv12 && f.native.size() >= size_t(w) * h * 3 / 2) {
    cv::cvtColor(cv::Mat(h * 3 / 2, w, CV_8UC1, data), bgr, cv::COLOR_YUV2BGR_NV12);
  } else if (!f.luma.empty()) {
    cv::Mat y(f.luma.height, f.luma.width, CV_8UC1, const_cast<uint8_t*>(f.luma.data), size_t(f.luma.stride));
    cv::cvtColor(y, bgr, cv::COLOR_GRAY2BGR);
  }
  return bgr;
}

void draw_overlay(cv::Mat& img, const tracker::TrackResult& r, int top_n) {
  const double sx = r.frame_width > 0 ? double(img.cols) / r.frame_width : 1.0;
  const double sy = r.frame_height > 0 ? double(img.rows) / r.frame_height : 1.0;
  const bool tracking = r.state == tracker::TrackState::kTracking;
  if (r.state != tracker::TrackState::kSearching)
    for (const auto& p : r.landmarks)
      cv::circle(img, cv::Point2d(p.x * sx, p.y * sy), 2, tracking ? cv::Scalar(0, 255, 0) : cv::Scalar(0, 160, 255),
                 cv::FILLED, cv::LINE_AA);
  if (tracking && r.translation_mm[2] > 1) {
    const double f = r.focal_px > 0 ? r.focal_px : std::max(1, r.frame_width);
    const double cx = (r.frame_width > 0 ? r.frame_width : img.cols) / 2.0;
    const double cy = (r.frame_height > 0 ? r.frame_height : img.rows) / 2.0;
    const Quat q = normalized({r.rotation[0], r.rotation[1], r.rotation[2], r.rotation[3]});
    const Vec3 t{r.translation_mm[0], r.translation_mm[1], r.translation_mm[2]};
    auto project = [&](const Vec3& v) {
      double z = std::max(1.0, v.z);
      return cv::Point2d((v.x / z * f + cx) * sx, (v.y / z * f + cy) * sy);
    };
    const cv::Point2d o = project(t);
    const Vec3 axes[3] = {{50, 0, 0}, {0, 50, 0}, {0, 0, 50}};
    const cv::Scalar colours[3] = {{0, 0, 255}, {0, 255, 0}, {255, 0, 0}};
    for (int k = 0; k < 3; ++k) {
      Vec3 a = rotate(q, axes[k]);
      cv::line(img, o, project({t.x + a.x, t.y + a.y, t.z + a.z}), colours[k], 2, cv::LINE_AA);
    }
  }
  char line[96];
  std::snprintf(line, sizeof line, "#%llu %s conf %.2f", static_cast<unsigned long long>(r.seq),
                std::string(tracker::to_string(r.state)).c_str(), double(r.confidence));
  cv::putText(img, line, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1, cv::LINE_AA);
  std::array<int, tracker::kNumBlendshapes> idx{};
  std::iota(idx.begin(), idx.end(), 0);
  std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) { return r.blendshapes[size_t(a)] > r.blendshapes[size_t(b)]; });
  for (int k = 0; k < top_n && tracking; ++k) {
    int i = idx[size_t(k)];
    double v = std::clamp(double(r.blendshapes[size_t(i)]), 0.0, 1.0);
    int y = 40 + 18 * k;
    cv::rectangle(img, cv::Rect(8, y - 10, int(100 * v), 12), {0, 200, 255}, cv::FILLED);
    std::snprintf(line, sizeof line, "%s %.2f", std::string(tracker::kArkitNames[size_t(i)]).c_str(), v);
    cv::putText(img, line, {114, y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {255, 255, 255}, 1, cv::LINE_AA);
  }
}

Result<void> make_parent(const std::string& path, const char* field) {
  std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (parent.empty()) return {};
  std::error_code ec;
  std::filesystem::create_directories(parent, ec);
  if (ec) return fail(ec.value(), std::string("sinks.file.") + field + ": cannot create '" + parent.string() + "': " + ec.message());
  return {};
}

// "dir/name.ext" → "dir/name.N.ext" (N >= 1: the Nth previous run).
std::string numbered(const std::string& path, int n) {
  std::filesystem::path p(path);
  std::string stem = p.stem().string(), ext = p.extension().string();
  return (p.parent_path() / (stem + "." + std::to_string(n) + ext)).string();
}

// Keeps the previous runs' output: a non-empty regular file at `path` becomes name.1.ext, .1 becomes
// .2 and so on; the oldest beyond `keep` is removed. keep = 0 removes the previous file. Other file
// types (a FIFO, a device) are left alone and written in place.
Result<void> rotate(const std::string& path, int keep, const char* field) {
  namespace fs = std::filesystem;
  std::error_code ec;
  auto st = fs::status(path, ec);
  if (ec || !fs::is_regular_file(st) || fs::file_size(path, ec) == 0) return {};
  auto where = [&](const std::string& what) {
    return fail(ec.value(), std::string("sinks.file.") + field + ": cannot " + what + ": " + ec.message());
  };
  if (keep == 0) {
    if (!fs::remove(path, ec) && ec) return where("remove the previous '" + path + "'");
    return {};
  }
  fs::remove(numbered(path, keep), ec);
  if (ec) return where("remove '" + numbered(path, keep) + "'");
  for (int n = keep - 1; n >= 1; --n) {
    if (!fs::exists(numbered(path, n), ec)) continue;
    fs::rename(numbered(path, n), numbered(path, n + 1), ec);
    if (ec) return where("rename '" + numbered(path, n) + "'");
  }
  fs::rename(path, numbered(path, 1), ec);
  if (ec) return where("keep the previous run's '" + path + "' as '" + numbered(path, 1) + "'");
  return {};
}

std::string errno_text(int e) { return errno_name(e) + " (" + std::strerror(e) + ")"; }

class FileSink final : public Sink {
 public:
  FileSink(std::string jsonl, std::string video, std::optional<double> fps, int top_n, int keep_runs)
      : jsonl_path_(std::move(jsonl)), video_path_(std::move(video)), fps_given_(fps.has_value()),
        fps_(fps.value_or(30)), top_n_(top_n), keep_runs_(keep_runs) {}
  ~FileSink() override { close(); }

  std::string_view name() const override { return "file"; }

  void set_source(const hal::CameraInfo& camera) override {
    if (!fps_given_ && camera.fps > 0) fps_ = camera.fps;
  }

  Result<void> open() override {
    // facetd calls open() again after a failed one (firmware/loop.h): drop a half-opened state.
    if (jsonl_fd_ >= 0) ::close(jsonl_fd_);
    jsonl_fd_ = -1;
    if (!jsonl_path_.empty()) {
      if (auto e = make_parent(jsonl_path_, "jsonl"); !e) return e;
      if (auto e = rotate(jsonl_path_, keep_runs_, "jsonl"); !e) return e;
      jsonl_fd_ = ::open(jsonl_path_.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
      if (jsonl_fd_ < 0) {
        return fail(errno, "sinks.file.jsonl: cannot open '" + jsonl_path_ + "': " + errno_text(errno));
      }
      off_t end = ::lseek(jsonl_fd_, 0, SEEK_END);
      jsonl_size_ = end < 0 ? -1 : end;  // -1: not seekable (a FIFO)
    }
    if (!video_path_.empty()) {
      if (auto e = make_parent(video_path_, "video"); !e) return e;
      if (auto e = rotate(video_path_, keep_runs_, "video"); !e) return e;
    }
    return {};
  }

  Result<void> publish(const tracker::TrackResult& r, const hal::FramePtr& frame) override {
    if (jsonl_fd_ >= 0) {
      if (auto e = write_line(r); !e) {
        ++counters_.errors;
        return e;
      }
    }
    if (!video_path_.empty() && frame && !video_failed_) {
      cv::Mat img = frame_to_bgr(*frame);
      if (!img.empty()) {
        if (!writer_.is_open()) {
          size_ = img.size();
          if (auto e = writer_.open(video_path_, size_.width, size_.height, fps_); !e) {
            video_failed_ = true;  // one error, not one per frame; the JSON Lines go on
            ++counters_.errors;
            return fail(e.error().code, "sinks.file.video: " + e.error().message);
          }
        }
        if (img.size() != size_) cv::resize(img, img, size_);
        draw_overlay(img, r, top_n_);
        if (auto e = writer_.write(img.data, img.cols, img.rows, int(img.step[0])); !e) {
          video_failed_ = true;
          ++counters_.errors;
          return fail(e.error().code, "sinks.file.video: " + e.error().message);
        }
      }
    }
    ++counters_.published;
    return {};
  }

  void close() override {
    if (jsonl_fd_ >= 0) {
      // Durable at the end of a run; a failure here is counted (facetd reports sink errors).
      if (::fdatasync(jsonl_fd_) != 0 && errno != EINVAL && errno != EROFS) ++counters_.errors;
      if (::close(jsonl_fd_) != 0) ++counters_.errors;
      jsonl_fd_ = -1;
    }
    if (writer_.is_open() && !writer_.close()) ++counters_.errors;
  }

  SinkCounters counters() const override { return counters_; }

 private:
  // One result as one line in ONE write(), so the file never holds part of a line: a short write
  // (a full disk) is cut back to the last whole line.
  Result<void> write_line(const tracker::TrackResult& r) {
    line_ = result_to_json(r).dump();
    line_ += '\n';
    ssize_t n;
    do {
      n = ::write(jsonl_fd_, line_.data(), line_.size());
    } while (n < 0 && errno == EINTR);
    if (n == ssize_t(line_.size())) {
      if (jsonl_size_ >= 0) jsonl_size_ += n;
      return {};
    }
    const int e = n < 0 ? errno : ENOSPC;
    if (n > 0 && jsonl_size_ >= 0) (void)!::ftruncate(jsonl_fd_, jsonl_size_);
    return fail(e, "sinks.file.jsonl: write to '" + jsonl_path_ + "' failed: " + errno_text(e) +
                       (n > 0 ? " (the partial line was removed)" : ""));
  }

  std::string jsonl_path_, video_path_;
  bool fps_given_;
  double fps_;
  int top_n_;
  int keep_runs_;
  int jsonl_fd_ = -1;
  off_t jsonl_size_ = 0;
  std::string line_;
  VideoWriter writer_;
  bool video_failed_ = false;
  cv::Size size_;
  SinkCounters counters_;
};

}  // namespace

Result<std::unique_ptr<Sink>> make_file_sink(const json& options) {
  OptionReader r(options, "sinks.file");
  std::string jsonl = r.get_string("jsonl", "out/results.jsonl");
  std::string video = r.get_string("video", "out/overlay.mp4");
  std::optional<double> fps;
  if (options.contains("fps")) fps = r.get_double("fps", 30, 1, 240);
  int top = int(r.get_int("top_blendshapes", 3, 0, tracker::kNumBlendshapes));
  int keep = int(r.get_int("keep_runs", 5, 0, 100));
  if (jsonl.empty() && video.empty()) r.error("jsonl", "and video are both empty: the sink would write nothing");
  if (!video.empty() && !VideoWriter::supported(video)) {
    r.error("video", "'" + video + "': unsupported extension (use .mp4, .m4v, .mov, .mkv or .avi)");
  }
  if (auto e = r.finish(); !e) return unexpected<Error>(e.error());
  return std::unique_ptr<Sink>(std::make_unique<FileSink>(jsonl, video, fps, top, keep));
}

}  // namespace facet::output
