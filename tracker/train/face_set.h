#pragma once
// A face folder in the landmarks.tsv + images/ format (shared/data/README.md): reading, and writing
// predictions in the same layout so any script (shared/tools/score_nme.py) can score them.
// Uses OpenCV (image decoding); training and tools only, not the runtime.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "facet/hal/error.h"

namespace facet::tracker::train {

struct FaceSet {
  std::string header;                       // the header line, kept for predictions
  std::vector<std::string> names;           // image stems
  std::vector<std::string> meta;            // "source\torig_file\tcrop_scale" per face
  std::vector<std::vector<float>> landmarks;  // 136 floats per face, crop pixels
  std::vector<cv::Mat> images;              // BGR 8-bit (empty when not loaded)
};

// Reads DIR/landmarks.tsv and, when `load_images`, DIR/images/<name>.jpg (colour).
Result<FaceSet> load_face_set(const std::string& dir, bool load_images);

// Writes one line per face with `points` (136 floats each; a face with an empty vector is skipped).
Result<void> write_predictions(const std::string& path, const FaceSet& set,
                               const std::vector<std::vector<float>>& points);

// NME (percent of the outer-eye-corner distance 36–45 of `truth`) of 68-point shapes.
double nme_percent(const std::vector<float>& truth, const std::vector<float>& pred);

}  // namespace facet::tracker::train
