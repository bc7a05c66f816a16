// The replay camera: the fake HAL used on a PC and in tests. Deterministic: the same URI gives the
// same frames, sequence numbers and (in realtime pace) the same timestamp intervals.
//
// Sources: a video file (OpenCV VideoCapture), a folder of images (sorted by name), or a .y4m
// file (mono or 4:2:0; the luma plane is used). Fault injection:
//   drop=N          every Nth source frame is skipped; its sequence number is not delivered
//   stall_ms=M      before frame `stall_at` (default 1) the camera delivers nothing for M ms
//   black_at=N&black_count=M   frames N..N+M-1 are delivered black (a covered lens)
//   vanish_after=N  after N delivered frames, next() fails with ENODEV (an unplugged camera)

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <thread>
#include <vector>

#include "backends.h"
#include "facet/hal/clock.h"

namespace facet::hal {
namespace {

namespace fs = std::filesystem;

// A source yields decoded images one at a time; rewind() restarts it (loop=1).
class Source {
 public:
  virtual ~Source() = default;
  // Fills `bgr` (colour sources) or `grey` (y4m); false at end of stream, Error on bad data.
  virtual Result<bool> read(cv::Mat& image) = 0;
  virtual Result<void> rewind() = 0;
  virtual double fps() const = 0;
  virtual int64_t count() const = 0;
  virtual int width() const = 0;
  virtual int height() const = 0;
  virtual bool colour() const = 0;
};

class VideoSource final : public Source {
 public:
  static Result<std::unique_ptr<Source>> open(const std::string& path) {
    auto s = std::make_unique<VideoSource>();
    s->path_ = path;
    if (!s->cap_.open(path, cv::CAP_FFMPEG) || !s->cap_.isOpened()) {
      return fail(EIO, "replay: cannot decode video '" + path + "'");
    }
    s->w_ = int(s->cap_.get(cv::CAP_PROP_FRAME_WIDTH));
    s->h_ = int(s->cap_.get(cv::CAP_PROP_FRAME_HEIGHT));
    s->fps_ = s->cap_.get(cv::CAP_PROP_FPS);
    s->count_ = int64_t(s->cap_.get(cv::CAP_PROP_FRAME_COUNT));
    if (s->w_ <= 0 || s->h_ <= 0) return fail(EINVAL, "replay: video '" + path + "' has zero-size frames");
    return std::unique_ptr<Source>(std::move(s));
  }
  Result<bool> read(cv::Mat& image) override { return cap_.read(image) && !image.empty(); }
  Result<void> rewind() override {
    cap_.release();
    if (!cap_.open(path_, cv::CAP_FFMPEG)) return fail(EIO, "replay: cannot reopen '" + path_ + "'");
    return {};
  }
  double fps() const override { return fps_ > 0 ? fps_ : 30.0; }
  int64_t count() const override { return count_ > 0 ? count_ : -1; }
  int width() const override { return w_; }
  int height() const override { return h_; }
  bool colour() const override { return true; }

 private:
  std::string path_;
  cv::VideoCapture cap_;
  int w_ = 0, h_ = 0;
  double fps_ = 0;
  int64_t count_ = -1;
};

class FolderSource final : public Source {
 public:
  static Result<std::unique_ptr<Source>> open(const std::string& dir) {
    auto s = std::make_unique<FolderSource>();
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      std::string ext = e.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
      if (e.is_regular_file() && (ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".pgm" ||
                                  ext == ".ppm" || ext == ".bmp")) {
        s->files_.push_back(e.path().string());
      }
    }
    if (ec) return fail(EIO, "replay: cannot list folder '" + dir + "': " + ec.message());
    if (s->files_.empty()) return fail(ENOENT, "replay: folder '" + dir + "' holds no images");
    std::sort(s->files_.begin(), s->files_.end());
    cv::Mat first = cv::imread(s->files_[0], cv::IMREAD_COLOR);
    if (first.empty()) return fail(EIO, "replay: cannot decode image '" + s->files_[0] + "'");
    s->w_ = first.cols;
    s->h_ = first.rows;
    return std::unique_ptr<Source>(std::move(s));
  }
  Result<bool> read(cv::Mat& image) override {
    if (next_ >= files_.size()) return false;
    const std::string& f = files_[next_++];
    image = cv::imread(f, cv::IMREAD_COLOR);
    if (image.empty()) return fail(EIO, "replay: cannot decode image '" + f + "'");
    return true;
  }
  Result<void> rewind() override {
    next_ = 0;
    return {};
  }
  double fps() const override { return 30.0; }
  int64_t count() const override { return int64_t(files_.size()); }
  // Images in a folder may differ in size; these are the first image's.
  int width() const override { return w_; }
  int height() const override { return h_; }
  bool colour() const override { return true; }

