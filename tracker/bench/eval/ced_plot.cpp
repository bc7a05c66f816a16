#include "eval/ced_plot.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace facet::tracker::tools {
namespace {

constexpr int kW = 720, kH = 480, kLeft = 70, kRight = 20, kTop = 40, kBottom = 60;
const cv::Scalar kColours[] = {{200, 80, 20}, {30, 30, 200}, {40, 150, 40}, {150, 40, 150}};
const char* kSvgColours[] = {"#1450c8", "#c81e1e", "#289628", "#962896"};

// Polyline of the CED: (nme, fraction ≤ nme) steps, in chart pixels.
std::vector<cv::Point2d> curve_points(std::vector<double> v, double max_nme) {
  std::sort(v.begin(), v.end());
  std::vector<cv::Point2d> p;
  const double pw = kW - kLeft - kRight, ph = kH - kTop - kBottom;
  auto px = [&](double x, double y) { return cv::Point2d(kLeft + pw * std::min(x, max_nme) / max_nme, kTop + ph * (1 - y)); };
  p.push_back(px(0, 0));
  for (size_t i = 0; i < v.size(); ++i) {
    if (v[i] > max_nme) break;
    p.push_back(px(v[i], double(i) / double(v.size())));
    p.push_back(px(v[i], double(i + 1) / double(v.size())));
  }
  size_t within = 0;
  for (double e : v) within += e <= max_nme;
  p.push_back(px(max_nme, v.empty() ? 0 : double(within) / double(v.size())));
  return p;
}

}  // namespace

bool write_ced_plot(const std::string& path, const std::vector<CedCurve>& curves, double max_nme,
                    const std::string& title, std::string& error) {
  const bool svg = path.size() > 4 && path.substr(path.size() - 4) == ".svg";
  const double pw = kW - kLeft - kRight, ph = kH - kTop - kBottom;
  if (svg) {
    std::ofstream f(path);
    if (!f) {
      error = "cannot write '" + path + "'";
      return false;
    }
    f << "<svg xmlns='http://www.w3.org/2000/svg' width='" << kW << "' height='" << kH
      << "' font-family='sans-serif' font-size='13'>\n<rect width='100%' height='100%' fill='white'/>\n";
    f << "<text x='" << kW / 2 << "' y='24' text-anchor='middle' font-size='15'>" << title << "</text>\n";
    for (int i = 0; i <= 10; ++i) {
      const double x = kLeft + pw * i / 10, y = kTop + ph * (1 - i / 10.0);
      f << "<line x1='" << x << "' y1='" << kTop << "' x2='" << x << "' y2='" << kTop + ph << "' stroke='#ddd'/>\n";
      f << "<line x1='" << kLeft << "' y1='" << y << "' x2='" << kLeft + pw << "' y2='" << y << "' stroke='#ddd'/>\n";
      f << "<text x='" << x << "' y='" << kTop + ph + 18 << "' text-anchor='middle'>" << max_nme * i / 10 << "</text>\n";
      f << "<text x='" << kLeft - 8 << "' y='" << y + 4 << "' text-anchor='end'>" << i / 10.0 << "</text>\n";
    }
    f << "<text x='" << kLeft + pw / 2 << "' y='" << kH - 15 << "' text-anchor='middle'>NME (% of outer-eye distance)</text>\n";
    f << "<text x='18' y='" << kTop + ph / 2 << "' transform='rotate(-90 18 " << kTop + ph / 2
      << ")' text-anchor='middle'>fraction of faces</text>\n";
    for (size_t c = 0; c < curves.size(); ++c) {
      f << "<polyline fill='none' stroke-width='2' stroke='" << kSvgColours[c % 4] << "' points='";
      for (const auto& p : curve_points(curves[c].nme, max_nme)) f << p.x << "," << p.y << " ";
      f << "'/>\n<text x='" << kLeft + pw - 10 << "' y='" << kTop + ph - 20 - 18 * double(curves.size() - 1 - c)
        << "' text-anchor='end' fill='" << kSvgColours[c % 4] << "'>" << curves[c].label << "</text>\n";
    }
    f << "</svg>\n";
    if (!f) {
      error = "write failed '" + path + "'";
      return false;
    }
    return true;
  }
  cv::Mat img(kH, kW, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int i = 0; i <= 10; ++i) {
    const int x = int(kLeft + pw * i / 10), y = int(kTop + ph * (1 - i / 10.0));
    cv::line(img, {x, kTop}, {x, int(kTop + ph)}, {220, 220, 220});
    cv::line(img, {kLeft, y}, {int(kLeft + pw), y}, {220, 220, 220});
    char b[16];
    std::snprintf(b, sizeof b, "%g", max_nme * i / 10);
    cv::putText(img, b, {x - 8, int(kTop + ph + 18)}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0});
    std::snprintf(b, sizeof b, "%.1f", i / 10.0);
    cv::putText(img, b, {kLeft - 32, y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0});
  }
  cv::putText(img, "NME (% of outer-eye distance)", {kLeft + int(pw) / 2 - 110, kH - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0});
  cv::putText(img, title, {kLeft, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {0, 0, 0});
  for (size_t c = 0; c < curves.size(); ++c) {
    std::vector<cv::Point> pts;
    for (const auto& p : curve_points(curves[c].nme, max_nme)) pts.emplace_back(int(p.x), int(p.y));
    cv::polylines(img, pts, false, kColours[c % 4], 2, cv::LINE_AA);
    cv::putText(img, curves[c].label, {int(kLeft + pw) - 330, int(kTop + ph) - 20 - 20 * int(curves.size() - 1 - c)},
                cv::FONT_HERSHEY_SIMPLEX, 0.5, kColours[c % 4], 1, cv::LINE_AA);
  }
  if (!cv::imwrite(path, img)) {
    error = "cannot write '" + path + "'";
    return false;
  }
  return true;
}

}  // namespace facet::tracker::tools
