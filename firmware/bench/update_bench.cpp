// facet-update-bench: the streaming install's throughput on this machine's files against the raw
// write speed of the same slot file (docs/updates.md "Throughput").
//   facet-update-bench [--mib N] [--dir DIR] [--block BYTES] [--chunk-size BYTES] [--runs N]
// raw: pwrite the payload in --block pieces into the slot file, then fsync (what the slot can take);
// install: the same payload as a signed image through Installer (verify each chunk, write, fsync,
// read back and re-hash, two boot-state writes), fed in --block pieces as DFU does. Each figure is
// the median of --runs runs; the page cache is not dropped (the read-back is served from it, as on
// the device right after writing). Last line: key=value.

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>

#include "facet/firmware/update/installer.h"
#include "facet/firmware/update/storage.h"
#include "facet/hal/args.h"

using namespace facet;
using namespace facet::firmware::update;
namespace fs = std::filesystem;

namespace {
double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  try {
    hal::Args a(argc, argv, {"help"}, {"mib", "dir", "block", "chunk-size", "runs"});
    if (a.has("help")) {
      std::printf("usage: facet-update-bench [--mib N] [--dir DIR] [--block BYTES] [--chunk-size BYTES] [--runs N]\n"
                  "Streaming-install throughput vs the raw write speed of the slot file (defaults: 64 MiB, /tmp,\n"
                  "4096-byte blocks as DFU, 65536-byte chunks, 3 runs).\n");
      return 0;
    }
    if (!a.positional.empty()) throw std::runtime_error("unexpected argument '" + a.positional[0] + "'");
    const size_t mib = size_t(a.integer("mib", 64, 1, 4096));
    const size_t block = size_t(a.integer("block", 4096, 1, 1 << 20));
    const uint32_t chunk = uint32_t(a.integer("chunk-size", kDefaultChunk, kMinChunk, kMaxChunk));
    const int runs = int(a.integer("runs", 3, 1, 50));
    std::string tmpl = a.get("dir", "/tmp") + "/facet-update-bench-XXXXXX";
    if (!::mkdtemp(tmpl.data())) throw std::runtime_error("cannot make a folder in " + a.get("dir", "/tmp"));
    const std::string dir = tmpl;
    std::vector<uint8_t> payload(mib << 20);
    std::mt19937_64 rng(1);
    for (size_t i = 0; i < payload.size(); i += 8) {
      uint64_t x = rng();
      std::memcpy(&payload[i], &x, std::min<size_t>(8, payload.size() - i));
    }
    auto kp = make_key_pair();
    auto img = pack_image(payload, PackOptions{"bench", {1, 0, 0}, chunk}, kp->second);
    if (!img) throw std::runtime_error(img.error().message);
    std::vector<double> raw, inst;
    for (int r = 0; r < runs; ++r) {
      {
        fs::remove(dir + "/raw.img");
        auto io = open_file_io(dir + "/raw.img", true);
        const double t0 = now_s();
        for (size_t off = 0; off < payload.size(); off += block) {
          if (auto w = (*io)->write(off, {payload.data() + off, std::min(block, payload.size() - off)}); !w)
            throw std::runtime_error(w.error().message);
        }
        if (auto s = (*io)->sync(); !s) throw std::runtime_error(s.error().message);
        raw.push_back(double(payload.size()) / (now_s() - t0) / 1e6);
      }
      {
        for (const char* n : {"/a.img", "/b.img", "/state"}) fs::remove(dir + n);
        auto sa = open_file_io(dir + "/a.img", true), sb = open_file_io(dir + "/b.img", true), st = open_file_io(dir + "/state", true);
        Installer installer(Slots{{sa->get(), sb->get()}, st->get()}, Policy{"bench", {kp->first}, false, 3});
        const double t0 = now_s();
        if (auto b = installer.begin("bench"); !b) throw std::runtime_error(b.error().message);
        for (size_t off = 0; off < img->size(); off += block) {
          if (auto w = installer.write({img->data() + off, std::min(block, img->size() - off)}); !w)
            throw std::runtime_error(w.error().message);
        }
        auto f = installer.finish();
        if (!f) throw std::runtime_error(f.error().message);
        inst.push_back(double(payload.size()) / (now_s() - t0) / 1e6);
      }
    }
    fs::remove_all(dir);
    std::printf("payload %zu MiB, blocks of %zu bytes, chunks of %u bytes, %d run(s), files in %s\n", mib, block, chunk,
                runs, a.get("dir", "/tmp").c_str());
    std::printf("raw_write_mb_s=%.1f install_mb_s=%.1f ratio=%.2f mib=%zu block=%zu chunk=%u runs=%d\n", median(raw),
                median(inst), median(inst) / median(raw), mib, block, chunk, runs);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "facet-update-bench: %s\n", e.what());
    return 2;
  }
}
