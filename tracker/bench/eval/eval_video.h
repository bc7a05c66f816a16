#pragma once
// facet-eval video: tracks a clip with the Tracker and compares it with dlib run on every frame.

#include "facet/hal/args.h"

namespace facet::tracker::tools {

using hal::Args;
int run_video(const Args& args);
}  // namespace facet::tracker::tools
