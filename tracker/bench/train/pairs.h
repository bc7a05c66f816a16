#pragma once
// Guess-truth training pairs for the ESR (2D landmark) parametrisation, and the measured relation
// between detector boxes and faces that places initial shapes (regressor.h: BoxToShape).
//
// A pair = (image, truth, initial guess, photometric augmentation). Initial guesses imitate what
// the runtime starts from: a detector box placing the mean shape (or another face's shape, ESR), with
// the box-to-face spread measured on the training crops; and, for tracking, the true shape with a
// small similarity jitter (the previous frame's result).

#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "model/dde_space.h"
#include "facet/tracker/face_detector.h"
#include "facet/tracker/regressor.h"
#include "trainer.h"

namespace facet::tracker::train {

FaceBox landmark_bbox(std::span<const float> pts);

// Box relations measured on faces with a detection: medians and spreads.
struct BoxStats {
  BoxToShape box_to_shape;         // detector box -> mean-shape placement
  BoxToShape landmark_box_to_box;  // landmark box -> detector box
  float sigma_log_scale = 0, sigma_dx = 0, sigma_dy = 0, sigma_rot = 0;  // placement spread
  int measured = 0;
};
BoxStats measure_boxes(const std::vector<std::vector<float>>& truth,
                       const std::vector<std::optional<FaceBox>>& detections,
                       std::span<const float> mean_shape);

struct PairOptions {
  int oversample = 10;          // pairs per image
  // When not empty: pairs for image i (overrides `oversample`; e.g. fewer for profiled views).
  std::vector<int> per_image_oversample;
  float p_other_shape = 0.5f;   // initial shape from another face (else the mean shape)
  float p_tracking = 0.2f;      // initial = truth with a small jitter (tracking case)
  float track_jitter = 0.03f;   // σ of its scale (log), translation (box units), rotation (rad)
  // Tracking pairs' shape error: the start is the truth moved towards another face's shape by
  // m ~ U(0, track_shape_mix) (normalised shapes), so the cascade also learns to stay put, or
  // move a little, from a start that is nearly right in a face-like way. 0 = the truth's own shape.
  float track_shape_mix = 0;
  // When image i has a given start (e.g. another cascade's out-of-fold prediction for it), a
  // share p_given of its pairs start there, jittered by given_jitter as the tracking pairs are: a
  // refinement cascade then learns the errors that cascade really makes on unseen faces.
  std::vector<std::vector<float>> given_start;
  float p_given = 0;
  float given_jitter = 0.02f;
  float spread = 1.0f;          // detector-case jitter = spread × the measured σ
  float p_blur = 0.25f;         // use the blurred copy of the image
  float p_photo = 0.7f;         // apply gain/gamma/bias
  float gain_lo = 0.7f, gain_hi = 1.3f, log_gamma = 0.3f, bias = 15.f;
  float p_noise = 0.3f, noise_max = 4.f;  // Gaussian noise σ ~ U(0, noise_max) grey levels
  uint64_t seed = 1;
};
std::string describe(const PairOptions& o);
// Its photometric part alone (blur, gain, gamma, bias, noise).
std::string describe_photometric(const PairOptions& o);

// The detector case's initial placement: the measured box -> shape mapping with spread × the
// measured σ of scale, offset and rotation.
Similarity detector_case_placement(const FaceBox& box, const BoxStats& stats, float spread, std::mt19937_64& rng,
                                   std::normal_distribution<float>& g);
// Photometric augmentation of a pair on image `image` of n (blurred copy, gain/gamma/bias, noise).
void augment(TrainSample& s, size_t image, size_t n, const PairOptions& o, std::mt19937_64& rng,
             std::uniform_real_distribution<float>& u01);

// Pairs for images [0, n): image i has truth[i] and box[i]; its blurred copy is image i + n.
std::vector<TrainSample> landmark_pairs(const std::vector<std::vector<float>>& truth,
                                        const std::vector<FaceBox>& box, std::span<const float> mean,
                                        const BoxStats& stats, const PairOptions& opt);

// DDE guess-truth pairs (DdeSpace states; survey §4.2). Per pair, from the face's fitted state:
//  - identity (p_identity): the truth takes another face's u (or, half of those, u = 0: the runtime
//    start) and its D is recomputed so the truth still lands on the annotation; the guess keeps the
//    old D (the survey's Figure 4 case);
//  - then the guess is either the detector case (p_box): the pose of the mean shape placed in the
//    face's box (detector_case_placement), e = 0, D = 0; or a perturbation of the truth: rotation
//    (head frame, σ rot_sigma rad per axis), translation (image plane σ trans_sigma × face width,
//    depth log-σ depth_sigma), expression (p_expression: another face's e) and displacements
//    (p_displacement: another face's D scaled by the face-size ratio);
//  - photometric augmentation as landmark_pairs.
// Both states carry the face's f and (possibly swapped) u, which the regressor does not change.
struct DdePairOptions {
  float p_identity = 0.5f, p_box = 0.4f, p_expression = 0.5f, p_displacement = 0.3f;
  float rot_sigma = 0.08f, trans_sigma = 0.04f, depth_sigma = 0.05f;
};
std::string describe(const DdePairOptions& o);

// `states[i]` is image i's fitted state (landmarks(states[i]) == truth[i]); oversample, spread,
// photometric options and seed from `opt`.
std::vector<TrainSample> dde_pairs(const DdeSpace& space, const std::vector<std::vector<float>>& states,
                                   const std::vector<std::vector<float>>& truth, const std::vector<FaceBox>& box,
                                   std::span<const float> mean, const BoxStats& stats, const PairOptions& opt,
                                   const DdePairOptions& dde);

}  // namespace facet::tracker::train

namespace facet::tracker::train {
// The detection that overlaps the landmarks' box best (IoU ≥ 0.25), as in the dlib protocol of
// shared/notes/ert-same-data.md; nullopt when there is none.
std::optional<FaceBox> detect_face_for(FaceDetector& detector, const hal::LumaView& grey,
                                       std::span<const float> truth, int* faces_seen = nullptr);
}  // namespace facet::tracker::train

namespace facet::tracker::train {

// The images a landmark cascade trains on, as facet-train prepares them: the faces' grey crops,
// then their mirrors (when asked), then a blurred copy (σ 1.2 px) of each of those (image i's is
// i + count()); the detector's box on every unblurred image (the landmark box mapped by the
// measured landmark-box → box relation where the detector found none), the Procrustes mean shape
// and the box statistics. `views` point into `grey` (keep the struct where it is once made).
struct TrainingImages {
  std::vector<cv::Mat> grey;
  std::vector<hal::LumaView> views;
  std::vector<std::vector<float>> truth;  // 136 floats per unblurred image
  std::vector<FaceBox> boxes;             // per unblurred image
  std::vector<float> mean;
  BoxStats stats;
  int detected = 0;
  size_t count() const { return truth.size(); }
};

// `bgr[i]` (8-bit BGR) with its 68 points `landmarks[i]` (136 floats, px). Fails when the sizes
// differ or the detector finds fewer than 10 faces (the box relation cannot be measured).
Result<void> prepare_training_images(const std::vector<cv::Mat>& bgr, const std::vector<std::vector<float>>& landmarks,
                                     bool mirror, FaceDetector& detector, TrainingImages& out);

}  // namespace facet::tracker::train
