// The replay camera: the fake HAL used on a PC and in tests. Deterministic: the same URI gives the
// same frames, sequence numbers and (in realtime pace) the same timestamp intervals.
//
// Sources: a video file (OpenCV VideoCapture), a folder of images (sorted by name), or a .y4m
// file (mono or 4:2:0; the luma plane is used). Video files and folders are decoded by the
// loadable module facet_hal_media (replay_source.h), loaded at the first such open; a .y4m needs
// nothing more than hal. Fault injection:
//   drop=N          every Nth source frame is skipped; its sequence number is not delivered
//   stall_ms=M      before frame `stall_at` (default 1) the camera delivers nothing for M ms
//   black_at=N&black_count=M   frames N..N+M-1 are delivered black (a covered lens)
//   vanish_after=N  after N delivered frames, next() fails with ENODEV (an unplugged camera)
// Damaged input: an undecodable frame (a cut .y4m, a bad image in a folder, a video that ends
// before its container's frame count) is EBADMSG and uses up its sequence number; a looped source
// that had one is not replayed (ENODATA at its end). In realtime pace a frame due later than
// next()'s timeout gives ETIMEDOUT and stays pending, so a slow rate never delays a stop.

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <opencv2/imgproc.hpp>
#include <thread>
#include <vector>

#include "backends.h"
#include "replay_source.h"
#include "y4m_reader.h"
#include "facet/hal/clock.h"
#include "facet/hal/module.h"

namespace facet::hal {
namespace {

namespace fs = std::filesystem;

constexpr double kMinFps = 0.01;  // one frame per 100 s: slower is not a camera
constexpr double kMaxFps = 1000;

class Y4mSource final : public Source {
 public:
  static Result<std::unique_ptr<Source>> open(const std::string& path) {
    auto s = std::make_unique<Y4mSource>();
    s->path_ = path;
    s->in_.open(path, std::ios::binary);
    if (!s->in_) return fail(EIO, "replay: cannot read '" + path + "'");
    std::error_code ec;
    uint64_t size = fs::file_size(path, ec);
    if (ec) return fail(EIO, "replay: cannot stat '" + path + "': " + ec.message());
    auto r = Y4mReader::open(s->in_, path, size);
    if (!r) return unexpected<Error>(r.error());
    s->reader_ = std::move(*r);
    // Frame count from the file size; a trailing partial frame is reported when it is reached.
    const Y4mHeader& h = s->reader_->header();
    const uint64_t start = uint64_t(s->reader_->data_start());
    const uint64_t frame_bytes = h.luma_bytes + h.chroma_bytes + 6;  // "FRAME\n" without parameters
    if (size > start) s->count_ = int64_t((size - start) / frame_bytes);
    return std::unique_ptr<Source>(std::move(s));
  }
  Result<bool> read(cv::Mat& image) override {
    const Y4mHeader& h = reader_->header();
    image.create(h.height, h.width, CV_8UC1);
    return reader_->read_frame(in_, image.data);
  }
  Result<void> rewind() override {
    in_.clear();
    in_.seekg(reader_->data_start());
    reader_->rewound();
    return {};
  }
  double fps() const override { return reader_->header().fps; }
  int64_t count() const override { return count_; }
  int width() const override { return reader_->header().width; }
  int height() const override { return reader_->header().height; }
  bool colour() const override { return false; }

 private:
  std::string path_;
  std::ifstream in_;
  std::optional<Y4mReader> reader_;
  int64_t count_ = -1;
};

// Owns the decoded pixels of one frame: the luma plane and, for colour sources, the BGR image.
struct MatStorage final : Frame::Storage {
  cv::Mat grey;
  cv::Mat bgr;
};

class ReplayCamera final : public Camera {
 public:
  struct Options {
    double fps = 0;
    bool loop = false;
    bool realtime = true;
    long drop = 0;
    long stall_ms = 0;
    long stall_at = 1;
    long black_at = -1;
    long black_count = 0;
    long vanish_after = -1;
  };

