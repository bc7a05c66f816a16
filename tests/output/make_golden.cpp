// Writes the golden packets of the output tests into a folder:
//   build/tests/output_make_golden tests/output/golden
// The files are committed; the tests compare the encoders against them and parse_golden.py
// decodes them independently. Rebuild them only when a layout change is intended.
#include <cstdio>
#include <fstream>
#include <string>

#include "facet/output/hid.h"
#include "facet/output/ifm.h"
#include "facet/output/opentrack.h"
#include "facet/output/osf.h"
#include "facet/output/vmc.h"
#include "pose_fixtures.h"

using namespace facet;
using namespace facet::output;

namespace {

bool write_file(const std::string& path, const void* data, size_t n) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(static_cast<const char*>(data), std::streamsize(n));
  if (!f) {
    std::fprintf(stderr, "cannot write %s\n", path.c_str());
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "--help") {
    std::printf("usage: output_make_golden DIR\nWrites the golden packets of tests/output into DIR.\n");
    return argc == 2 ? 0 : 2;
  }
  const std::string dir = argv[1];
  tracker::TrackResult r = test::golden_result();
  int files = 0;
  {
    PoseConverter c;
    HeadPose p = c.convert(r);
    auto b = hid::encode_tracking_report(r, p);
    if (!write_file(dir + "/hid_report1.bin", b.data(), b.size())) return 1;
    ++files;
    auto h = hid::encode_head_tracker_input(hid::to_android_axes(to_rotation_vector(p.rotation)),
                                            {0.5, -0.25, 0.125}, 2);
    if (!write_file(dir + "/hid_head_tracker3.bin", h.data(), h.size())) return 1;
    ++files;
  }
  {
    PoseConverter c;
    HeadPose p = c.convert(r);
    auto o = opentrack::encode(p);
    if (!write_file(dir + "/opentrack.bin", o.data(), o.size())) return 1;
    auto shape = osf::FaceShape::load("");
    if (!shape) {
      std::fprintf(stderr, "%s\n", shape.error().message.c_str());
      return 1;
    }
    auto f = osf::encode(r, p, test::kGoldenUnixTime, 0, shape->points(p.blendshapes));
    if (!write_file(dir + "/osf.bin", f.data(), f.size())) return 1;
    std::string i1 = ifm::encode(p, false), i2 = ifm::encode(p, true);
    if (!write_file(dir + "/ifm.txt", i1.data(), i1.size())) return 1;
    if (!write_file(dir + "/ifm_v2.txt", i2.data(), i2.size())) return 1;
    auto bundles = vmc::encode(r, p, vmc::Options{}, vmc::relative_time_s(r.capture_ns));
    for (size_t k = 0; k < bundles.size(); ++k)
      if (!write_file(dir + "/vmc_" + std::to_string(k) + ".bin", bundles[k].data(), bundles[k].size()))
        return 1;
    files += 4 + int(bundles.size());
  }
  std::printf("files=%d dir=%s\n", files, dir.c_str());
  return 0;
}
