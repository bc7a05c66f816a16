#pragma once
// facet-eval synthetic --per-user's label-error split (issue 34, docs/per-user.md "What the labels'
// error is made of"): a face's captured points (or training labels) against the render's truth,
// split into what all its frames share and what they do not.
//
// Each frame's error r_i = label_i − truth_i is taken in the frame's truth-normalised frame: rotated
// so that the truth's outer eye corners (36 → 45) lie on +x and divided by their distance, so that
// mean_k |r_ik| is the frame's NME exactly (× 100, %). Then per landmark k:
//   bias       b_k     = mean over the face's frames of r_ik (one offset for the face, all frames);
//   condition  c_jk    = mean over the frames of condition j (one prompt: one pose or expression)
//                        of r_ik − b_k (what that pose or expression adds, the same in its frames);
//   noise      n_ik    = r_ik − b_k − c_{j(i)k} (what differs between frames of one condition).
// The squares add up exactly (Σ|r|² = Σ|b|² + Σ|c|² + Σ|n|² over frames); the NMEs of the parts do not
// (a norm's mean), so both are reported. An automatic relabelling from the same detector can remove
// n (averaging the frames of a condition, a prior that ties them) and, by ties across conditions,
// part of c; b is common to every frame and no fit to those points can see it.
// Thread safety: pure functions.

#include <array>
#include <span>
#include <string>
#include <vector>

#include "facet/tracker/dde_shape.h"

namespace facet::tracker::tools {

// The 68-point groups: jaw 0–16, brows 17–26, nose 27–35, eyes 36–47, mouth 48–67; kAll first.
enum LandmarkGroup { kAll = 0, kJaw, kBrows, kNose, kEyes, kMouth, kNumGroups };
const char* landmark_group_name(int group);
bool in_landmark_group(int group, int landmark);

struct LabelErrorPart {
  double nme = 0;                  // mean |r|, % of the outer-eye distance
  double bias_nme = 0;             // mean |b| (the labels truth + b)
  double condition_nme = 0;        // mean |c|
  double noise_nme = 0;            // mean |n|
  double without_noise_nme = 0;    // mean |b + c| (the labels with n removed)
  double bias_sq = 0, condition_sq = 0, noise_sq = 0;  // shares of mean |r|², 0–1, summing to 1
};

struct LabelErrorSplit {
  std::array<LabelErrorPart, kNumGroups> groups;
  // Per frame, in image px: truth + the parts kept (the bench's oracles: "bias" = truth + b,
  // "systematic" = truth + b + c, each mapped back into the frame).
  std::vector<Landmarks2d> truth_plus_bias, truth_plus_systematic;
};

// `labels`, `truth` and `condition` (any id per frame; frames of one id are one condition) of equal
// size ≥ 1. Throws std::invalid_argument otherwise.
LabelErrorSplit split_label_error(std::span<const Landmarks2d> labels, std::span<const Landmarks2d> truth,
                                  std::span<const std::string> condition);

// Averages the groups of several faces' splits (each face one weight).
std::array<LabelErrorPart, kNumGroups> mean_label_error(std::span<const LabelErrorSplit> faces);

// "group=jaw nme=…% bias=…% condition=…% noise=…% without_noise=…% sq_bias=…% sq_condition=…% sq_noise=…%"
std::string describe(const LabelErrorPart& p, int group);

}  // namespace facet::tracker::tools
