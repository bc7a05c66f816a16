// facet-image: the PC side of facet's signed update images (docs/updates.md).
//   facet-image keygen [--out DIR] [--force]       a development ed25519 key pair: DIR/facet-dev.key
//                                                  (secret, mode 0600) and DIR/facet-dev.pub (hex);
//                                                  DIR defaults to the build tree's keys/ (never
//                                                  committed: build/ is ignored)
//   facet-image pack PAYLOAD --key FILE --board NAME --version X.Y.Z --out IMAGE [--chunk-size N]
//   facet-image verify IMAGE (--pub HEX | --pub-file FILE | --board NAME [--board-dir DIR])
//   facet-image inspect IMAGE                       the header, no key needed
// Exit status 0, 1 when the image is refused or a file cannot be used, 2 on usage errors. The last
// stdout line is key=value (DESIGN §8).

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "facet/firmware/board.h"
#include "facet/firmware/update/image.h"
#include "facet/hal/args.h"

using namespace facet;
using namespace facet::firmware;
using namespace facet::firmware::update;
namespace fs = std::filesystem;

namespace {

void usage(FILE* to) {
  std::fprintf(to,
               "usage: facet-image keygen [--out DIR] [--force]\n"
               "       facet-image pack PAYLOAD --key FILE --board NAME --version X.Y.Z --out IMAGE [--chunk-size N]\n"
               "       facet-image verify IMAGE (--pub HEX | --pub-file FILE | --board NAME [--board-dir DIR])\n"
               "       facet-image inspect IMAGE\n"
               "Signed facet update images (docs/updates.md): ed25519 over a manifest of per-chunk SHA-256.\n"
               "  keygen       writes DIR/facet-dev.key (secret, 0600) and DIR/facet-dev.pub; DIR defaults to\n"
               "               the build tree's keys/ folder; an existing key is kept unless --force\n"
               "  --chunk-size bytes per hashed chunk, a power of two 4096..16777216 (default 65536)\n"
               "  verify       checks the signature with the key(s) given, or those board NAME trusts\n"
               "               (board.json device.trusted_keys; --board also checks the image's board)\n");
}

Result<std::vector<uint8_t>> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail(ENOENT, "cannot read '" + path + "'");
  std::vector<uint8_t> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return fail(EIO, "error reading '" + path + "'");
  return b;
}

Result<void> write_file(const std::string& path, std::span<const uint8_t> bytes, mode_t mode) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return fail(EACCES, "cannot write '" + tmp + "'");
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    if (!out) return fail(EIO, "error writing '" + tmp + "'");
  }
  ::chmod(tmp.c_str(), mode);
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) return fail(ec.value(), "cannot rename '" + tmp + "' to '" + path + "': " + ec.message());
  return {};
}

std::string default_key_dir() {
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return "keys";
  return (exe.parent_path().parent_path() / "keys").string();  // build/bin/.. → build/keys
}

int refuse(const std::string& what, const Error& e) {
  std::fprintf(stderr, "facet-image %s: %s\n", what.c_str(), e.message.c_str());
  std::printf("%s=refused errno=%s\n", what.c_str(), errno_name(e.code).c_str());
  return 1;
}

void print_header(const ImageHeader& h) {
  std::printf("format     %u\n", h.format);
  std::printf("board      %s\n", h.board.c_str());
  std::printf("version    %s\n", h.version.to_string().c_str());
  std::printf("payload    %llu bytes, sha256 %s\n", (unsigned long long)h.payload_size, hex(h.payload_sha256).c_str());
  std::printf("chunks     %u x %u bytes\n", h.chunk_count, h.chunk_size);
  std::printf("key id     %s\n", hex(h.key_id).c_str());
  std::printf("image      %llu bytes (manifest %u + signature 64 + payload)\n", (unsigned long long)h.image_size(),
              h.manifest_size);
}

int keygen(const hal::Args& a) {
  const std::string dir = a.get("out", default_key_dir());
  const std::string sec = dir + "/facet-dev.key", pub = dir + "/facet-dev.pub";
  std::error_code ec;
  if (fs::exists(sec, ec) && !a.has("force")) {
    auto text = read_file(pub);
    std::fprintf(stderr, "facet-image keygen: '%s' exists: kept (--force makes a new pair)\n", sec.c_str());
    std::string p = text ? std::string(text->begin(), text->end()) : "";
    while (!p.empty() && (p.back() == '\n' || p.back() == ' ')) p.pop_back();
    std::printf("keygen=kept secret=%s public_key=%s\n", sec.c_str(), p.c_str());
    return 0;
  }
  fs::create_directories(dir, ec);
  auto kp = make_key_pair();
  if (!kp) return refuse("keygen", kp.error());
  const std::string sec_hex = hex(kp->second) + "\n", pub_hex = hex(kp->first) + "\n";
  if (auto r = write_file(sec, {reinterpret_cast<const uint8_t*>(sec_hex.data()), sec_hex.size()}, 0600); !r)
    return refuse("keygen", r.error());
  if (auto r = write_file(pub, {reinterpret_cast<const uint8_t*>(pub_hex.data()), pub_hex.size()}, 0644); !r)
    return refuse("keygen", r.error());
  std::printf("keygen=ok secret=%s public=%s public_key=%s key_id=%s\n", sec.c_str(), pub.c_str(), hex(kp->first).c_str(),
              hex(key_id_of(kp->first)).c_str());
  return 0;
}

