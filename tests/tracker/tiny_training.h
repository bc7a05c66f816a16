#pragma once
// Training options for the tests' tiny cascades (synthetic_faces.h sets, DDE spaces): small enough
// to train in well under a second, big enough that every stage lowers the error.

#include "train/trainer.h"

namespace facet::test {

inline tracker::train::TrainOptions tiny_train_options() {
  tracker::train::TrainOptions o;
  o.stages = 4;
  o.ferns = 30;
  o.depth = 4;
  o.points = 80;
  o.beta = 20;
  o.threads = 2;
  o.seed = 5;
  return o;
}

}  // namespace facet::test
