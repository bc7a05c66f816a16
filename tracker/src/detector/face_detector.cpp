#include "facet/tracker/face_detector.h"

#include <algorithm>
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

Result<std::vector<FaceBox>> FaceDetector::detect(const hal::LumaView& image) {
  if (image.empty()) return fail(EINVAL, "detector: empty image");
  Impl& d = *impl_;
  const cv::Mat full(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.data),
                     size_t(image.stride));
  double k = 1 / std::max(1.0, d.options.downscale);
  if (image.width * k > d.options.max_width) k = double(d.options.max_width) / image.width;
  if (k < 1) {
    cv::resize(full, d.small, cv::Size(), k, k, cv::INTER_AREA);
  } else {
    full.copyTo(d.small);
  }
  d.found.clear();
  try {
    d.cascade.detectMultiScale(d.small, d.found, d.options.scale_step, d.options.min_neighbors, 0,
                               cv::Size(d.options.min_face_px, d.options.min_face_px));
  } catch (const cv::Exception& e) {
    return fail(EINVAL, std::string("detector: ") + e.what());
  }
  std::vector<FaceBox> out;
  for (const cv::Rect& r : d.found)
    out.push_back({float(r.x / k), float(r.y / k), float(r.width / k), float(r.height / k)});
  std::stable_sort(out.begin(), out.end(), [](const FaceBox& a, const FaceBox& b) { return a.w * a.h > b.w * b.h; });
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
