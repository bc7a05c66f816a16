#pragma once
// The committed tracker/models/face.fmodel, loaded once per test binary.

#include <gtest/gtest.h>

#include "facet/tracker/face_model.h"

namespace facet::tracker::test {

inline const FaceModel& committed_model() {
  static const FaceModel model = [] {
    auto m = FaceModel::load(default_face_model_path());
    if (!m) {
      ADD_FAILURE() << m.error().to_string();
      std::abort();
    }
    return std::move(*m);
  }();
  return model;
}

}  // namespace facet::tracker::test