  ReplayCamera(std::unique_ptr<Source> src, Options o, std::string path)
      : src_(std::move(src)), opt_(o), path_(std::move(path)) {
    info_.uri = "replay:" + path_;
    info_.width = src_->width();
    info_.height = src_->height();
    // A source's own rate outside [kMinFps, kMaxFps] (absent, or nonsense in a header) means 30.
    const double src_fps = src_->fps();
    info_.fps = opt_.fps > 0 ? opt_.fps : (src_fps >= kMinFps && src_fps <= kMaxFps ? src_fps : 30.0);
    info_.format = src_->colour() ? PixelFormat::kBgr : PixelFormat::kGrey;
    info_.frame_count = opt_.loop ? -1 : src_->count();
    info_.description = "replay " + std::to_string(info_.width) + "x" + std::to_string(info_.height) +
                        " @" + std::to_string(info_.fps).substr(0, 5) + " fps, " +
                        (opt_.realtime ? "realtime" : "fast");
    interval_ns_ = int64_t(1e9 / info_.fps);
  }

  Result<void> start() override {
    started_ = true;
    t0_ns_ = monotonic_ns();
    return {};
  }

  Result<FramePtr> next(std::chrono::milliseconds timeout) override {
    if (!started_) return fail(EINVAL, "replay: next() before start()");
    if (opt_.vanish_after >= 0 && delivered_ >= opt_.vanish_after) {
      return fail(ENODEV, "replay: camera vanished after " + std::to_string(delivered_) + " frames (vanish_after)");
    }
    const int64_t timeout_ns = int64_t(timeout.count()) * 1000000;
    if (!pending_) {
      auto made = next_frame(timeout_ns);
      if (!made) return unexpected<Error>(made.error());
      pending_ = std::move(*made);
    }
    if (opt_.realtime) {
      // A frame due later than the caller's timeout is a timeout; it stays pending for the next call.
      const int64_t now = monotonic_ns();
      if (pending_->capture_ns - now > timeout_ns) {
        sleep_until_ns(now + timeout_ns);
        return fail(ETIMEDOUT, "replay: the next frame is due in more than " + std::to_string(timeout.count()) +
                                   " ms (" + std::to_string(info_.fps) + " fps)");
      }
      sleep_until_ns(pending_->capture_ns);
    }
    ++delivered_;
    return FramePtr(std::move(pending_));
  }

  void stop() override { started_ = false; }
  const CameraInfo& info() const override { return info_; }

