#pragma once
// dlib's 68-point shape_predictor (Debian libdlib-data) as the side-by-side reference of facet-eval,
// initialised the way its model was trained (shared/notes/ert-same-data.md): dlib's HOG frontal
// detector on the image, once more on the image enlarged 2× when it finds nothing, the box that
// overlaps the landmarks' box best; no box: one derived from the ground-truth landmark box (centre
// up by 8.3 % of its height, size 1.047·w × 1.076·h), counted.
// Thread safety: one thread at a time.

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace facet::tracker::tools {

class DlibReference {
 public:
  DlibReference();
  ~DlibReference();
  // Loads the predictor (default /usr/share/dlib/shape_predictor_68_face_landmarks.dat); false +
  // message on failure.
  bool load(const std::string& path, std::string& error);
  // All HOG detections (x, y, w, h) on a BGR image, upsampling 2× when none at 1×.
  std::vector<cv::Rect2f> detect(const cv::Mat& bgr);
  // 68 points (136 floats) on `bgr` in box `b`.
  std::vector<float> predict(const cv::Mat& bgr, const cv::Rect2f& b);
  // Protocol box for a face with ground truth `truth`; `detected` tells whether the HOG found it.
  cv::Rect2f box_for(const cv::Mat& bgr, const std::vector<float>& truth, bool& detected);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace facet::tracker::tools