Result<SecretKey> read_secret(const std::string& path) {
  auto b = read_file(path);
  if (!b) return unexpected<Error>(b.error());
  auto bytes = parse_hex(std::string(b->begin(), b->end()), "--key '" + path + "'");
  if (!bytes || bytes->size() != 64)
    return fail(EINVAL, "--key '" + path + "': expected 128 hex digits (facet-image keygen's .key file)");
  SecretKey k{};
  std::copy(bytes->begin(), bytes->end(), k.begin());
  return k;
}

int pack(const hal::Args& a) {
  if (a.positional.size() != 2) {
    std::fprintf(stderr, "facet-image pack: give exactly one PAYLOAD file\n");
    return 2;
  }
  for (const char* k : {"key", "board", "version", "out"}) {
    if (!a.has(k)) {
      std::fprintf(stderr, "facet-image pack: --%s is required\n", k);
      return 2;
    }
  }
  auto version = parse_version(a.get("version"), "--version");
  if (!version) {
    std::fprintf(stderr, "facet-image pack: %s\n", version.error().message.c_str());
    return 2;
  }
  PackOptions o;
  o.board = a.get("board");
  o.version = *version;
  o.chunk_size = uint32_t(a.integer("chunk-size", kDefaultChunk, kMinChunk, kMaxChunk));
  auto key = read_secret(a.get("key"));
  if (!key) return refuse("pack", key.error());
  auto payload = read_file(a.positional[1]);
  if (!payload) return refuse("pack", payload.error());
  auto img = pack_image(*payload, o, *key);
  if (!img) return refuse("pack", img.error());
  if (auto r = write_file(a.get("out"), *img, 0644); !r) return refuse("pack", r.error());
  auto h = parse_header(*img);
  print_header(*h);
  std::printf("pack=ok image=%s bytes=%zu board=%s version=%s chunks=%u key_id=%s\n", a.get("out").c_str(), img->size(),
              h->board.c_str(), h->version.to_string().c_str(), h->chunk_count, hex(h->key_id).c_str());
  return 0;
}

int verify(const hal::Args& a) {
  if (a.positional.size() != 2) {
    std::fprintf(stderr, "facet-image verify: give exactly one IMAGE file\n");
    return 2;
  }
  std::vector<PublicKey> keys;
  std::string board;
  if (a.has("pub")) {
    auto k = parse_public_key(a.get("pub"), "--pub");
    if (!k) {
      std::fprintf(stderr, "facet-image verify: %s\n", k.error().message.c_str());
      return 2;
    }
    keys.push_back(*k);
  }
  if (a.has("pub-file")) {
    auto b = read_file(a.get("pub-file"));
    if (!b) return refuse("verify", b.error());
    auto k = parse_public_key(std::string(b->begin(), b->end()), "--pub-file '" + a.get("pub-file") + "'");
    if (!k) return refuse("verify", k.error());
    keys.push_back(*k);
  }
  if (a.has("board")) {
    auto dir = find_board_dir(a.get("board"), a.get("board-dir"));
    if (!dir) return refuse("verify", dir.error());
    auto b = load_board(*dir);
    if (!b) return refuse("verify", b.error());
    board = b->name;
    keys.insert(keys.end(), b->device.trusted_keys.begin(), b->device.trusted_keys.end());
  }
  if (!a.has("pub") && !a.has("pub-file") && !a.has("board")) {
    std::fprintf(stderr, "facet-image verify: give --pub, --pub-file or --board (whose keys to trust)\n");
    return 2;
  }
  auto img = read_file(a.positional[1]);
  if (!img) return refuse("verify", img.error());
  auto m = verify_image(*img, keys);
  if (!m) return refuse("verify", m.error());
  if (!board.empty() && m->header.board != board)
    return refuse("verify", Error(EMEDIUMTYPE, "the image is for board '" + m->header.board + "', not '" + board + "'"));
  print_header(m->header);
  std::printf("verify=ok board=%s version=%s chunks=%u key_id=%s\n", m->header.board.c_str(),
              m->header.version.to_string().c_str(), m->header.chunk_count, hex(m->header.key_id).c_str());
  return 0;
}

int inspect(const hal::Args& a) {
  if (a.positional.size() != 2) {
    std::fprintf(stderr, "facet-image inspect: give exactly one IMAGE file\n");
    return 2;
  }
  auto img = read_file(a.positional[1]);
  if (!img) return refuse("inspect", img.error());
  auto h = parse_header(*img);
  if (!h) return refuse("inspect", h.error());
  print_header(*h);
  const bool complete = img->size() == h->image_size();
  std::printf("inspect=ok board=%s version=%s payload_bytes=%llu chunk_size=%u chunks=%u key_id=%s complete=%d\n",
              h->board.c_str(), h->version.to_string().c_str(), (unsigned long long)h->payload_size, h->chunk_size,
              h->chunk_count, hex(h->key_id).c_str(), complete ? 1 : 0);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  try {
    hal::Args a(argc, argv, {"force", "help"}, {"out", "key", "board", "board-dir", "version", "chunk-size", "pub", "pub-file"});
    if (a.has("help")) {
      usage(stdout);
      return 0;
    }
    const std::string cmd = a.positional.empty() ? "" : a.positional[0];
    if (cmd == "keygen") return keygen(a);
    if (cmd == "pack") return pack(a);
    if (cmd == "verify") return verify(a);
    if (cmd == "inspect") return inspect(a);
    std::fprintf(stderr, "facet-image: unknown command '%s' (keygen, pack, verify, inspect)\n", cmd.c_str());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "facet-image: %s\n", e.what());
    return 2;
  }
}