 private:
  // Reads (and decodes) the next source frame that is not dropped: its capture time is the planned
  // one (realtime) or now (fast). EBADMSG for an undecodable frame (its sequence number is used
  // up); ENODATA at the end, and at the end of a looped source that had undecodable frames (a file
  // does not heal: replaying it would repeat them forever).
  Result<std::shared_ptr<Frame>> next_frame(int64_t timeout_ns) {
    for (;;) {
      uint64_t seq = source_index_;
      // A stall before frame `stall_at` shifts every later capture time (the sensor stopped).
      if (opt_.stall_ms > 0 && !stalled_ && int64_t(seq) == opt_.stall_at) {
        int64_t stall_ns = opt_.stall_ms * 1000000;
        if (stall_ns - stall_done_ns_ > timeout_ns) {
          // Honour the caller's timeout: wait part of the stall, report ETIMEDOUT, resume later.
          sleep_until_ns(monotonic_ns() + timeout_ns);
          stall_done_ns_ += timeout_ns;
          return fail(ETIMEDOUT, "replay: no frame within " + std::to_string(timeout_ns / 1000000) + " ms (stall_ms)");
        }
        sleep_until_ns(monotonic_ns() + (stall_ns - stall_done_ns_));
        stall_offset_ns_ += stall_ns;
        stalled_ = true;
      }
      cv::Mat img;
      auto got = read_source(img);
      if (!got) {
        ++source_index_;
        corrupt_ = true;
        return unexpected<Error>(got.error());
      }
      if (!*got) {
        if (!opt_.loop || source_index_ == 0) {
          return fail(ENODATA, "replay: end of stream after " + std::to_string(source_index_) + " frames");
        }
        if (corrupt_) {
          return fail(ENODATA, "replay: end of stream after " + std::to_string(source_index_) + " frames: '" +
                                   path_ + "' has undecodable frames, so it is not looped");
        }
        if (auto r = src_->rewind(); !r) return unexpected<Error>(r.error());
        got = read_source(img);
        if (!got) {
          ++source_index_;
          corrupt_ = true;
          return unexpected<Error>(got.error());
        }
        if (!*got) return fail(ENODATA, "replay: source is empty after rewind");
      }
      ++source_index_;
      if (opt_.drop > 0 && (seq + 1) % uint64_t(opt_.drop) == 0) continue;  // dropped: a sequence gap

      int64_t capture = opt_.realtime ? t0_ns_ + int64_t(seq) * interval_ns_ + stall_offset_ns_ : monotonic_ns();
      auto storage = std::make_shared<MatStorage>();
      if (img.channels() == 3) {
        storage->bgr = img;
        cv::cvtColor(img, storage->grey, cv::COLOR_BGR2GRAY);
      } else {
        storage->grey = img;
      }
      bool black = opt_.black_at >= 0 && int64_t(seq) >= opt_.black_at &&
                   int64_t(seq) < opt_.black_at + opt_.black_count;
      if (black) {
        storage->grey = cv::Mat::zeros(storage->grey.size(), CV_8UC1);
        if (!storage->bgr.empty()) storage->bgr = cv::Mat::zeros(storage->bgr.size(), CV_8UC3);
      }
      auto f = std::make_shared<Frame>();
      f->luma = {storage->grey.data, storage->grey.cols, storage->grey.rows, int(storage->grey.step[0])};
      if (!storage->bgr.empty()) {
        f->native_format = PixelFormat::kBgr;
        f->native = {storage->bgr.data, storage->bgr.total() * storage->bgr.elemSize()};
        f->native_width = storage->bgr.cols;
        f->native_height = storage->bgr.rows;
      } else {
        f->native_format = PixelFormat::kGrey;
        f->native_width = storage->grey.cols;
        f->native_height = storage->grey.rows;
      }
      f->sequence = seq;
      f->capture_ns = capture;
      f->storage = std::move(storage);
      return f;
    }
  }

  // The source's read; OpenCV reports some damaged inputs by throwing (a third-party boundary).
  Result<bool> read_source(cv::Mat& img) {
    try {
      return src_->read(img);
    } catch (const std::exception& e) {
      return fail(EBADMSG, "replay: cannot decode a frame of '" + path_ + "': " + e.what());
    }
  }

