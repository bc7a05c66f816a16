// facet-powercut: cuts the power of a simulated device at every write and sync of an update's
// life and at seeded random points, reboots it, and checks it always boots a verified, signed slot
// (firmware/include/facet/firmware/update/powercut.h; docs/updates.md "Power cuts").
//   facet-powercut [--random N] [--seed S] [--no-boundaries] [--payload-bytes N] [--chunk-size N]
// Exit status 0 when every check held, 1 otherwise, 2 on usage errors. The last line is
//   boundaries=<b> random=<r> unbootable=<u> rejected_before_write=<p>%

#include <cstdio>
#include <string>

#include "facet/firmware/update/image.h"
#include "facet/firmware/update/powercut.h"
#include "facet/hal/args.h"

using namespace facet;
using namespace facet::firmware::update;

int main(int argc, char** argv) {
  try {
    hal::Args a(argc, argv, {"help", "no-boundaries"}, {"random", "seed", "payload-bytes", "chunk-size", "temp-dir"});
    if (a.has("help")) {
      std::printf(
          "usage: facet-powercut [--random N] [--seed S] [--no-boundaries] [--payload-bytes N] [--chunk-size N]\n"
          "                      [--temp-dir DIR]\n"
          "Power-cut harness for the A/B update engine: a simulated device is cut at every write and sync of\n"
          "boot → install → trial boot → mark good → boot (twice: a healthy and an unhealthy new system), and in\n"
          "N seeded random trials of 1-4 cuts (random tears, random loss of unsynced writes); after each cut\n"
          "it reboots and must boot a slot holding a signed image. Bad images (flipped manifest bytes,\n"
          "truncations, wrong key/board, downgrade) must be refused before any byte is written; config\n"
          "saves are cut at each step. Defaults: --random 0 --seed 1 --payload-bytes 98304 --chunk-size 16384.\n");
      return 0;
    }
    if (!a.positional.empty()) throw std::runtime_error("unexpected argument '" + a.positional[0] + "'");
    PowercutOptions o;
    o.boundaries = !a.has("no-boundaries");
    o.random = uint64_t(a.integer("random", 0, 0, 100000000));
    o.seed = uint64_t(a.integer("seed", 1, 0, INT64_MAX));
    o.payload_bytes = uint32_t(a.integer("payload-bytes", o.payload_bytes, 1, 64 << 20));
    o.chunk_size = uint32_t(a.integer("chunk-size", o.chunk_size, kMinChunk, kMaxChunk));
    if ((o.chunk_size & (o.chunk_size - 1)) != 0) throw std::runtime_error("--chunk-size: " + a.get("chunk-size") + " is not a power of two");
    o.temp_dir = a.get("temp-dir", "/tmp");
    PowercutReport r = run_powercut(o);
    for (const auto& f : r.failures) std::fprintf(stderr, "facet-powercut: FAIL %s\n", f.c_str());
    const double p = r.bad_images ? 100.0 * double(r.rejected_before_write) / double(r.bad_images) : 0.0;
    std::printf("ops_per_life=%llu reboots=%llu random_trials=%llu healthy_rolled_back=%llu state_lies=%llu wrong_final=%llu bad_images=%llu "
                "tampered_payloads=%llu tampered_chunk_unwritten=%llu config_cuts=%llu config_lost=%llu result=%s\n",
                (unsigned long long)r.ops_per_life, (unsigned long long)r.reboots, (unsigned long long)r.random_trials,
                (unsigned long long)r.healthy_rolled_back, (unsigned long long)r.state_lies, (unsigned long long)r.wrong_final,
                (unsigned long long)r.bad_images, (unsigned long long)r.tampered_payloads,
                (unsigned long long)r.tampered_chunk_unwritten, (unsigned long long)r.config_cuts,
                (unsigned long long)r.config_lost, r.ok() ? "ok" : "FAILED");
    std::printf("boundaries=%llu random=%llu unbootable=%llu rejected_before_write=%.1f%%\n", (unsigned long long)r.boundaries,
                (unsigned long long)r.random_cuts, (unsigned long long)r.unbootable, p);
    return r.ok() ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "facet-powercut: %s\n", e.what());
    return 2;
  }
}