 private:
  std::vector<std::string> files_;
  size_t next_ = 0;
  int w_ = 0, h_ = 0;
};

// YUV4MPEG2: "YUV4MPEG2 W360 H288 F24:1 C420jpeg ...\n" then per frame "FRAME[ params]\n" + planes.
class Y4mSource final : public Source {
 public:
  static Result<std::unique_ptr<Source>> open(const std::string& path) {
    auto s = std::make_unique<Y4mSource>();
    s->path_ = path;
    s->in_.open(path, std::ios::binary);
    if (!s->in_) return fail(EIO, "replay: cannot read '" + path + "'");
    std::string header;
    if (!std::getline(s->in_, header) || header.rfind("YUV4MPEG2", 0) != 0) {
      return fail(EBADMSG, "replay: '" + path + "' is not a YUV4MPEG2 file (bad header)");
    }
    std::string chroma = "420";
    size_t pos = 9;
    while (pos < header.size()) {
      while (pos < header.size() && header[pos] == ' ') ++pos;
      size_t end = header.find(' ', pos);
      std::string tok = header.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
      pos = end == std::string::npos ? header.size() : end;
      if (tok.empty()) continue;
      if (tok[0] == 'W') s->w_ = std::atoi(tok.c_str() + 1);
      if (tok[0] == 'H') s->h_ = std::atoi(tok.c_str() + 1);
      if (tok[0] == 'C') chroma = tok.substr(1);
      if (tok[0] == 'F') {
        int num = 0, den = 0;
        if (std::sscanf(tok.c_str() + 1, "%d:%d", &num, &den) == 2 && num > 0 && den > 0) {
          s->fps_ = double(num) / den;
        }
      }
    }
    if (s->w_ <= 0 || s->h_ <= 0) {
      return fail(EINVAL, "replay: '" + path + "' declares a zero-size frame (W/H in the header)");
    }
    size_t luma = size_t(s->w_) * size_t(s->h_);
    if (chroma.rfind("mono", 0) == 0) {
      s->chroma_bytes_ = 0;
    } else if (chroma.rfind("420", 0) == 0) {
      s->chroma_bytes_ = 2 * size_t((s->w_ + 1) / 2) * size_t((s->h_ + 1) / 2);
    } else {
      return fail(ENOTSUP, "replay: '" + path + "' has chroma C" + chroma + " (supported: mono, 420)");
    }
    s->luma_bytes_ = luma;
    s->data_start_ = s->in_.tellg();
    // Frame count from the file size; a trailing partial frame is reported when it is reached.
    std::error_code ec;
    auto size = fs::file_size(path, ec);
    size_t frame_bytes = luma + s->chroma_bytes_ + 6;  // "FRAME\n" without parameters
    if (!ec && size > size_t(s->data_start_)) s->count_ = int64_t((size - size_t(s->data_start_)) / frame_bytes);
    return std::unique_ptr<Source>(std::move(s));
  }
  Result<bool> read(cv::Mat& image) override {
    std::string tag;
    if (!std::getline(in_, tag)) return false;
    if (tag.rfind("FRAME", 0) != 0) {
      return fail(EBADMSG, "replay: '" + path_ + "' frame " + std::to_string(frame_) + ": missing FRAME tag");
    }
    image.create(h_, w_, CV_8UC1);
    in_.read(reinterpret_cast<char*>(image.data), std::streamsize(luma_bytes_));
    if (size_t(in_.gcount()) != luma_bytes_) {
      return fail(EBADMSG, "replay: '" + path_ + "' is truncated in frame " + std::to_string(frame_));
    }
    in_.ignore(std::streamsize(chroma_bytes_));
    if (size_t(in_.gcount()) != chroma_bytes_) {
      return fail(EBADMSG, "replay: '" + path_ + "' is truncated in frame " + std::to_string(frame_));
    }
    ++frame_;
    return true;
  }
  Result<void> rewind() override {
    in_.clear();
    in_.seekg(data_start_);
    frame_ = 0;
    return {};
  }
  double fps() const override { return fps_ > 0 ? fps_ : 30.0; }
  int64_t count() const override { return count_; }
  int width() const override { return w_; }
  int height() const override { return h_; }
  bool colour() const override { return false; }

