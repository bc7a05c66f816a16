#pragma once
// The update engine on a board: its slots and boot-state area opened from the board profile
// (board.json "update", docs/board-profile.md) and the policy from its read-only device layer
// (trusted keys) — what facetd, facet-update and the tests share.
// Ownership: UpdateDevice owns the I/O objects; Slots/Installer borrow them.

#include <memory>

#include "facet/firmware/board.h"
#include "facet/firmware/update/boot_state.h"
#include "facet/firmware/update/installer.h"

namespace facet::firmware::update {

struct UpdateDevice {
  std::unique_ptr<BlockIo> io[3];  // slot a, slot b, boot state
  Slots slots;
  Policy policy;
};

// ENODEV when the board has no update slots; open errors name the file. Files are created when
// missing (the host and emulated boards keep their slots in files).
Result<std::unique_ptr<UpdateDevice>> open_update_device(const BoardProfile& board);
Policy policy_for(const BoardProfile& board);

// Factory reset: the user config FILE and its companions (FILE.bak, FILE.tmp, FILE.bak.tmp,
// FILE.v<N>) are removed, so the next start runs the board's default config. The device layer
// (serial, trusted keys) and the slots are not touched. Returns the files removed.
Result<std::vector<std::string>> factory_reset(const std::string& user_config);

}  // namespace facet::firmware::update
