#pragma once
// facet-eval video: tracks a clip with the Tracker and compares it with dlib run on every frame.

#include "tools/cli.h"

namespace facet::tracker::tools {
int run_video(const Args& args);
}  // namespace facet::tracker::tools
