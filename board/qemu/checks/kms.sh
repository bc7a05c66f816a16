# Sourced by the kms check scripts: finding a DRM card, facetd with the display sink on it.

card_of() {  # DRIVER -> /dev/dri/cardN, by the DRM driver name (debugfs dri/N/name)
  local n
  for n in /sys/kernel/debug/dri/[0-9]*/name; do
    [ "$(cut -d' ' -f1 "$n")" = "$1" ] && { echo "/dev/dri/card$(basename "$(dirname "$n")")"; return 0; }
  done
  return 1
}
# load_card MODULE DRIVER: loads the driver, prints its card ("" when none appeared).
load_card() {
  modprobe "$1" || echo "modprobe $1 failed" >&2
  wait_for 20 card_of "$2" > /dev/null
  card_of "$2" || true
}

clip=$clip_y4m

# facetd_display CARD TAG [MAX_FRAMES]: facetd in the background, display sink on CARD at 640x480.
facetd_display() {
  cat > "/tmp/$2.json" <<EOF
{ "schema_version": 1, "board": "qemu",
  "camera": { "uri": "replay:$clip?loop=1" },
  "sinks": { "display": { "backend": "kms", "device": "$1", "mode": "640x480", "pip": false } },
  "log_level": "info", "status_interval_ms": 200 }
EOF
  "$bin/facetd" --board qemu --board-dir "$FACET_ROOT/board" --config "/tmp/$2.json" ${3:+--max-frames $3} \
    > "/tmp/$2.out" 2> "/tmp/$2.err" &
  echo $! > "/tmp/$2.pid"
}

# stop_facetd TAG: SIGTERM, then the summary's display sink counters must show no error.
stop_facetd() {
  local pid rc=0
  pid=$(cat "/tmp/$1.pid")
  kill -TERM "$pid" 2>/dev/null || true
  wait_for 30 bash -c "! kill -0 $pid" || { kill -KILL "$pid"; die "facetd did not stop on SIGTERM"; }
  wait "$pid" || rc=$?
  grep -v "status:" "/tmp/$1.err" | tail -n 20
  grep "sink display" "/tmp/$1.out" || true
  [ $rc -eq 0 ] || die "facetd exit status $rc: $(grep -i 'error\|fail' "/tmp/$1.err" | tail -n1)"
}

# The sink has presented a frame: the CRTC is active with facetd's 640x480 framebuffer (debugfs).
presented() {  # DRI-DEBUGFS-DIR
  grep -q "size=640x480" "$1/state" && grep -q "active=1" "$1/state"
}

kms_dump() {  # CARD TAG
  [ -n "$1" ] || die "no $2 DRM card ($(ls /sys/class/drm))"
  "$bin/facet-avatar" kms-dump --device "$1" --out "/tmp/kms_$2.json"
  cp "/tmp/kms_$2.json" /out/ 2>/dev/null || true
  python3 - "/tmp/kms_$2.json" << 'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
conns = [c for c in d["connectors"] if c["connected"] and c.get("modes")]
print({k: (len(v) if isinstance(v, list) else v) for k, v in d.items()}, [c["name"] for c in conns])
if not conns:
    raise SystemExit(f"{sys.argv[1]}: no connected connector with modes")
EOF
}

