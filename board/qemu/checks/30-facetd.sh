#!/usr/bin/env bash
# facetd itself on the emulated board: the board profile board/qemu, the replay camera on the
# sample clip (vivid shows test patterns, not a face), the real tracker and the file sink; the
# JSON Lines it writes are checked field by field.
. "$(dirname "$0")/lib.sh"
plan facetd-replay-track

track() {
  local clip=$FACET_RUN/franck.mp4
  [ -s "$clip" ] || die "no sample clip in the run folder (build/samples/franck.mp4 on the host)"
  cat > /tmp/replay.json <<EOF
{ "schema_version": 1, "board": "qemu",
  "camera": { "uri": "replay:$clip?pace=fast" },
  "sinks": { "file": { "jsonl": "/tmp/results.jsonl", "video": "" } },
  "log_level": "info" }
EOF
  "$bin/facetd" --board qemu --board-dir "$FACET_ROOT/board" --config /tmp/replay.json --max-frames 300 \
    > /tmp/d.out 2> /tmp/d.err || die "facetd exit status $?: $(tail -n1 /tmp/d.err)"
  tail -n 12 /tmp/d.out
  local last
  last=$(tail -n1 /tmp/d.out)
  [ "$(kv end <<< "$last")" = max_frames ] || die "facetd ended with '$(kv end <<< "$last")', not max_frames: $last"
  [ "$(kv tracked <<< "$last")" = 300 ] || die "tracked=$(kv tracked <<< "$last"), expected 300"
  [ "$(kv track_errors <<< "$last")" = 0 ] || die "track errors: $last"
  python3 - /tmp/results.jsonl << 'EOF' || die "results.jsonl: $(tail -n1 /tmp/py.err)"
import json, math, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
def bad(msg):
    print(msg, file=sys.stderr)
    open("/tmp/py.err", "w").write(msg + "\n")
    sys.exit(1)
if len(rows) < 250:
    bad(f"{len(rows)} rows for 300 tracked frames")
seqs = [r["seq"] for r in rows]
if seqs != sorted(seqs) or len(set(seqs)) != len(seqs):
    bad("seq is not strictly increasing")
tracking = [r for r in rows if r["state"] == "tracking"]
if len(tracking) < 0.8 * len(rows):
    bad(f"only {len(tracking)} of {len(rows)} rows tracking (the clip shows one face throughout)")
for r in tracking:
    if len(r["blendshapes"]) != 52 or len(r["landmarks"]) != 68:
        bad(f"seq {r['seq']}: {len(r['blendshapes'])} blendshapes, {len(r['landmarks'])} landmarks")
    if not all(0.0 <= v <= 1.0 for v in r["blendshapes"].values()):
        bad(f"seq {r['seq']}: a blendshape weight outside [0, 1]")
    q = r["rotation"]
    if abs(math.sqrt(sum(v * v for v in q)) - 1) > 1e-3:
        bad(f"seq {r['seq']}: rotation quaternion norm {math.sqrt(sum(v * v for v in q)):.4f}")
    xs = [p[0] for p in r["landmarks"]]
    ys = [p[1] for p in r["landmarks"]]
    if not (0 <= min(xs) and max(xs) <= r["frame_width"] and 0 <= min(ys) and max(ys) <= r["frame_height"]):
        bad(f"seq {r['seq']}: landmarks outside the {r['frame_width']}x{r['frame_height']} frame")
yaw = [r["pose"]["yaw"] for r in tracking]
print(f"rows={len(rows)} tracking={len(tracking)} yaw {min(yaw):.1f}..{max(yaw):.1f} deg")
EOF
}

check facetd-replay-track track
done_
