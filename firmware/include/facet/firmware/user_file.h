#pragma once
// The stored user file of the per-user mode (issue 34, docs/per-user.md): what a calibration
// leaves on the device's data partition for one person — the identity u fitted to their face, the
// capture camera's f and the quantised user tracking cascade (a fixed-point .qmodel image).
//
// Format (little-endian), version 2 (version 1: the same without the start shapes; still read):
//   header (64 bytes): magic "FACETUSR" (8) | u32 version | u32 header bytes (64) |
//                      u64 payload bytes | u64 reserved (0) | BLAKE2b-256 (libsodium generichash)
//                      of the header's first 32 bytes and the payload (32)
//   payload: u32 name bytes, name | u32 K, K × f64 identity | f64 focal_px | u32 width, u32 height
//            (the capture's frame) | i64 created (unix s) | u32 captured frames |
//            f64 fit residual % | f64 check NME user %, f64 check NME generic % |
//            u64 cascade bytes, cascade | u32 S, S × 136 f32 start shapes (version 2)
// A file that is truncated, corrupt (checksum), of another version or malformed is refused with a
// message naming what is wrong; nothing is guessed.
//
// Files live in the users folder (facetd: the data partition's `users/`, beside the board's user
// config), one per user: NAME.user. The config's `user` field selects one (docs/config.md).
// Thread safety: plain values and free functions; saving is atomic (temp file + rename).

#include <cstdint>
#include <string>
#include <vector>

#include "facet/hal/error.h"

namespace facet::firmware {

inline constexpr uint32_t kUserFileVersion = 2;  // written; versions 1 and 2 are read
inline constexpr size_t kUserFileMaxBytes = 16u << 20;  // refuse anything larger unread

struct UserFile {
  std::string name;               // a user name: 1–32 of [A-Za-z0-9_-]
  std::vector<double> identity;   // u, the face model's K modes
  double focal_px = 0;            // the capture camera's f at width × height
  uint32_t width = 0, height = 0;
  int64_t created_unix_s = 0;
  uint32_t captured_frames = 0;
  double fit_residual_pct = 0;    // the joint fit's mean 3D-part NME over the captured frames
  double check_nme_user_pct = 0, check_nme_generic_pct = 0;  // the calibration's own check
  std::vector<uint8_t> cascade;   // the user tracking cascade, a fixed-point model file's bytes
  // The user's training shapes (136 floats each: 68 points x, y, px), the 2013 runtime's starts
  // (TrackerTuning::shape_starts); empty in a version-1 file (the single start then).
  std::vector<std::vector<float>> start_shapes;
};

// EINVAL naming the rule when `name` is not a valid user name.
Result<void> check_user_name(const std::string& name);

// `version` 1 (no start shapes: they are dropped) or 2.
std::vector<uint8_t> encode_user_file(const UserFile& user, uint32_t version = kUserFileVersion);
// `what` names the source in errors (the file's path).
Result<UserFile> decode_user_file(const std::vector<uint8_t>& bytes, const std::string& what);

// DIR/NAME.user
std::string user_file_path(const std::string& dir, const std::string& name);
// Creates DIR if needed and writes the file atomically (DIR/NAME.user.tmp, fsync, rename, fsync DIR):
// a crash leaves the old file or the new one, never a mix. The previous file is untouched on error.
Result<void> save_user_file(const std::string& dir, const UserFile& user);
Result<UserFile> load_user_file(const std::string& path);

struct UserEntry {
  std::string name, path;
  uint64_t bytes = 0;
  std::string problem;  // "" = the file loads; else why it does not
};
// Every NAME.user in DIR, sorted by name; an absent DIR is an empty list.
std::vector<UserEntry> list_users(const std::string& dir);
// ENOENT naming the file when the user has none.
Result<void> delete_user(const std::string& dir, const std::string& name);

}  // namespace facet::firmware
