// facet-cost: the repeatable cost figure of the fixed-point regressor (issue 5): runs the
// fixed-point cascade (1 start, as while tracking) on every frame of a clip dump written by
// `facet-bench --dump-clip FILE`, so that callgrind counts instructions per tracked frame:
//   valgrind --tool=callgrind --toggle-collect='facet::tracker::FixedRegressor::run_median*'
//     build/bin/facet-cost FILE [QMODEL [FRAMES]]    (one command line)
// Links only the regressor core (no OpenCV: valgrind 3.19 cannot run libhwy's static init, which
// OpenCV's image codecs pull in). Summary last on stdout: frames=<n> checksum=<xor of the results>.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "facet/tracker/fixed_regressor.h"

using namespace facet;
using namespace facet::tracker;

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0) {
    std::printf("usage: facet-cost CLIP_DUMP [QMODEL [FRAMES]]   (see the comment at the top of facet_cost.cpp)\n");
    return argc < 2 ? 2 : 0;
  }
  auto model = load_fixed_regressor(argc > 2 && *argv[2] ? argv[2] : default_fixed_regressor_path());
  if (!model) {
    std::fprintf(stderr, "facet-cost: %s\n", model.error().message.c_str());
    return 1;
  }
  std::FILE* in = std::fopen(argv[1], "rb");
  char magic[6];
  int32_t hdr[3];
  if (!in || std::fread(magic, 1, 6, in) != 6 || std::memcmp(magic, "FCLIP1", 6) != 0 || std::fread(hdr, 4, 3, in) != 3 ||
      hdr[0] <= 0 || hdr[1] <= 0) {
    std::fprintf(stderr, "facet-cost: '%s' is not a facet-bench clip dump\n", argv[1]);
    return 1;
  }
  const FixedRegressor reg(std::move(*model));
  RegressorWorkspace ws;
  ws.prepare(reg.model(), 1);
  std::vector<uint8_t> grey(size_t(hdr[0]) * size_t(hdr[1]));
  std::vector<float> start(2 * kNumLandmarks), out(2 * kNumLandmarks);
  uint32_t checksum = 0;
  int frames = 0;
  const int limit = argc > 3 ? std::atoi(argv[3]) : hdr[2];
  for (int i = 0; i < hdr[2] && i < limit; ++i) {
    if (std::fread(grey.data(), 1, grey.size(), in) != grey.size() || std::fread(start.data(), 4, start.size(), in) != start.size())
      break;
    const hal::LumaView view{grey.data(), hdr[0], hdr[1], hdr[0]};
    reg.run_median(view, start, 1, out, ws);
    for (float v : out) checksum ^= uint32_t(to_q16(v));
    ++frames;
  }
  std::fclose(in);
  std::printf("frames=%d checksum=%08x\n", frames, checksum);
  return frames > 0 ? 0 : 1;
}
