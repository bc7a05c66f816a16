#pragma once
// Golden-image comparison with a tolerance (llvmpipe rasterises slightly differently across CPUs
// and LLVM versions): a pixel differs when any channel differs by more than `threshold`; images
// match when the share of differing pixels is at most `max_share`.

#include <opencv2/core.hpp>

namespace facet::test {

struct ImageDiff {
  double differing_share = 1;  // 0..1
  int max_channel_delta = 255;
};

inline ImageDiff compare_images(const cv::Mat& a, const cv::Mat& b, int threshold) {
  ImageDiff d;
  if (a.size() != b.size() || a.type() != b.type() || a.empty()) return d;
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  cv::Mat per_pixel = diff.reshape(1, int(diff.total()));  // rows = pixels, cols = channels
  cv::Mat max_c;
  cv::reduce(per_pixel, max_c, 1, cv::REDUCE_MAX);
  double mx = 0;
  cv::minMaxLoc(max_c, nullptr, &mx);
  d.max_channel_delta = int(mx);
  d.differing_share = double(cv::countNonZero(max_c > threshold)) / double(max_c.total());
  return d;
}

}  // namespace facet::test
