#pragma once
// BoardProfile: what differs between a PC, the emulated board and a Raspberry Pi, as data
// (board/<name>/board.json, docs/board-profile.md): camera candidates, USB device controller, DRM
// card, LEDs, update slots, where the configs live, and the read-only device layer (serial, USB IDs,
// trusted update keys) that no config request can change.
// Thread safety: plain values and free functions.

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "facet/firmware/issues.h"
#include "facet/hal/error.h"
#include "facet/tracker/tracker.h"

namespace facet::firmware {

inline constexpr int kBoardSchemaVersion = 1;

// The read-only layer. Lives in the board profile (read-only root file system) and optionally a
// per-unit file on a read-only partition (device.file) that overrides serial and keys.
struct DeviceLayer {
  std::string serial;                                  // USB iSerial and status reports
  uint16_t usb_vid = 0x1209, usb_pid = 0x0001;         // DESIGN §4 development IDs
  std::vector<std::array<uint8_t, 32>> trusted_keys;   // ed25519 public keys for update images
};

struct UpdateSlots {
  std::string slot_a, slot_b;  // block devices or image files of the A/B pair
  std::string boot_state;      // where the boot-state record lives
  bool allow_downgrade = false;  // accept images older than the running slot
  int trial_boots = 3;           // boots a new slot gets to be marked good (1..255)
  int healthy_after_s = 30;      // facetd marks a trial slot good after this long healthy (1..3600)
};

struct BoardProfile {
  std::string name;         // equals its folder name
  std::string description;
  std::string arch;         // x86_64, aarch64 or any
  std::vector<std::string> camera_candidates;  // in order; "{root}" expanded
  // The optics of the candidates whose camera is known (board.json camera.intrinsics), by the
  // candidate's expanded URI; a candidate without an entry is unknown (DEM estimates f).
  std::map<std::string, tracker::CameraIntrinsics> camera_intrinsics;
  std::string udc;          // USB device controller for the gadget; "" = none (host)
  std::string drm_card;     // "/dev/dri/cardN", "auto" or "" (no display: offscreen)
  std::string drm_connector;
  std::map<std::string, std::string> leds;  // role (status, error) → sysfs LED folder
  std::optional<UpdateSlots> update;        // nullopt: this board is not updated in place
  std::string default_config;  // absolute path of the board's default user config
  std::string user_config;     // absolute path of the changeable user config; "" = none
  DeviceLayer device;
  std::string dir;   // absolute folder of board.json
  std::string root;  // what "{root}" expands to: the folder holding board/ (the source tree)
};

// Validates a parsed board.json (all issues reported, each naming its field).
std::optional<BoardProfile> board_from_text(const std::string& text, const std::string& dir, Issues& issues);

// Reads and validates DIR/board.json (plus device.file if named). EINVAL lists every issue.
Result<BoardProfile> load_board(const std::string& dir);

// Where board NAME's folder is: BOARD_DIR/NAME when board_dir is given, else $FACET_BOARD_DIR/NAME,
// else <share>/boards/NAME (hal/data.h share_dir(): the install prefix's share/facet, or the build
// tree's mirror of it). The real folder (links resolved); ENOENT listing the places tried.
Result<std::string> find_board_dir(const std::string& name, const std::string& board_dir);

// The known optics of camera `uri` (a candidate's URI): the board's entry, else unknown.
tracker::CameraIntrinsics board_camera_intrinsics(const BoardProfile& board, const std::string& uri);

// The first camera candidate that is present on this machine (a device node or replay file that
// exists; libcamera: is taken as present). ENODEV listing the candidates when none is.
Result<std::string> pick_camera(const BoardProfile& board);

}  // namespace facet::firmware
