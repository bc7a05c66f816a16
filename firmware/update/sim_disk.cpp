#include "facet/firmware/update/sim_disk.h"

#include <algorithm>
#include <cstring>

namespace facet::firmware::update {

void PowerSwitch::arm(uint64_t k, bool random, uint64_t seed) {
  cut_at_ = k;
  random_ = random;
  rng_.seed(seed);
  ops_ = 0;
  off_ = false;
}

void PowerSwitch::power_on() {
  off_ = false;
  cut_at_ = 0;
  ops_ = 0;
}

bool PowerSwitch::step() {
  if (off_) return false;
  ++ops_;
  return !(cut_at_ != 0 && ops_ == cut_at_);
}

void PowerSwitch::cut() {
  if (off_) return;
  for (SimDisk* d : disks_) d->lose_power(rng_, random_, nullptr);
  off_ = true;
}

SimDisk::SimDisk(std::string name, PowerSwitch& power, uint64_t capacity)
    : name_(std::move(name)), power_(power), capacity_(capacity) {
  power_.disks_.push_back(this);
}

SimDisk::~SimDisk() { std::erase(power_.disks_, this); }

void SimDisk::apply(uint64_t off, std::span<const uint8_t> b) {
  if (b.empty()) return;
  if (durable_.size() < off + b.size()) durable_.resize(off + b.size(), 0);
  std::memcpy(durable_.data() + off, b.data(), b.size());
}

void SimDisk::lose_power(std::mt19937_64& rng, bool random, const Pending* torn) {
  for (const Pending& p : cache_) {
    if (random && (rng() & 1)) apply(p.offset, p.bytes);
  }
  cache_.clear();
  if (torn) apply(torn->offset, torn->bytes);
}

Result<void> SimDisk::read(uint64_t off, std::span<uint8_t> out) {
  if (power_.off()) return fail(EIO, "read '" + name_ + "': power is off");
  std::fill(out.begin(), out.end(), 0);
  auto overlay = [&](uint64_t o, std::span<const uint8_t> b) {
    const uint64_t lo = std::max(o, off), hi = std::min(o + b.size(), off + out.size());
    if (lo < hi) std::memcpy(out.data() + (lo - off), b.data() + (lo - o), hi - lo);
  };
  overlay(0, durable_);
  for (const Pending& p : cache_) overlay(p.offset, p.bytes);
  return {};
}

Result<void> SimDisk::write(uint64_t off, std::span<const uint8_t> b) {
  if (off + b.size() > capacity_) return fail(ENOSPC, "write '" + name_ + "': past its end");
  if (!power_.step()) {
    if (!power_.off()) {
      // This write is the cut: a prefix of it lands, the caches are lost (or partly kept).
      size_t tear = power_.random_ ? size_t(power_.rng_() % (b.size() / 512 + 1)) * 512 : (b.size() / 2) / 512 * 512;
      tear = std::min(tear, b.size());
      Pending torn{off, std::vector<uint8_t>(b.begin(), b.begin() + long(tear))};
      for (SimDisk* d : power_.disks_) d->lose_power(power_.rng_, power_.random_, d == this ? &torn : nullptr);
      power_.off_ = true;
    }
    return fail(EIO, "write '" + name_ + "': power cut");
  }
  ++writes_;
  cache_.push_back({off, std::vector<uint8_t>(b.begin(), b.end())});
  return {};
}

Result<void> SimDisk::sync() {
  if (!power_.step()) {
    if (!power_.off()) power_.cut();  // cut during the flush: part of the cache may have landed
    return fail(EIO, "fsync '" + name_ + "': power cut");
  }
  for (const Pending& p : cache_) apply(p.offset, p.bytes);
  cache_.clear();
  return {};
}

}  // namespace facet::firmware::update
