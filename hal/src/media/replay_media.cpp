// The loadable module facet_hal_media: the replay camera's video-file and image-folder sources,
// decoded by OpenCV's videoio (FFmpeg backend) and imgcodecs. Kept out of facet_hal so that a
// process that never replays a video or an image folder does not load their ~200 libraries
// (replay_source.h, facet/hal/module.h). Built against the same headers as the hal that loads it.

#include <algorithm>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <vector>

#include "../replay_source.h"

namespace facet::hal {
namespace {

namespace fs = std::filesystem;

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
  Result<bool> read(cv::Mat& image) override {
    if (cap_.read(image) && !image.empty()) {
      ++read_;
      return true;
    }
    // The container's frame count is exact for MP4 and an estimate from the duration elsewhere,
    // so a shortfall beyond 1 % (at least 2 frames) is a damaged file, not a rounding.
    const int64_t slack = std::max<int64_t>(1, count_ / 100);
    if (!short_reported_ && count_ > 0 && read_ < count_ - slack) {
      short_reported_ = true;
      return fail(EBADMSG, "replay: '" + path_ + "' ended after " + std::to_string(read_) + " of its " +
                               std::to_string(count_) + " frames (the file is damaged or truncated)");
    }
    return false;
  }
  Result<void> rewind() override {
    cap_.release();
    if (!cap_.open(path_, cv::CAP_FFMPEG)) return fail(EIO, "replay: cannot reopen '" + path_ + "'");
    read_ = 0;
    short_reported_ = false;
    return {};
  }
  double fps() const override { return fps_; }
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
  int64_t read_ = 0;
  bool short_reported_ = false;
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
    if (image.empty()) return fail(EBADMSG, "replay: cannot decode image '" + f + "'");
    return true;
  }
  Result<void> rewind() override {
    next_ = 0;
    return {};
  }
  double fps() const override { return 0; }  // a folder has no rate: the default applies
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

const ReplayMediaApi kApi{kReplayMediaApiVersion, &VideoSource::open, &FolderSource::open};

}  // namespace
}  // namespace facet::hal

extern "C" __attribute__((visibility("default"))) const facet::hal::ReplayMediaApi* facet_hal_media_api() {
  return &facet::hal::kApi;
}
