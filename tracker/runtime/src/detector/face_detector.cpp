#include "facet/tracker/face_detector.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>

namespace facet::tracker {

struct FaceDetector::Impl {
  cv::CascadeClassifier cascade;
  DetectorOptions options;
  std::string path;
  cv::Mat small;
  std::vector<cv::Rect> found;
};

FaceDetector::FaceDetector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FaceDetector::FaceDetector(FaceDetector&&) noexcept = default;
FaceDetector& FaceDetector::operator=(FaceDetector&&) noexcept = default;
FaceDetector::~FaceDetector() = default;

const std::string& FaceDetector::cascade_path() const { return impl_->path; }

Result<FaceDetector> FaceDetector::create(const DetectorOptions& options) {
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->path = options.cascade_path;
  if (impl->path.empty()) {
    for (const char* p : {"/usr/share/opencv4/haarcascades/haarcascade_frontalface_alt2.xml",
                          "/usr/share/opencv4/lbpcascades/lbpcascade_frontalface_improved.xml"}) {
      if (std::filesystem::exists(p)) {
        impl->path = p;
        break;
      }
    }
    if (impl->path.empty()) return fail(ENOENT, "detector: no frontal-face cascade under /usr/share/opencv4 (install opencv-data)");
  }
  try {
    if (!impl->cascade.load(impl->path)) return fail(EINVAL, "detector: cannot load cascade '" + impl->path + "'");
  } catch (const cv::Exception& e) {
    return fail(EINVAL, "detector: cascade '" + impl->path + "': " + e.what());
  }
  return FaceDetector(std::move(impl));
}

namespace {

// The cascade on `region` (a view into the frame at frame offset ox, oy) shrunk by k (≤ 1), faces
// of min_px..max_px shrunk pixels (max_px 0: no limit), appended to `out` in frame pixels.
Result<void> run_cascade(cv::CascadeClassifier& cascade, const cv::Mat& region, int ox, int oy, double k,
                         int min_px, int max_px, const DetectorOptions& o, cv::Mat& small,
                         std::vector<cv::Rect>& found, std::vector<FaceBox>& out) {
  if (k < 1) {
    // A region that shrinks to nothing (a 1-pixel-high frame) holds no face; resize would throw.
    if (cvRound(region.cols * k) < 1 || cvRound(region.rows * k) < 1) return {};  // resize's rounding
    cv::resize(region, small, cv::Size(), k, k, cv::INTER_AREA);
  } else {
    region.copyTo(small);
    k = 1;
  }
  found.clear();
  try {
    cascade.detectMultiScale(small, found, o.scale_step, o.min_neighbors, 0, cv::Size(min_px, min_px),
                             cv::Size(max_px, max_px));
  } catch (const cv::Exception& e) {
    return fail(EINVAL, std::string("detector: ") + e.what());
  }
  // The shrunk image's size may round: map by its actual scale, not k.
  const double sx = double(region.cols) / small.cols, sy = double(region.rows) / small.rows;
  for (const cv::Rect& r : found)
    out.push_back({float(ox + r.x * sx), float(oy + r.y * sy), float(r.width * sx), float(r.height * sy)});
  std::stable_sort(out.begin(), out.end(), [](const FaceBox& a, const FaceBox& b) { return a.w * a.h > b.w * b.h; });
  return {};
}

cv::Mat wrap(const hal::LumaView& image) {
  return cv::Mat(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.data), size_t(image.stride));
}

}  // namespace

Result<std::vector<FaceBox>> FaceDetector::detect(const hal::LumaView& image) {
  if (image.empty()) return fail(EINVAL, "detector: empty image");
  Impl& d = *impl_;
  double k = 1 / std::max(1.0, d.options.downscale);
  if (image.width * k > d.options.max_width) k = double(d.options.max_width) / image.width;
  std::vector<FaceBox> out;
  auto r = run_cascade(d.cascade, wrap(image), 0, 0, k, d.options.min_face_px, 0, d.options, d.small, d.found, out);
  if (!r) return unexpected(r.error());
  return out;
}

Result<std::vector<FaceBox>> FaceDetector::detect_near(const hal::LumaView& image, const FaceBox& last) {
  if (image.empty()) return fail(EINVAL, "detector: empty image");
  if (!(last.w > 0 && last.h > 0)) return fail(EINVAL, "detector: detect_near box of non-positive size");
  Impl& d = *impl_;
  const DetectorOptions& o = d.options;
  const double side = std::max(last.w, last.h);
  const double m = o.near_margin * side;
  const int x0 = std::max(0, int(std::floor(last.x - m))), y0 = std::max(0, int(std::floor(last.y - m)));
  const int x1 = std::min(image.width, int(std::ceil(last.x + last.w + m)));
  const int y1 = std::min(image.height, int(std::ceil(last.y + last.h + m)));
  std::vector<FaceBox> out;
  if (x1 - x0 < 2 || y1 - y0 < 2) return out;  // the box lies outside the frame
  const double k = std::min(1.0, o.near_face_px / side);
  const int min_px = std::max(o.min_face_px, int(std::lround(o.near_min_scale * side * k)));
  const int max_px = std::max(min_px + 1, int(std::lround(o.near_max_scale * side * k)));
  const cv::Mat region = wrap(image)(cv::Rect(x0, y0, x1 - x0, y1 - y0));
  if (std::min(region.cols, region.rows) * k < min_px) return out;  // cut by the frame edge below a face
  auto r = run_cascade(d.cascade, region, x0, y0, k, min_px, max_px, o, d.small, d.found, out);
  if (!r) return unexpected(r.error());
  return out;
}

float box_iou(const FaceBox& a, const FaceBox& b) {
  const float x0 = std::max(a.x, b.x), y0 = std::max(a.y, b.y);
  const float x1 = std::min(a.x + a.w, b.x + b.w), y1 = std::min(a.y + a.h, b.y + b.h);
  const float inter = std::max(0.f, x1 - x0) * std::max(0.f, y1 - y0);
  const float uni = a.w * a.h + b.w * b.h - inter;
  return uni > 0 ? inter / uni : 0.f;
}

}  // namespace facet::tracker
