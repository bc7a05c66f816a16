#!/usr/bin/env bash
# facetd itself on the emulated board: the board profile board/qemu, the replay camera on the
# sample clip (vivid shows test patterns, not a face), the real tracker and the file sink; the
# JSON Lines it writes are checked field by field. Then the same through the real V4L2 path:
# v4l2loopback (built from Debian's v4l2loopback-source) shows the clip, written into its output
# node by facet-v4l2-feed, and facetd captures the other end with hal's v4l2 backend and tracks.
# facet-vm-group: cameras
# facetd-replay-track decodes franck.mp4 through hal's video module (facet/hal/module.h): the VM
# gets that module's libraries in its initramfs too (run-tests.sh).
# facet-vm-libs: media
. "$(dirname "$0")/lib.sh"
plan facetd-replay-track facetd-v4l2loopback-track

# facetd's config for camera URI, with the file sink writing JSONL: facetd_config URI JSONL > FILE
facetd_config() {
  printf '{ "schema_version": 1, "board": "qemu", "camera": { "uri": "%s" },\n' "$1"
  printf '  "sinks": { "file": { "jsonl": "%s", "video": "" } }, "log_level": "info" }\n' "$2"
}

track() {
  local clip=$FACET_RUN/franck.mp4
  [ -s "$clip" ] || die "no sample clip in the run folder (build/samples/franck.mp4 on the host)"
  facetd_config "replay:$clip?pace=fast" /tmp/results.jsonl > /tmp/replay.json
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

loopback_track() {
  local clip=$clip_y4m dev=/dev/video9 feed
  [ -s "$clip" ] || die "no sample clip in the run folder (build/samples/franck.mp4 on the host)"
  # exclusive_caps: the node offers capture only while a writer feeds it, as a camera-only node.
  modprobe v4l2loopback devices=1 video_nr=9 card_label=facet-loopback exclusive_caps=1 ||
    die "modprobe v4l2loopback failed"
  wait_for 10 test -c $dev || die "no $dev after loading v4l2loopback"
  "$bin/facet-v4l2-feed" --fps 10 "replay:$clip?loop=1" $dev > /tmp/feed.out 2> /tmp/feed.err &
  feed=$!
  wait_for 60 v4l2-ctl -d $dev --get-fmt-video > /dev/null ||
    die "v4l2loopback offers no capture format: $(cat /tmp/feed.out /tmp/feed.err | tail -n 2)"
  cat /tmp/feed.out
  v4l2-ctl -d $dev --info --get-fmt-video | grep -E "Card type|Driver name|Width|Pixel Format"
  facetd_config "v4l2:$dev" /tmp/loopback.jsonl > /tmp/loopback.json
  local rc=0
  timeout 240 "$bin/facetd" --board qemu --board-dir "$FACET_ROOT/board" --config /tmp/loopback.json \
    --max-frames 40 > /tmp/dl.out 2> /tmp/dl.err || rc=$?
  kill -TERM $feed 2>/dev/null || true
  wait $feed || true
  tail -n 1 /tmp/feed.out
  grep -iE "camera|v4l2" /tmp/dl.err | head -n 5
  tail -n 6 /tmp/dl.out
  [ $rc -eq 0 ] || die "facetd exit status $rc: $(tail -n1 /tmp/dl.err)"
  local last
  last=$(tail -n1 /tmp/dl.out)
  [ "$(kv end <<< "$last")" = max_frames ] || die "facetd ended with '$(kv end <<< "$last")', not max_frames: $last"
  grep -q "v4l2:$dev" /tmp/dl.err || die "facetd's log does not name the camera v4l2:$dev"
  python3 - /tmp/loopback.jsonl "$(sed -n 's/.*YUYV \([0-9]*\)x\([0-9]*\).*/\1 \2/p' /tmp/feed.out)" << 'PY' || die "loopback.jsonl: $(tail -n1 /tmp/py.err)"
import json, math, sys
def bad(msg):
    print(msg); open("/tmp/py.err", "w").write(msg + "\n"); sys.exit(1)
w, h = map(int, sys.argv[2].split())
rows = [json.loads(l) for l in open(sys.argv[1])]
if len(rows) < 30: bad(f"{len(rows)} rows for 40 frames")
tracking = [r for r in rows if r["state"] == "tracking"]
if len(tracking) < 0.8 * len(rows):
    bad(f"only {len(tracking)} of {len(rows)} rows tracking (the loopback shows the clip's one face)")
for r in tracking:
    if (r["frame_width"], r["frame_height"]) != (w, h):
        bad(f"seq {r['seq']}: frame {r['frame_width']}x{r['frame_height']}, the feeder wrote {w}x{h}")
    if len(r["landmarks"]) != 68 or len(r["blendshapes"]) != 52:
        bad(f"seq {r['seq']}: {len(r['landmarks'])} landmarks, {len(r['blendshapes'])} weights")
    xs = [p[0] for p in r["landmarks"]]; ys = [p[1] for p in r["landmarks"]]
    if not (0 <= min(xs) and max(xs) <= w and 0 <= min(ys) and max(ys) <= h):
        bad(f"seq {r['seq']}: landmarks outside the {w}x{h} frame")
    q = r["rotation"]
    if abs(math.sqrt(sum(v * v for v in q)) - 1) > 1e-3: bad(f"seq {r['seq']}: rotation not a unit quaternion")
yaw = [r["pose"]["yaw"] for r in tracking]
print(f"rows={len(rows)} tracking={len(tracking)} at {w}x{h} through v4l2loopback; yaw {min(yaw):.1f}..{max(yaw):.1f} deg")
PY
}

check facetd-v4l2loopback-track loopback_track
done_
