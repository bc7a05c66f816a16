#include "eval_video.h"

#include <iostream>

namespace facet::tracker::tools {

int run_video(const Args&) {
  std::cerr << "facet-eval video: not built yet (needs the Tracker, issue 4 phase 2)\n";
  return 1;
}

}  // namespace facet::tracker::tools
