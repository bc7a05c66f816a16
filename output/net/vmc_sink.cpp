#include <algorithm>
#include <cmath>

#include "facet/output/vmc.h"
#include "net_sink.h"
#include "osc.h"

namespace facet::output {
namespace vmc {

UnityQuat to_unity(const Quat& rel) {
  Quat q = normalized(rel);
  return {float(q.x), float(-q.y), float(-q.z), float(q.w)};
}

std::string perfect_sync_name(int i) {
  std::string n(tracker::kArkitNames[size_t(i)]);
  if (!n.empty()) n[0] = char(std::toupper(static_cast<unsigned char>(n[0])));
  return n;
}

namespace {

Quat slerp_from_identity(const Quat& q_in, double t) {
  Quat q = normalized(q_in);
  if (q.w < 0) q = {-q.w, -q.x, -q.y, -q.z};
  Vec3 v = to_rotation_vector(q);
  double a = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
  if (a < 1e-12) return {};
  return from_axis_angle(v, a * t);
}

std::vector<uint8_t> bone(const char* name, double local_y_m, const Quat& q) {
  UnityQuat u = to_unity(q);
  return osc::Message("/VMC/Ext/Bone/Pos").s(name).f(0).f(float(local_y_m)).f(0).f(u.x).f(u.y).f(u.z).f(u.w).bytes();
}

}  // namespace

float relative_time_s(int64_t elapsed_ns) {
  if (elapsed_ns < 0) elapsed_ns = 0;
  const int64_t wrap_ns = int64_t(kTimeWrapS) * 1'000'000'000;
  return float(double(elapsed_ns % wrap_ns) * 1e-9);
}

std::vector<std::vector<uint8_t>> encode(const tracker::TrackResult& r, const HeadPose& p,
                                         const Options& o, float time_s) {
  const bool tracking = r.state == tracker::TrackState::kTracking;
  osc::BundleSplitter b(kMaxBundleBytes);
  b.add(osc::Message("/VMC/Ext/OK").i(1).i(3).i(0).i(tracking ? 1 : 0).bytes());
  b.add(osc::Message("/VMC/Ext/T").f(time_s).bytes());
  if (tracking) {
    const Vec3& d = p.offset_mm;
    b.add(osc::Message("/VMC/Ext/Root/Pos").s("root")
              .f(float(-d.x / 1000)).f(float(-d.y / 1000)).f(float(-d.z / 1000))
              .f(0).f(0).f(0).f(1).bytes());
    Quat neck = slerp_from_identity(p.rotation, o.neck_ratio);
    Quat head = normalized(conjugate(neck) * p.rotation);
    b.add(bone("Neck", o.neck_length_m, neck));
    b.add(bone("Head", o.head_length_m, head));
    auto val = [&](const std::string& name, double v) {
      b.add(osc::Message("/VMC/Ext/Blend/Val").s(name).f(float(std::clamp(v, 0.0, 1.0))).bytes());
    };
    if (o.blendshapes != NameSet::kVrm0)
      for (int i = 0; i < tracker::kNumBlendshapes; ++i) val(perfect_sync_name(i), p.blendshapes[size_t(i)]);
    if (o.blendshapes != NameSet::kPerfectSync) {
      auto w = [&](const char* n) { return double(p.blendshapes[size_t(tracker::arkit_index(n))]); };
      const double jaw = w("jawOpen");
      const double round = std::max(w("mouthFunnel"), w("mouthPucker"));
      const double wide = (w("mouthStretchLeft") + w("mouthStretchRight")) / 2;
      val("Blink", (w("eyeBlinkLeft") + w("eyeBlinkRight")) / 2);
      val("Blink_L", w("eyeBlinkLeft"));
      val("Blink_R", w("eyeBlinkRight"));
      val("A", jaw * (1 - round));
      val("I", wide * (1 - jaw));
      val("U", w("mouthPucker") * (1 - jaw));
      val("E", wide * jaw);
      val("O", w("mouthFunnel") * jaw);
      val("Joy", (w("mouthSmileLeft") + w("mouthSmileRight")) / 2);
      val("Angry", (w("browDownLeft") + w("browDownRight")) / 2);
      val("Sorrow", std::max((w("mouthFrownLeft") + w("mouthFrownRight")) / 2, w("browInnerUp") * 0.5));
      val("Fun", (w("cheekSquintLeft") + w("cheekSquintRight")) / 2);
    }
    b.add(osc::Message("/VMC/Ext/Blend/Apply").bytes());
  }
  return b.finish();
}

}  // namespace vmc

namespace {

class VmcSink final : public NetSink {
 public:
  VmcSink(NetOptions n, vmc::Options o) : NetSink("vmc", std::move(n)), o_(o) {}

 public:
  Result<void> open() override {
    has_start_ = false;
    return NetSink::open();
  }

 protected:
  std::vector<std::vector<uint8_t>> encode(const tracker::TrackResult& r,
                                           const HeadPose& pose) override {
    if (!has_start_) {  // the first result after open() is time 0
      start_ns_ = r.capture_ns;
      has_start_ = true;
    }
    return vmc::encode(r, pose, o_, vmc::relative_time_s(r.capture_ns - start_ns_));
  }

 private:
  vmc::Options o_;
  bool has_start_ = false;
  int64_t start_ns_ = 0;
};

}  // namespace

Result<std::unique_ptr<Sink>> make_vmc_sink(const nlohmann::json& options) {
  OptionReader r(options, "sinks.vmc");
  NetOptions n = read_net_options(r, vmc::kDefaultPort);
  vmc::Options o;
  o.neck_ratio = r.get_double("neck_ratio", 0.3, 0, 1);
  const std::string set = r.get_enum("blendshapes", "perfect_sync", {"perfect_sync", "vrm0", "both"});
  o.blendshapes = set == "vrm0" ? vmc::NameSet::kVrm0 : set == "both" ? vmc::NameSet::kBoth : vmc::NameSet::kPerfectSync;
  o.neck_length_m = r.get_double("neck_length_m", 0.10, 0, 0.5);
  o.head_length_m = r.get_double("head_length_m", 0.08, 0, 0.5);
  if (auto e = r.finish(); !e) return unexpected<Error>(e.error());
  return std::unique_ptr<Sink>(std::make_unique<VmcSink>(n, o));
}

}  // namespace facet::output
