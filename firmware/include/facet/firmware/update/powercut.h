#pragma once
// The power-cut harness behind facet-powercut and the `reliability` ctest (docs/updates.md
// "Power cuts"). One simulated device (SimDisk slots and boot-state area, sim_disk.h) lives through:
//   boot → install v2 over USB-sized writes → reboot (trial) → facetd marks it good → reboot
// and the power is cut
//   - at every write and sync of that life in turn ("boundaries", deterministic tears), and
//   - in `random` seeded trials, 1..4 cuts at random operations (random tears, random loss of
//     unsynced writes), half of them with a new system that never comes up healthy;
// after every cut the device reboots (boot selection) and must boot a slot whose bytes verify
// against a signed image (else "unbootable"); a slot that was good must not be left for the other
// after a cut ("healthy_rolled_back"); then the life runs to its end and must finish on v2 (healthy)
// or back on v1 (unhealthy). Also: a corpus of bad images (every manifest byte flipped, every
// truncation inside the manifest, truncation announced by the transport, wrong key, wrong board,
// downgrade, not an image) must be refused with the slot and boot state byte-identical; payload
// tampering must never land the bad chunk; config saves cut at each of their steps must load the
// old or the new file.

#include <cstdint>
#include <string>
#include <vector>

namespace facet::firmware::update {

struct PowercutOptions {
  bool boundaries = true;
  uint64_t random = 0;  // random trials
  uint64_t seed = 1;
  uint32_t payload_bytes = 96 * 1024;  // per image (v1 and v2)
  uint32_t chunk_size = 16 * 1024;
  std::string temp_dir = "/tmp";  // for the config-save cuts
};

struct PowercutReport {
  uint64_t boundaries = 0;          // distinct cut points tried
  uint64_t random_cuts = 0;         // cuts made in random trials
  uint64_t random_trials = 0;
  uint64_t reboots = 0;
  uint64_t unbootable = 0;
  uint64_t healthy_rolled_back = 0;
  uint64_t state_lies = 0;          // a record naming a slot good/installed whose bytes do not match
  uint64_t wrong_final = 0;         // a life that did not end on v2 (healthy) / v1 (unhealthy)
  uint64_t bad_images = 0, rejected_before_write = 0;
  uint64_t tampered_payloads = 0, tampered_chunk_unwritten = 0;
  uint64_t config_cuts = 0, config_lost = 0;
  uint64_t ops_per_life = 0;        // writes + syncs of one uncut life
  std::vector<std::string> failures;  // the first few, for the log
  bool ok() const {
    return unbootable == 0 && healthy_rolled_back == 0 && state_lies == 0 && wrong_final == 0 && rejected_before_write == bad_images &&
           tampered_chunk_unwritten == tampered_payloads && config_lost == 0 && failures.empty();
  }
};

PowercutReport run_powercut(const PowercutOptions& options);

}  // namespace facet::firmware::update
