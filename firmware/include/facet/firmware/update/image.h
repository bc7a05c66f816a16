#pragma once
// The facet update image (DESIGN §7; docs/updates.md is the byte-by-byte reference).
//
//   0     128   fixed header (little-endian):
//                 0  8  magic "FACETIMG"           36  4  chunk count n = ceil(payload / chunk)
//                 8  2  format version (1)          40  8  key id: SHA-256(public key)[0..8)
//                10  2  header size (128)           48 32  board name, NUL-padded (1..31 bytes)
//                12  4  manifest size M = 128 + 32n 80 32  SHA-256 of the whole payload
//                16  6  version major, minor, patch (u16 each)
//                22  2  flags (0)                  112 16  reserved, zero
//                24  8  payload size (> 0)
//                32  4  chunk size (power of two, kMinChunk..kMaxChunk)
//   128   32n   SHA-256 of every payload chunk (the last may be short)
//   M     64    ed25519 signature (libsodium crypto_sign_detached) over bytes [0, M)
//   M+64  ...   the payload
// Every field is inside the signed bytes; an image is exactly M + 64 + payload bytes.
//
// Error codes (the update engine and the DFU transport map them, output/usb/dfu.h):
//   ENOEXEC      not a facet image, or a header field out of range (names the field)
//   EKEYREJECTED the signature does not verify with any trusted key (names the key id)
//   EMEDIUMTYPE  the image is for another board
//   EPERM        a downgrade the board does not allow
//   EBADMSG      a payload chunk does not match its signed hash (names the chunk)
// Thread safety: pure functions.

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "facet/hal/error.h"

namespace facet::firmware::update {

using Hash = std::array<uint8_t, 32>;
using PublicKey = std::array<uint8_t, 32>;
using SecretKey = std::array<uint8_t, 64>;  // libsodium's ed25519 secret key (seed + public key)
using KeyId = std::array<uint8_t, 8>;

inline constexpr char kImageMagic[8] = {'F', 'A', 'C', 'E', 'T', 'I', 'M', 'G'};
inline constexpr uint16_t kImageFormatVersion = 1;
inline constexpr size_t kImageHeaderSize = 128, kSignatureSize = 64;
inline constexpr uint32_t kMinChunk = 4096, kMaxChunk = 16u << 20, kDefaultChunk = 64u << 10;
inline constexpr uint32_t kMaxChunks = 32768;  // the manifest stays ≤ 1 MiB + 128 bytes
inline constexpr size_t kBoardNameMax = 31;

struct Version {
  uint16_t major = 0, minor = 0, patch = 0;
  auto operator<=>(const Version&) const = default;
  std::string to_string() const;
};
// "MAJOR.MINOR.PATCH", each 0..65535; EINVAL naming `what` otherwise.
Result<Version> parse_version(const std::string& text, const std::string& what = "version");

struct ImageHeader {
  uint16_t format = kImageFormatVersion;
  uint32_t manifest_size = 0;
  Version version;
  uint64_t payload_size = 0;
  uint32_t chunk_size = kDefaultChunk;
  uint32_t chunk_count = 0;
  KeyId key_id{};
  std::string board;
  Hash payload_sha256{};
  // Bytes of chunk i (the last one may be short).
  uint32_t chunk_bytes(uint32_t i) const;
  uint64_t image_size() const { return uint64_t(manifest_size) + kSignatureSize + payload_size; }
};

struct Manifest {
  ImageHeader header;
  std::vector<Hash> chunks;
};

// The first kImageHeaderSize bytes → the header (ENOEXEC naming the bad field).
Result<ImageHeader> parse_header(std::span<const uint8_t> bytes);
// Bytes [0, M + 64): header, chunk table and signature checked against `trusted` (EKEYREJECTED
// when no key verifies it, naming the image's key id). Board and version are the caller's.
Result<Manifest> parse_manifest(std::span<const uint8_t> bytes, std::span<const PublicKey> trusted);

KeyId key_id_of(const PublicKey& key);
std::string hex(std::span<const uint8_t> bytes);
// Hex digits (whitespace ignored) → bytes; EINVAL naming `what`.
Result<std::vector<uint8_t>> parse_hex(const std::string& text, const std::string& what);
Result<PublicKey> parse_public_key(const std::string& hex_text, const std::string& what);

// Packs `payload` into a signed image.
struct PackOptions {
  std::string board;
  Version version;
  uint32_t chunk_size = kDefaultChunk;
};
Result<std::vector<uint8_t>> pack_image(std::span<const uint8_t> payload, const PackOptions& options,
                                        const SecretKey& key);

// Whole-image check (facet-image verify): manifest with `trusted`, then every chunk and the
// payload hash; ENOEXEC when the file is shorter or longer than the header says.
Result<Manifest> verify_image(std::span<const uint8_t> image, std::span<const PublicKey> trusted);

// A new ed25519 key pair (libsodium); EIO when libsodium cannot initialise.
Result<std::pair<PublicKey, SecretKey>> make_key_pair();

// SHA-256 helpers (libsodium).
Hash sha256(std::span<const uint8_t> bytes);
class Sha256 {
 public:
  Sha256();
  void update(std::span<const uint8_t> bytes);
  Hash final();

 private:
  alignas(16) unsigned char state_[128];  // crypto_hash_sha256_state (checked in image.cpp)
};

}  // namespace facet::firmware::update
