#include "eval/dlib_reference.h"

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/image_transforms.h>
#include <dlib/opencv.h>

namespace facet::tracker::tools {

struct DlibReference::Impl {
  dlib::frontal_face_detector detector = dlib::get_frontal_face_detector();
  dlib::shape_predictor predictor;
};

DlibReference::DlibReference() : impl_(std::make_unique<Impl>()) {}
DlibReference::~DlibReference() = default;

bool DlibReference::load(const std::string& path, std::string& error) {
  try {
    dlib::deserialize(path) >> impl_->predictor;
  } catch (const std::exception& e) {
    error = "dlib: cannot load '" + path + "': " + e.what();
    return false;
  }
  return true;
}

std::vector<cv::Rect2f> DlibReference::detect(const cv::Mat& bgr) {
  dlib::cv_image<dlib::bgr_pixel> img(cvIplImage(bgr));
  std::vector<dlib::rectangle> r = impl_->detector(img);
  float k = 1;
  if (r.empty()) {
    dlib::array2d<dlib::bgr_pixel> big;
    dlib::assign_image(big, img);
    dlib::pyramid_up(big);
    r = impl_->detector(big);
    k = 0.5f;
  }
  std::vector<cv::Rect2f> out;
  for (const auto& d : r)
    out.emplace_back(float(d.left()) * k, float(d.top()) * k, float(d.width()) * k, float(d.height()) * k);
  return out;
}

std::vector<float> DlibReference::predict(const cv::Mat& bgr, const cv::Rect2f& b) {
  dlib::cv_image<dlib::bgr_pixel> img(cvIplImage(bgr));
  const dlib::rectangle r(long(std::lround(b.x)), long(std::lround(b.y)), long(std::lround(b.x + b.width - 1)),
                          long(std::lround(b.y + b.height - 1)));
  const dlib::full_object_detection s = impl_->predictor(img, r);
  std::vector<float> out(136);
  for (unsigned i = 0; i < 68 && i < s.num_parts(); ++i) {
    out[2 * i] = float(s.part(i).x());
    out[2 * i + 1] = float(s.part(i).y());
  }
  return out;
}

cv::Rect2f DlibReference::box_for(const cv::Mat& bgr, const std::vector<float>& t, bool& detected) {
  float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
  for (size_t i = 0; i < 68; ++i) {
    x0 = std::min(x0, t[2 * i]), x1 = std::max(x1, t[2 * i]);
    y0 = std::min(y0, t[2 * i + 1]), y1 = std::max(y1, t[2 * i + 1]);
  }
  const cv::Rect2f l(x0, y0, x1 - x0, y1 - y0);
  float best = 0;
  cv::Rect2f pick;
  for (const cv::Rect2f& b : detect(bgr)) {
    const float in = (b & l).area(), iou = in / (b.area() + l.area() - in);
    if (iou > best) best = iou, pick = b;
  }
  detected = best > 0;
  if (detected) return pick;
  const float w = 1.047f * l.width, h = 1.076f * l.height;
  const float cx = l.x + 0.5f * l.width, cy = l.y + 0.5f * l.height - 0.083f * l.height;
  return {cx - 0.5f * w, cy - 0.5f * h, w, h};
}

}  // namespace facet::tracker::tools
