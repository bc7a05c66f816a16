#include "facet/firmware/update/image.h"

#include <sodium.h>

#include <charconv>
#include <cstring>

#include "le.h"

namespace facet::firmware::update {
namespace {

using namespace le;

static_assert(sizeof(crypto_hash_sha256_state) <= 128, "Sha256::state_ is too small");


bool sodium_ready() {
  static const bool ok = sodium_init() >= 0;
  return ok;
}

bool board_name_ok(const std::string& b) {
  if (b.empty() || b.size() > kBoardNameMax) return false;
  for (char c : b) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '_')) return false;
  }
  return true;
}

std::vector<uint8_t> encode_header(const ImageHeader& h) {
  std::vector<uint8_t> b(kImageHeaderSize, 0);
  std::memcpy(&b[0], kImageMagic, 8);
  put16(&b[8], h.format);
  put16(&b[10], uint16_t(kImageHeaderSize));
  put32(&b[12], h.manifest_size);
  put16(&b[16], h.version.major);
  put16(&b[18], h.version.minor);
  put16(&b[20], h.version.patch);
  put16(&b[22], 0);
  put64(&b[24], h.payload_size);
  put32(&b[32], h.chunk_size);
  put32(&b[36], h.chunk_count);
  std::memcpy(&b[40], h.key_id.data(), 8);
  std::memcpy(&b[48], h.board.data(), std::min(h.board.size(), kBoardNameMax));
  std::memcpy(&b[80], h.payload_sha256.data(), 32);
  return b;
}

}  // namespace

std::string Version::to_string() const {
  return std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(patch);
}

Result<Version> parse_version(const std::string& text, const std::string& what) {
  Version v;
  uint16_t* parts[] = {&v.major, &v.minor, &v.patch};
  const char* p = text.data();
  const char* end = text.data() + text.size();
  for (int i = 0; i < 3; ++i) {
    unsigned x = 0;
    auto [q, ec] = std::from_chars(p, end, x);
    if (ec != std::errc() || q == p || x > 65535) break;
    *parts[i] = uint16_t(x);
    p = q;
    if (i < 2) {
      if (p == end || *p != '.') break;
      ++p;
    } else if (p == end) {
      return v;
    }
  }
  return fail(EINVAL, what + ": '" + text + "' is not MAJOR.MINOR.PATCH (each 0..65535)");
}

uint32_t ImageHeader::chunk_bytes(uint32_t i) const {
  const uint64_t start = uint64_t(i) * chunk_size;
  if (start >= payload_size) return 0;
  return uint32_t(std::min<uint64_t>(chunk_size, payload_size - start));
}

std::string hex(std::span<const uint8_t> bytes) {
  static const char d[] = "0123456789abcdef";
  std::string s;
  for (uint8_t b : bytes) {
    s += d[b >> 4];
    s += d[b & 15];
  }
  return s;
}

KeyId key_id_of(const PublicKey& key) {
  Hash h = sha256(key);
  KeyId id;
  std::memcpy(id.data(), h.data(), id.size());
  return id;
}

