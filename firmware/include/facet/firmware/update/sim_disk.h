#pragma once
// SimDisk: the power-cut harness's model of a disk (after MCUboot's flash simulator, written anew).
// Writes land in a volatile cache until sync(); a PowerSwitch numbers every write and sync across
// all its disks (the "boundaries") and cuts the power at operation k:
//   - the write in flight at k is torn: only its first `tear` bytes (a multiple of 512) land;
//   - each write not yet synced survives or is lost (deterministic mode: all are lost; random
//     mode: each independently, with probability 1/2, so later writes may land without earlier
//     ones, as with a disk's reordering cache);
//   - every later operation fails with EIO ("power is off") until power_on() (the "reboot").
// Reads see the cache over the durable bytes. Thread safety: none (the harness is one thread).

#include <cstdint>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "facet/firmware/update/storage.h"

namespace facet::firmware::update {

class SimDisk;

class PowerSwitch {
 public:
  // Cut at operation `k` (1-based; 0 = never). `rng` decides tear points and lost writes when
  // `random` is set; otherwise the cut tears at half (rounded down to 512) and loses every
  // unsynced write.
  void arm(uint64_t k, bool random, uint64_t seed);
  void power_on();  // after a cut: the disks work again (their caches are empty)
  bool off() const { return off_; }
  uint64_t operations() const { return ops_; }  // counted since power_on / arm
  // Called by SimDisk: returns false when this operation is the cut (or the power is off).
  bool step();
  void cut();  // power fails now: every disk keeps its durable bytes plus the surviving writes

 private:
  friend class SimDisk;
  std::vector<SimDisk*> disks_;
  uint64_t ops_ = 0, cut_at_ = 0;
  bool off_ = false, random_ = false;
  std::mt19937_64 rng_{1};
};

class SimDisk final : public BlockIo {
 public:
  SimDisk(std::string name, PowerSwitch& power, uint64_t capacity = UINT64_MAX);
  ~SimDisk() override;
  const std::string& name() const override { return name_; }
  Result<void> read(uint64_t offset, std::span<uint8_t> out) override;
  Result<void> write(uint64_t offset, std::span<const uint8_t> bytes) override;
  Result<void> sync() override;
  uint64_t capacity() override { return capacity_; }
  // The durable bytes (what a reboot finds), for byte comparisons in tests.
  const std::vector<uint8_t>& durable() const { return durable_; }
  uint64_t writes() const { return writes_; }  // write() calls that were accepted, ever

 private:
  friend class PowerSwitch;
  struct Pending {
    uint64_t offset;
    std::vector<uint8_t> bytes;
  };
  void apply(uint64_t offset, std::span<const uint8_t> bytes);
  void lose_power(std::mt19937_64& rng, bool random, const Pending* torn);
  std::string name_;
  PowerSwitch& power_;
  uint64_t capacity_;
  std::vector<uint8_t> durable_;
  std::vector<Pending> cache_;
  uint64_t writes_ = 0;
};

}  // namespace facet::firmware::update
