// The calibration's HDMI screen (calibrate_screen.h).
#include "calibrate_screen.h"

#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "facet/firmware/log.h"
#include "facet/output/pose.h"
#include "facet/tracker/face_model.h"
#include "train/user_model.h"
#include "wiring.h"

namespace facet::firmware {

namespace ds = output::display;
using Tone = ds::PromptOverlay::Tone;

namespace {

// The prompts' targets by name, ARKit weights precomputed (made once: no allocation per frame).
struct Target {
  std::string name;
  float yaw = 0, pitch = 0, roll = 0;
  std::array<float, tracker::kNumBlendshapes> weights{};
};
const std::vector<Target>& targets() {
  static const std::vector<Target> t = [] {
    std::vector<Target> out;
    for (const tracker::train::CalibrationPrompt& p : tracker::train::calibration_prompts()) {
      std::array<double, tracker::kNumIctExpressions> ict{};
      for (const auto& [name, w] : p.expression)
        if (const int i = tracker::ict_index(name); i >= 0) ict[size_t(i)] = w;
      out.push_back({p.name, float(p.yaw_deg), float(p.pitch_deg), float(p.roll_deg), tracker::ict_to_arkit(ict)});
    }
    return out;
  }();
  return t;
}

// "look straight ..." → "Look straight ..." into `dst`.
template <size_t N>
void set_sentence(std::array<char, N>& dst, const std::string& s) {
  ds::set_text(dst, s);
  dst[0] = char(std::toupper(static_cast<unsigned char>(dst[0])));
}

}  // namespace

void fill_prompt_overlay(const CalibrationProgress& p, const tracker::TrackResult* r, ds::PromptOverlay& o) {
  o.tone = Tone::kNormal;
  o.show_target = false;
  o.progress = float(p.progress);
  const std::string& s = p.state;
  if (s == "capturing") {
    const bool unguided = p.watch > 0;  // no prompts: the frames watched and those kept of them
    if (unguided) ds::set_text(o.heading, "Calibration  (no prompts)");
    else std::snprintf(o.heading.data(), o.heading.size(), "Calibration  %d / %d", p.prompt_index, p.prompts);
    set_sentence(o.instruction, p.instruction);
    int n = unguided ? std::snprintf(o.detail.data(), o.detail.size(), "watched %d of %d frames, kept %d", p.watched,
                                     p.watch, p.accepted)
                     : std::snprintf(o.detail.data(), o.detail.size(), "accepted %d of %d", p.accepted, p.hold);
    if (r && r->state == tracker::TrackState::kTracking) {
      const output::Quat q{r->rotation[0], r->rotation[1], r->rotation[2], r->rotation[3]};
      const output::EulerDeg e = output::to_euler_deg(output::conjugate(output::kLookingIntoCamera) * output::normalized(q));
      std::snprintf(o.detail.data() + n, o.detail.size() - size_t(n), "   -   you: yaw %ld, pitch %ld, roll %ld",
                    std::lround(e.yaw), std::lround(e.pitch), std::lround(e.roll));  // no "-0"
    } else if (r) {
      std::snprintf(o.detail.data() + n, o.detail.size() - size_t(n), "   -   no face found");
    }
    if (unguided)
      o.progress = float(p.watched) / float(p.watch);
    else if (p.prompts > 0)
      o.progress = float((p.prompt_index - 1 + double(p.accepted) / std::max(1, p.hold)) / p.prompts);
    for (const Target& t : targets())
      if (t.name == p.prompt) {
        o.show_target = true;
        o.target_yaw_deg = t.yaw, o.target_pitch_deg = t.pitch, o.target_roll_deg = t.roll;
        o.target_weights = t.weights;
      }
    return;
  }
  static const char* const kSteps[][2] = {{"looking", "Looking at the captured frames"},
                                          {"fitting", "Fitting your face model"},
                                          {"training", "Training your tracker"},
                                          {"checking", "Checking it on frames held out"}};
  for (int i = 0; i < 4; ++i)
    if (s == kSteps[i][0]) {
      std::snprintf(o.heading.data(), o.heading.size(), "Calibration  step %d of 4  -  %d frames captured", i + 1,
                    p.captured);
      ds::set_text(o.instruction, kSteps[i][1]);
      std::snprintf(o.detail.data(), o.detail.size(), "%.0f %%", 100 * p.progress);
      return;
    }
  // The ends.
  ds::set_text(o.heading, "Calibration");
  o.tone = s == "ok" ? Tone::kGood : Tone::kBad;
  o.progress = s == "ok" ? 1.0f : -1.0f;
  ds::set_text(o.instruction, s == "ok"          ? "Done: facet has learnt your face"
                              : s == "refused"   ? "Refused: the generic model stays"
                              : s == "cancelled" ? "Cancelled"
                                                 : "Failed");
  ds::set_text(o.detail, p.message.empty() ? std::string("nothing was written") : p.message);  // as is: a path
}

CalibrationScreen::CalibrationScreen(std::unique_ptr<output::Sink> sink, bool kms) : sink_(std::move(sink)), kms_(kms) {}

CalibrationScreen::~CalibrationScreen() {
  if (sink_) sink_->close();
}

std::unique_ptr<CalibrationScreen> CalibrationScreen::open(const std::vector<SinkConfig>& sinks) {
  for (const SinkConfig& sc : sinks) {
    if (sc.name != "display" || !sc.enabled) continue;
    auto made = make_sinks({sc});
    if (!made || made->empty()) {
      FACET_LOG_WARN("calibration screen: %s; the prompts are on stderr only",
                     made ? "no display sink" : made.error().message.c_str());
      return nullptr;
    }
    std::unique_ptr<output::Sink> sink = std::move((*made)[0].sink);
    auto* target = dynamic_cast<ds::PromptOverlayTarget*>(sink.get());
    if (!target) {
      FACET_LOG_WARN("calibration screen: the display sink has no prompt overlay; the prompts are on stderr only");
      return nullptr;
    }
    target->enable_prompt_overlay();
    if (auto ok = sink->open(); !ok) {
      FACET_LOG_WARN("calibration screen: sinks.display: %s; the prompts are on stderr only", ok.error().message.c_str());
      return nullptr;
    }
    const bool kms = sc.options.is_object() && sc.options.value("backend", std::string()) == "kms";
    std::unique_ptr<CalibrationScreen> screen(new CalibrationScreen(std::move(sink), kms));
    target->set_prompt_overlay(&screen->overlay_);
    FACET_LOG_INFO("calibration screen: the prompts on the display sink (%s)", kms ? "kms" : "offscreen");
    return screen;
  }
  return nullptr;
}

void CalibrationScreen::attach(CalibrateRequest& rq) {
  rq.on_frame = [this](const hal::FramePtr& f, const tracker::TrackResult& r, const CalibrationProgress& p) {
    show_frame(f, r, p);
  };
  rq.on_progress = [this, before = std::move(rq.on_progress)](const CalibrationProgress& p) {
    if (before) before(p);
    show_progress(p);
  };
}

void CalibrationScreen::publish(const tracker::TrackResult& r, const hal::FramePtr& frame) {
  if (failed_) return;
  if (auto ok = sink_->publish(r, frame); !ok) {  // one warning; the calibration goes on
    FACET_LOG_WARN("calibration screen: %s; the prompts are on stderr only from here", ok.error().message.c_str());
    failed_ = true;
    return;
  }
  ++shown_;
}

void CalibrationScreen::show_frame(const hal::FramePtr& frame, const tracker::TrackResult& r, const CalibrationProgress& p) {
  fill_prompt_overlay(p, &r, overlay_);
  publish(r, frame);
}

void CalibrationScreen::show_progress(const CalibrationProgress& p) {
  if (p.state == "capturing") return;  // shown with each frame
  fill_prompt_overlay(p, nullptr, overlay_);
  publish(tracker::TrackResult{}, nullptr);  // no face: the neutral avatar, no picture
  if (p.finished() && kms_ && !failed_) std::this_thread::sleep_for(std::chrono::milliseconds(kEndHoldMs));
}

}  // namespace facet::firmware
