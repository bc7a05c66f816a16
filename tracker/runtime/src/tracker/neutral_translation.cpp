#include "facet/tracker/neutral_translation.h"

namespace facet::tracker {

std::array<double, 3> translation_at_focal(const std::array<double, 3>& t, double from_px, double to_px) {
  if (!(from_px > 0) || !(to_px > 0)) return t;
  return {t[0], t[1], t[2] * (to_px / from_px)};
}

void NeutralTranslation::set(const TrackResult& r) {
  t_ = {r.translation_mm[0], r.translation_mm[1], r.translation_mm[2]};
  focal_px_ = r.focal_px;
  has_ = true;
}

std::array<double, 3> NeutralTranslation::offset(const TrackResult& r) {
  if (!has_) return {0, 0, 0};
  if (r.focal_px > 0 && r.focal_px != focal_px_) {
    t_ = translation_at_focal(t_, focal_px_, r.focal_px);
    focal_px_ = r.focal_px;
  }
  return {r.translation_mm[0] - t_[0], r.translation_mm[1] - t_[1], r.translation_mm[2] - t_[2]};
}

}  // namespace facet::tracker