  std::unique_ptr<Source> src_;
  Options opt_;
  std::string path_;
  CameraInfo info_;
  bool started_ = false;
  int64_t t0_ns_ = 0;
  int64_t interval_ns_ = 0;
  uint64_t source_index_ = 0;
  int64_t delivered_ = 0;
  bool stalled_ = false;
  int64_t stall_done_ns_ = 0;
  int64_t stall_offset_ns_ = 0;
  bool corrupt_ = false;              // the source gave an undecodable frame
  std::shared_ptr<Frame> pending_;    // read, not yet due (realtime pace)
};

// The module's table, loaded at the first video or folder source; `what` names the source.
Result<const ReplayMediaApi*> media_api(const std::string& what) {
  auto sym = module_symbol("facet_hal_media", "facet_hal_media_api");
  if (!sym) return fail(sym.error().code, "replay: " + what + " needs facet's media module: " + sym.error().message);
  const ReplayMediaApi* api = reinterpret_cast<const ReplayMediaApi* (*)()>(*sym)();
  if (api == nullptr || api->version != kReplayMediaApiVersion) {
    return fail(ENOEXEC, "replay: " + module_dir() + "/" + module_file("facet_hal_media") +
                             " is of another facet build (interface version " +
                             std::to_string(api ? api->version : -1) + ", expected " +
                             std::to_string(kReplayMediaApiVersion) + ")");
  }
  return api;
}

}  // namespace

Result<std::unique_ptr<Camera>> open_replay_camera(const Uri& uri) {
  if (auto r = uri.check_keys({"fps", "loop", "pace", "drop", "stall_ms", "stall_at", "black_at",
                               "black_count", "vanish_after"});
      !r) {
    return unexpected<Error>(r.error());
  }
  ReplayCamera::Options o;
  auto fps = uri.get_double("fps", 0, 0, kMaxFps);
  auto loop = uri.get_int("loop", 0, 0, 1);
  auto drop = uri.get_int("drop", 0, 0, 1000000);
  auto stall = uri.get_int("stall_ms", 0, 0, 3600000);
  auto stall_at = uri.get_int("stall_at", 1, 0, 1L << 40);
  auto black_at = uri.get_int("black_at", -1, -1, 1L << 40);
  auto black_count = uri.get_int("black_count", 0, 0, 1L << 40);
  auto vanish = uri.get_int("vanish_after", -1, -1, 1L << 40);
  for (auto* r : {&drop, &stall, &stall_at, &black_at, &black_count, &vanish, &loop}) {
    if (!*r) return fail(r->error().code, "replay: " + r->error().message);
  }
  if (!fps) return fail(fps.error().code, "replay: " + fps.error().message);
  if (*fps != 0 && *fps < kMinFps) {
    return fail(ERANGE, "replay: option 'fps=" + uri.get("fps", "") + "': below " + std::to_string(kMinFps) +
                            " (0 = the source's own rate)");
  }
  if (*drop == 1) return fail(EINVAL, "replay: option 'drop=1' would drop every frame (use N >= 2)");
  std::string pace = uri.get("pace", "realtime");
  if (pace != "realtime" && pace != "fast") {
    return fail(EINVAL, "replay: option 'pace=" + pace + "': expected realtime or fast");
  }
  o.fps = *fps;
  o.loop = *loop != 0;
  o.realtime = pace == "realtime";
  o.drop = *drop;
  o.stall_ms = *stall;
  o.stall_at = *stall_at;
  o.black_at = *black_at;
  o.black_count = *black_count;
  o.vanish_after = *vanish;

  const std::string& path = uri.path;
  if (path.empty()) return fail(EINVAL, "replay: no path given (replay:FILE or replay:FOLDER)");
  std::error_code ec;
  auto st = fs::status(path, ec);
  if (ec || !fs::exists(st)) return fail(ENOENT, "replay: '" + path + "' does not exist");
  Result<std::unique_ptr<Source>> src = fail(EINVAL, "");
  try {  // OpenCV may throw on a damaged file (third-party boundary)
    if (fs::is_directory(st)) {
      auto api = media_api("the image folder '" + path + "'");
      if (!api) return unexpected<Error>(api.error());
      src = (*api)->open_folder(path);
    } else {
      std::ifstream probe(path, std::ios::binary);
      char magic[9] = {};
      if (!probe || !probe.read(magic, 9)) {
        if (!probe.is_open()) return fail(EACCES, "replay: cannot read '" + path + "'");
        return fail(EBADMSG, "replay: '" + path + "' is too short to be a video");
      }
      if (std::memcmp(magic, "YUV4MPEG2", 9) == 0) {
        src = Y4mSource::open(path);
      } else {
        auto api = media_api("the video '" + path + "'");
        if (!api) return unexpected<Error>(api.error());
        src = (*api)->open_video(path);
      }
    }
  } catch (const std::exception& e) {
    return fail(EBADMSG, "replay: cannot decode '" + path + "': " + e.what());
  }
  if (!src) return unexpected<Error>(src.error());
  return std::unique_ptr<Camera>(std::make_unique<ReplayCamera>(std::move(*src), o, path));
}

}  // namespace facet::hal
