#include "facet/tracker/track_result.h"

namespace facet::tracker {

std::string_view to_string(TrackState s) {
  switch (s) {
    case TrackState::kSearching: return "searching";
    case TrackState::kTracking: return "tracking";
    case TrackState::kLost: return "lost";
  }
  return "?";
}

const std::array<std::string_view, kNumBlendshapes> kArkitNames = {
    "browDownLeft",      "browDownRight",      "browInnerUp",        "browOuterUpLeft",
    "browOuterUpRight",  "cheekPuff",          "cheekSquintLeft",    "cheekSquintRight",
    "eyeBlinkLeft",      "eyeBlinkRight",      "eyeLookDownLeft",    "eyeLookDownRight",
    "eyeLookInLeft",     "eyeLookInRight",     "eyeLookOutLeft",     "eyeLookOutRight",
    "eyeLookUpLeft",     "eyeLookUpRight",     "eyeSquintLeft",      "eyeSquintRight",
    "eyeWideLeft",       "eyeWideRight",       "jawForward",         "jawLeft",
    "jawOpen",           "jawRight",           "mouthClose",         "mouthDimpleLeft",
    "mouthDimpleRight",  "mouthFrownLeft",     "mouthFrownRight",    "mouthFunnel",
    "mouthLeft",         "mouthLowerDownLeft", "mouthLowerDownRight", "mouthPressLeft",
    "mouthPressRight",   "mouthPucker",        "mouthRight",         "mouthRollLower",
    "mouthRollUpper",    "mouthShrugLower",    "mouthShrugUpper",    "mouthSmileLeft",
    "mouthSmileRight",   "mouthStretchLeft",   "mouthStretchRight",  "mouthUpperUpLeft",
    "mouthUpperUpRight", "noseSneerLeft",      "noseSneerRight",     "tongueOut",
};

int arkit_index(std::string_view name) {
  for (int i = 0; i < kNumBlendshapes; ++i) {
    if (kArkitNames[size_t(i)] == name) return i;
  }
  return -1;
}

}  // namespace facet::tracker
