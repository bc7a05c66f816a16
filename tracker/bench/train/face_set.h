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
// Reads one file in the landmarks.tsv layout (e.g. a predictions file), without images.
Result<FaceSet> read_landmarks_file(const std::string& tsv);

// Writes one line per face with `points` (136 floats each; a face with an empty vector is skipped).
Result<void> write_predictions(const std::string& path, const FaceSet& set,
                               const std::vector<std::vector<float>>& points);

// NME (percent of the outer-eye-corner distance 36–45 of `truth`) of 68-point shapes.
double nme_percent(const std::vector<float>& truth, const std::vector<float>& pred);

// Where a predictor's error is, over a set of faces (each term in percent of the face's outer-eye
// distance, averaged over faces and the group's points): the iBUG-68 groups; the jaw's error split
// along and across its contour (the truth's tangent at each point, central differences); and the
// mean signed offset of all 68 points in the face's frame (x along the eye line 36 -> 45, y
// perpendicular to it, down the face), which a symmetric predictor cannot learn when the
// annotation has one (mirrored training copies cancel it).
struct GroupErrors {
  double jaw = 0, brows = 0, nose = 0, eyes = 0, mouth_outer = 0, mouth_inner = 0;
  double jaw_along = 0, jaw_across = 0;
  double offset_x = 0, offset_y = 0;
  size_t faces = 0;
};
// Faces with an empty prediction are left out.
GroupErrors group_errors(const std::vector<std::vector<float>>& truth, const std::vector<std::vector<float>>& pred);
std::string describe(const GroupErrors& g);  // "jaw=.. brows=.. ... offset_y=.. n=.."

}  // namespace facet::tracker::train
