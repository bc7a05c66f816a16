#pragma once
// Test fixtures of the synthetic renderer (eval/eval_synthetic.h): the committed face model's
// profiler and a dev face fitted here, as facet-eval synthetic fits the faces it re-renders.

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <string>

#include "facet/tracker/fitter.h"
#include "model_fixture.h"
#include "test_data.h"
#include "train/face_set.h"
#include "train/profiler.h"

namespace facet::tracker::test {

inline const train::Profiler& profiler() {
  static const train::Profiler p(committed_model());
  return p;
}

struct Source {
  cv::Mat image;
  FitRecord fit;
  Landmarks2d annotation;
};

// A dev face by name, its annotation fitted with the committed model at the default camera.
inline Source dev_face(const std::string& name) {
  const std::string dir = facet::test::data_dir() + "/faces-300w/dev";
  auto set = train::load_face_set(dir, false);
  EXPECT_TRUE(set.has_value());
  Source s;
  for (size_t i = 0; set && i < set->names.size(); ++i) {
    if (set->names[i] != name) continue;
    for (int k = 0; k < kNumLandmarks; ++k)
      s.annotation.col(k) = Eigen::Vector2d(set->landmarks[i][2 * size_t(k)], set->landmarks[i][2 * size_t(k) + 1]);
    s.image = cv::imread(dir + "/images/" + name + ".jpg");
    const PinholeCamera cam;
    auto r = fit_image(committed_model(), FitObservation{s.annotation, cam});
    EXPECT_TRUE(r.has_value());
    if (r) s.fit = fit_record(name, cam, *r);
  }
  return s;
}

}  // namespace facet::tracker::test
