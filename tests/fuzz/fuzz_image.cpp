// Fuzz target: signed update images (docs/updates.md). The input is an image; the target reads it
// as it comes (parse_header, parse_manifest, verify_image with a fixed trusted key), then re-signs
// its manifest with that key, as the real signer would, so that the checks behind the signature
// (the chunk table, each chunk's hash, the sizes) are fuzzed too and not only the signature's
// refusal. Properties: a parsed header is self-consistent (chunk size a power of two in range,
// chunk count = ceil(payload / chunk), manifest = 128 + 32 x chunks, board 1..31 characters); an
// accepted manifest has one hash per chunk; an accepted image has exactly the size the header
// states and its chunks cover the payload.

#include <sodium.h>

#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "facet/firmware/update/image.h"
#include "fuzz_check.h"

using namespace facet::firmware::update;

namespace {

struct Keys {
  PublicKey pub{};
  SecretKey sec{};
  Keys() {
    FUZZ_CHECK(sodium_init() >= 0);
    unsigned char seed[crypto_sign_SEEDBYTES] = {7};  // fixed: runs are reproducible
    crypto_sign_seed_keypair(pub.data(), sec.data(), seed);
  }
};

void check_header(const ImageHeader& h) {
  FUZZ_CHECK(h.chunk_size >= kMinChunk && h.chunk_size <= kMaxChunk && (h.chunk_size & (h.chunk_size - 1)) == 0);
  FUZZ_CHECK(h.payload_size > 0);
  FUZZ_CHECK(h.chunk_count == (h.payload_size + h.chunk_size - 1) / h.chunk_size && h.chunk_count <= kMaxChunks);
  FUZZ_CHECK(h.manifest_size == kImageHeaderSize + 32ull * h.chunk_count);
  FUZZ_CHECK(!h.board.empty() && h.board.size() <= kBoardNameMax);
}

void check_image(std::span<const uint8_t> bytes, const Keys& keys) {
  const PublicKey trusted[] = {keys.pub};
  auto h = parse_header(bytes);
  if (h) check_header(*h);
  auto m = parse_manifest(bytes, trusted);
  if (m) {
    FUZZ_CHECK(h.has_value());
    FUZZ_CHECK(m->chunks.size() == m->header.chunk_count);
  }
  auto v = verify_image(bytes, trusted);
  if (v) {
    FUZZ_CHECK(m.has_value());
    FUZZ_CHECK(bytes.size() == v->header.image_size());
    uint64_t covered = 0;
    for (uint32_t i = 0; i < v->header.chunk_count; ++i) covered += v->header.chunk_bytes(i);
    FUZZ_CHECK(covered == v->header.payload_size);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const Keys keys;
  check_image({data, size}, keys);
  auto h = parse_header({data, size});
  if (!h || size < size_t(h->manifest_size) + kSignatureSize) return 0;
  std::vector<uint8_t> signed_copy(data, data + size);
  crypto_sign_detached(signed_copy.data() + h->manifest_size, nullptr, signed_copy.data(), h->manifest_size,
                       keys.sec.data());
  check_image(signed_copy, keys);
  const PublicKey trusted[] = {keys.pub};
  FUZZ_CHECK(parse_manifest(signed_copy, trusted).has_value());  // the signature is the only thing re-made
  return 0;
}