 private:
  std::string path_;
  std::ifstream in_;
  std::streampos data_start_;
  int w_ = 0, h_ = 0;
  double fps_ = 0;
  size_t luma_bytes_ = 0, chroma_bytes_ = 0;
  int64_t count_ = -1;
  int64_t frame_ = 0;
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

  ReplayCamera(std::unique_ptr<Source> src, Options o, std::string uri)
      : src_(std::move(src)), opt_(o) {
    info_.uri = std::move(uri);
    info_.width = src_->width();
    info_.height = src_->height();
    info_.fps = opt_.fps > 0 ? opt_.fps : src_->fps();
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
    for (;;) {
      uint64_t seq = source_index_;
      // A stall before frame `stall_at` shifts every later capture time (the sensor stopped).
      if (opt_.stall_ms > 0 && !stalled_ && int64_t(seq) == opt_.stall_at) {
        int64_t stall_ns = opt_.stall_ms * 1000000;
        int64_t timeout_ns = int64_t(timeout.count()) * 1000000;
        if (stall_ns - stall_done_ns_ > timeout_ns) {
          // Honour the caller's timeout: wait part of the stall, report ETIMEDOUT, resume later.
          sleep_until_ns(monotonic_ns() + timeout_ns);
          stall_done_ns_ += timeout_ns;
          return fail(ETIMEDOUT, "replay: no frame within " + std::to_string(timeout.count()) + " ms (stall_ms)");
        }
        sleep_until_ns(monotonic_ns() + (stall_ns - stall_done_ns_));
        stall_offset_ns_ += stall_ns;
        stalled_ = true;
      }
      cv::Mat img;
      auto got = src_->read(img);
      if (!got) return unexpected<Error>(got.error());
      if (!*got) {
        if (!opt_.loop || source_index_ == 0) return fail(ENODATA, "replay: end of stream after " + std::to_string(source_index_) + " frames");
        if (auto r = src_->rewind(); !r) return unexpected<Error>(r.error());
        got = src_->read(img);
        if (!got) return unexpected<Error>(got.error());
        if (!*got) return fail(ENODATA, "replay: source is empty after rewind");
      }
      ++source_index_;
      if (opt_.drop > 0 && (seq + 1) % uint64_t(opt_.drop) == 0) continue;  // dropped: a sequence gap

      int64_t capture = t0_ns_ + int64_t(seq) * interval_ns_ + stall_offset_ns_;
      if (opt_.realtime) {
        sleep_until_ns(capture);
      } else {
        capture = monotonic_ns();
      }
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
      ++delivered_;
      return FramePtr(std::move(f));
    }
  }

  void stop() override { started_ = false; }
  const CameraInfo& info() const override { return info_; }

 private:
  std::unique_ptr<Source> src_;
  Options opt_;
  CameraInfo info_;
  bool started_ = false;
  int64_t t0_ns_ = 0;
  int64_t interval_ns_ = 0;
  uint64_t source_index_ = 0;
  int64_t delivered_ = 0;
  bool stalled_ = false;
  int64_t stall_done_ns_ = 0;
  int64_t stall_offset_ns_ = 0;
};

}  // namespace

Result<std::unique_ptr<Camera>> open_replay_camera(const Uri& uri) {
  if (auto r = uri.check_keys({"fps", "loop", "pace", "drop", "stall_ms", "stall_at", "black_at",
                               "black_count", "vanish_after"});
      !r) {
    return unexpected<Error>(r.error());
  }
  ReplayCamera::Options o;
  auto fps = uri.get_double("fps", 0, 0, 1000);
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
  if (fs::is_directory(st)) {
    src = FolderSource::open(path);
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
      src = VideoSource::open(path);
    }
  }
  if (!src) return unexpected<Error>(src.error());
  return std::unique_ptr<Camera>(std::make_unique<ReplayCamera>(std::move(*src), o, "replay:" + path));
}

}  // namespace facet::hal