Result<std::vector<uint8_t>> parse_hex(const std::string& text, const std::string& what) {
  auto digit = [](char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  std::vector<uint8_t> out;
  int hi = -1;
  for (char c : text) {
    if (c == '\n' || c == '\r' || c == ' ' || c == '\t') continue;
    int d = digit(c);
    if (d < 0) return fail(EINVAL, what + ": '" + std::string(1, c) + "' is not a hex digit");
    if (hi < 0) {
      hi = d;
    } else {
      out.push_back(uint8_t(hi * 16 + d));
      hi = -1;
    }
  }
  if (hi >= 0) return fail(EINVAL, what + ": an odd number of hex digits");
  return out;
}

Result<PublicKey> parse_public_key(const std::string& text, const std::string& what) {
  auto b = parse_hex(text, what);
  if (!b || b->size() != 32) return fail(EINVAL, what + ": expected an ed25519 public key as 64 hex digits");
  PublicKey k{};
  std::copy(b->begin(), b->end(), k.begin());
  return k;
}

Result<ImageHeader> parse_header(std::span<const uint8_t> b) {
  if (b.size() < kImageHeaderSize)
    return fail(ENOEXEC, "image: " + std::to_string(b.size()) + " bytes, shorter than the 128-byte header");
  if (std::memcmp(b.data(), kImageMagic, 8) != 0) return fail(ENOEXEC, "image: magic: not a facet image (no \"FACETIMG\")");
  ImageHeader h;
  h.format = get16(&b[8]);
  if (h.format != kImageFormatVersion)
    return fail(ENOEXEC, "image: format version " + std::to_string(h.format) + " (this firmware reads 1)");
  if (get16(&b[10]) != kImageHeaderSize) return fail(ENOEXEC, "image: header size " + std::to_string(get16(&b[10])) + " is not 128");
  h.manifest_size = get32(&b[12]);
  h.version = {get16(&b[16]), get16(&b[18]), get16(&b[20])};
  if (get16(&b[22]) != 0) return fail(ENOEXEC, "image: flags " + std::to_string(get16(&b[22])) + " (none are defined)");
  h.payload_size = get64(&b[24]);
  h.chunk_size = get32(&b[32]);
  h.chunk_count = get32(&b[36]);
  std::memcpy(h.key_id.data(), &b[40], 8);
  const char* name = reinterpret_cast<const char*>(&b[48]);
  h.board.assign(name, strnlen(name, 32));
  std::memcpy(h.payload_sha256.data(), &b[80], 32);
  for (size_t i = 48 + h.board.size(); i < 80; ++i) {
    if (b[i] != 0) return fail(ENOEXEC, "image: board: bytes after the name's NUL are not zero");
  }
  for (size_t i = 112; i < 128; ++i) {
    if (b[i] != 0) return fail(ENOEXEC, "image: reserved bytes 112..127 are not zero");
  }
  if (!board_name_ok(h.board)) return fail(ENOEXEC, "image: board: '" + h.board + "' is not a board name (1..31 of a-z 0-9 - _)");
  if (h.chunk_size < kMinChunk || h.chunk_size > kMaxChunk || (h.chunk_size & (h.chunk_size - 1)) != 0)
    return fail(ENOEXEC, "image: chunk size " + std::to_string(h.chunk_size) + " is not a power of two in 4096..16777216");
  if (h.payload_size == 0) return fail(ENOEXEC, "image: payload size is 0");
  const uint64_t want_chunks = (h.payload_size + h.chunk_size - 1) / h.chunk_size;
  if (want_chunks > kMaxChunks)
    return fail(ENOEXEC, "image: " + std::to_string(want_chunks) + " chunks (more than 32768: use a larger chunk size)");
  if (h.chunk_count != want_chunks)
    return fail(ENOEXEC, "image: chunk count " + std::to_string(h.chunk_count) + " but the payload needs " + std::to_string(want_chunks));
  if (h.manifest_size != kImageHeaderSize + 32ull * h.chunk_count)
    return fail(ENOEXEC, "image: manifest size " + std::to_string(h.manifest_size) + " is not 128 + 32 x chunk count");
  return h;
}

Result<Manifest> parse_manifest(std::span<const uint8_t> b, std::span<const PublicKey> trusted) {
  auto h = parse_header(b);
  if (!h) return unexpected<Error>(h.error());
  if (b.size() < size_t(h->manifest_size) + kSignatureSize)
    return fail(ENOEXEC, "image: " + std::to_string(b.size()) + " bytes, shorter than its manifest and signature (" +
                             std::to_string(h->manifest_size + kSignatureSize) + ")");
  if (!sodium_ready()) return fail(EIO, "image: libsodium failed to initialise");
  const uint8_t* sig = b.data() + h->manifest_size;
  bool ok = false;
  for (const PublicKey& k : trusted) {
    if (crypto_sign_verify_detached(sig, b.data(), h->manifest_size, k.data()) == 0) {
      ok = true;
      break;
    }
  }
  if (!ok) {
    return fail(EKEYREJECTED, "image: signature: does not verify with " +
                                  (trusted.empty() ? std::string("any key (this board trusts none: board.json device.trusted_keys)")
                                                   : std::to_string(trusted.size()) + " trusted key(s)") +
                                  "; the image names key id " + hex(h->key_id));
  }
  Manifest m;
  m.header = *h;
  m.chunks.resize(h->chunk_count);
  for (uint32_t i = 0; i < h->chunk_count; ++i) std::memcpy(m.chunks[i].data(), &b[kImageHeaderSize + 32ull * i], 32);
  return m;
}

Result<std::vector<uint8_t>> pack_image(std::span<const uint8_t> payload, const PackOptions& o, const SecretKey& key) {
  if (!sodium_ready()) return fail(EIO, "pack: libsodium failed to initialise");
  if (!board_name_ok(o.board)) return fail(EINVAL, "pack: board: '" + o.board + "' is not a board name (1..31 of a-z 0-9 - _)");
  if (payload.empty()) return fail(EINVAL, "pack: the payload is empty");
  ImageHeader h;
  h.version = o.version;
  h.board = o.board;
  h.chunk_size = o.chunk_size;
  h.payload_size = payload.size();
  if (h.chunk_size < kMinChunk || h.chunk_size > kMaxChunk || (h.chunk_size & (h.chunk_size - 1)) != 0)
    return fail(EINVAL, "pack: chunk size " + std::to_string(h.chunk_size) + " is not a power of two in 4096..16777216");
  const uint64_t n = (h.payload_size + h.chunk_size - 1) / h.chunk_size;
  if (n > kMaxChunks) return fail(EINVAL, "pack: " + std::to_string(n) + " chunks: use a larger --chunk-size");
  h.chunk_count = uint32_t(n);
  h.manifest_size = uint32_t(kImageHeaderSize + 32 * n);
  PublicKey pub;
  std::memcpy(pub.data(), key.data() + 32, 32);  // libsodium: the secret key ends with the public key
  h.key_id = key_id_of(pub);
  h.payload_sha256 = sha256(payload);
  std::vector<uint8_t> out = encode_header(h);
  out.resize(h.manifest_size + kSignatureSize + payload.size());
  for (uint32_t i = 0; i < h.chunk_count; ++i) {
    Hash c = sha256(payload.subspan(size_t(i) * h.chunk_size, h.chunk_bytes(i)));
    std::memcpy(&out[kImageHeaderSize + 32ull * i], c.data(), 32);
  }
  crypto_sign_detached(&out[h.manifest_size], nullptr, out.data(), h.manifest_size, key.data());
  std::memcpy(&out[h.manifest_size + kSignatureSize], payload.data(), payload.size());
  return out;
}

Result<Manifest> verify_image(std::span<const uint8_t> image, std::span<const PublicKey> trusted) {
  auto m = parse_manifest(image, trusted);
  if (!m) return m;
  const ImageHeader& h = m->header;
  if (image.size() != h.image_size())
    return fail(ENOEXEC, "image: " + std::to_string(image.size()) + " bytes, but its header says " +
                             std::to_string(h.image_size()) + (image.size() < h.image_size() ? " (truncated)" : " (trailing bytes)"));
  auto payload = image.subspan(h.manifest_size + kSignatureSize);
  for (uint32_t i = 0; i < h.chunk_count; ++i) {
    if (sha256(payload.subspan(size_t(i) * h.chunk_size, h.chunk_bytes(i))) != m->chunks[i])
      return fail(EBADMSG, "image: chunk " + std::to_string(i) + " does not match its signed SHA-256");
  }
  if (sha256(payload) != h.payload_sha256) return fail(EBADMSG, "image: the payload's SHA-256 does not match the header");
  return m;
}

Result<std::pair<PublicKey, SecretKey>> make_key_pair() {
  if (!sodium_ready()) return fail(EIO, "keygen: libsodium failed to initialise");
  std::pair<PublicKey, SecretKey> kp;
  crypto_sign_keypair(kp.first.data(), kp.second.data());
  return kp;
}

Hash sha256(std::span<const uint8_t> bytes) {
  Sha256 s;
  s.update(bytes);
  return s.final();
}

Sha256::Sha256() {
  (void)sodium_ready();
  crypto_hash_sha256_init(reinterpret_cast<crypto_hash_sha256_state*>(state_));
}
void Sha256::update(std::span<const uint8_t> b) {
  crypto_hash_sha256_update(reinterpret_cast<crypto_hash_sha256_state*>(state_), b.data(), b.size());
}
Hash Sha256::final() {
  Hash h;
  crypto_hash_sha256_final(reinterpret_cast<crypto_hash_sha256_state*>(state_), h.data());
  return h;
}

}  // namespace facet::firmware::update
