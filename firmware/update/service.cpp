#include "facet/firmware/update/service.h"

#include "facet/firmware/log.h"

namespace facet::firmware::update {

UpdateService::UpdateService(std::unique_ptr<UpdateDevice> dev, int healthy_after_s)
    : dev_(std::move(dev)),
      installer_(dev_->slots, dev_->policy),
      dfu_(installer_, "dfu"),
      control_(installer_, "control channel"),
      health_(int64_t(healthy_after_s) * 1'000'000'000) {}

Result<std::unique_ptr<UpdateService>> UpdateService::open(const BoardProfile& board) {
  auto dev = open_update_device(board);
  if (!dev) return unexpected<Error>(dev.error());
  return std::unique_ptr<UpdateService>(new UpdateService(std::move(*dev), board.update->healthy_after_s));
}

std::unique_ptr<UpdateService> UpdateService::start_logged(const BoardProfile& board) {
  if (!board.update) return nullptr;
  auto u = open(board);
  if (!u) {
    FACET_LOG_WARN("%s (updates are off for this run)", u.error().message.c_str());
    return nullptr;
  }
  auto c = (*u)->on_start();
  if (!c) {
    FACET_LOG_WARN("update: boot selection: %s", c.error().message.c_str());
  } else if (c->slot < 0) {
    FACET_LOG_ERROR("update: %s: flash a signed image over USB (dfu-util or facetctl flash; docs/updates.md)",
                    c->why.c_str());
  } else {
    FACET_LOG_INFO("update: %s", c->why.c_str());
  }
  return std::move(*u);
}

Result<BootChoice> UpdateService::on_start() {
  auto id = current_boot_id();
  if (!id) return unexpected<Error>(id.error());
  auto c = select_boot(dev_->slots, *id);
  if (!c) return c;
  installer_.set_booted(c->slot);
  std::lock_guard lock(mu_);
  choice_ = *c;
  return c;
}

bool UpdateService::on_trial() const {
  std::lock_guard lock(mu_);
  return choice_ && choice_->trial && !marked_;
}

bool UpdateService::observe_health(int64_t now_ns, const HealthSample& sample) {
  if (!on_trial()) return false;
  if (!health_.observe(now_ns, sample)) return false;
  auto m = mark_good(dev_->slots);
  if (!m) {
    FACET_LOG_ERROR("update: marking the booted slot good: %s", m.error().message.c_str());
    return false;
  }
  std::lock_guard lock(mu_);
  marked_ = true;
  return true;
}

nlohmann::json UpdateService::status_json() const {
  using nlohmann::json;
  json j;
  {
    std::lock_guard lock(mu_);
    if (choice_) {
      j["booted"] = choice_->slot < 0 ? std::string("recovery") : std::string(1, slot_letter(choice_->slot));
      j["trial"] = choice_->trial && !marked_;
      j["boot_decision"] = choice_->why;
    }
  }
  BootStateStore store(*dev_->slots.state);
  auto r = store.load();
  if (r && *r) {
    const BootRecord& b = **r;
    j["active"] = std::string(1, slot_letter(b.active));
    j["tries_left"] = b.tries_left;
    j["sequence"] = b.sequence;
    json slots = json::array();
    for (int s = 0; s < 2; ++s) {
      slots.push_back({{"slot", std::string(1, slot_letter(s))},
                       {"state", std::string(to_string(b.slots[s].state))},
                       {"version", b.slots[s].version.to_string()},
                       {"bytes", b.slots[s].size},
                       {"sha256", hex(b.slots[s].sha256)}});
    }
    j["slots"] = slots;
  }
  if (auto li = installer_.last_install())
    j["last_install"] = {{"slot", std::string(1, slot_letter(li->slot))}, {"version", li->version.to_string()}, {"bytes", li->payload_bytes}};
  if (auto e = installer_.last_error()) j["last_error"] = e->to_string();
  j["installing"] = installer_.active();
  return j;
}

}  // namespace facet::firmware::update
