#pragma once
// Cumulative error distribution (CED) chart of per-face NME for one or more methods, written as
// SVG (text) or PNG (OpenCV drawing), chosen by the file extension.

#include <string>
#include <vector>

namespace facet::tracker::tools {

struct CedCurve {
  std::string label;
  std::vector<double> nme;  // per face, percent
};

// x axis 0..max_nme %, y axis 0..1. Returns false with `error` set on failure.
bool write_ced_plot(const std::string& path, const std::vector<CedCurve>& curves, double max_nme,
                    const std::string& title, std::string& error);

}  // namespace facet::tracker::tools
