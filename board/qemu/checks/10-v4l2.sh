#!/usr/bin/env bash
# hal's v4l2: backend (facet-hal-probe) and facetd's camera recovery against vivid, the kernel's
# virtual camera: format negotiation, the frame timeout, an unplug (unbinding the driver) and the
# return of the device.
# facet-vm-group: cameras
. "$(dirname "$0")/lib.sh"
plan v4l2-negotiate v4l2-adjusted-size v4l2-refused-format v4l2-frame-rate v4l2-timeout \
  v4l2-unplug v4l2-replug facetd-v4l2-reopen

modprobe vivid n_devs=1 node_types=0x1 || die "modprobe vivid failed"
dev=/dev/video0
unbind=/sys/bus/platform/drivers/vivid/unbind
bind=/sys/bus/platform/drivers/vivid/bind
wait_for 20 test -c $dev || echo "no $dev after modprobe vivid"
v4l2-ctl -d $dev --list-formats-ext > /tmp/vivid-formats.txt 2>&1 || true
cp /tmp/vivid-formats.txt /out/ 2>/dev/null

probe() { "$bin/facet-hal-probe" "$@"; }

# The driver's current format as "WIDTHxHEIGHT FOURCC" (after facet's S_FMT it is what facet set).
driver_format() {
  v4l2-ctl -d $dev --get-fmt-video > /tmp/fmt.txt
  echo "$(sed -n 's|.*Width/Height *: *\([0-9]*\)/\([0-9]*\).*|\1x\2|p' /tmp/fmt.txt)" \
    "$(sed -n "s|.*Pixel Format *: *'\([^']*\)'.*|\1|p" /tmp/fmt.txt)"
}

negotiate() {
  probe --max 5 "v4l2:$dev?width=640&height=480&format=yuyv" > /tmp/p.out 2> /tmp/p.err || die "probe failed: $(tail -n1 /tmp/p.err)"
  cat /tmp/p.out /tmp/p.err
  [ "$(kv frames < /tmp/p.out)" = 5 ] || die "5 frames asked, got $(kv frames < /tmp/p.out)"
  [ "$(kv width < /tmp/p.out)x$(kv height < /tmp/p.out)" = 640x480 ] || die "frames are not 640x480: $(tail -n1 /tmp/p.out)"
  grep -q "yuyv 640x480" /tmp/p.err || die "opened line does not say yuyv 640x480: $(head -n1 /tmp/p.err)"
  [ "$(driver_format)" = "640x480 YUYV" ] || die "the driver holds $(driver_format), not 640x480 YUYV"
  # Without format=: facet's preference order (NV12, YUYV, GREY, MJPEG) over what vivid lists.
  local want="" f
  for f in NV12 YUYV GREY MJPG; do
    grep -q "'$f'" /tmp/vivid-formats.txt && { want=$f; break; }
  done
  [ -n "$want" ] || die "vivid lists none of NV12 YUYV GREY MJPG: $(grep -o "'[A-Z0-9]*'" /tmp/vivid-formats.txt | tr '\n' ' ')"
  probe --max 3 "v4l2:$dev" > /tmp/p.out 2> /tmp/p.err || die "probe (auto format) failed: $(tail -n1 /tmp/p.err)"
  cat /tmp/p.out /tmp/p.err
  local got
  got=$(driver_format)
  [ "${got#* }" = "$want" ] || die "auto format: driver holds ${got#* }, facet's order over vivid's list gives $want"
}

adjusted_size() {
  # A size vivid does not offer: facet must run with, and report, what the driver chose.
  probe --max 3 "v4l2:$dev?width=700&height=500&format=yuyv" > /tmp/p.out 2> /tmp/p.err || die "probe failed: $(tail -n1 /tmp/p.err)"
  cat /tmp/p.out /tmp/p.err
  local drv got
  drv=$(driver_format)
  got="$(kv width < /tmp/p.out)x$(kv height < /tmp/p.out)"
  [ "$got" != 700x500 ] || die "vivid accepted 700x500 (expected it to adjust; check the test)"
  [ "$got" = "${drv% *}" ] || die "frames are $got, the driver set ${drv% *}"
  grep -q "(asked 700x500)" /tmp/p.err || die "opened line does not report the adjustment: $(head -n1 /tmp/p.err)"
}

refused_format() {
  grep -q "'MJPG'\|'JPEG'" /tmp/vivid-formats.txt && die "vivid offers MJPEG here; this check needs a format it lacks"
  if probe --max 1 "v4l2:$dev?format=mjpeg" > /tmp/p.out 2> /tmp/p.err; then die "probe accepted format=mjpeg"; fi
  cat /tmp/p.err
  grep -q "format mjpeg not offered (driver has: " /tmp/p.err || die "unexpected error: $(tail -n1 /tmp/p.err)"
}

frame_rate() {
  # 10 fps: offered at 640x480 and not vivid's default (5).
  probe --max 2 "v4l2:$dev?width=640&height=480&format=yuyv&fps=10" > /tmp/p.out 2> /tmp/p.err || die "probe fps=10 failed: $(tail -n1 /tmp/p.err)"
  cat /tmp/p.out /tmp/p.err
  grep -q "@10.00 fps" /tmp/p.err || die "opened line does not say @10.00 fps: $(head -n1 /tmp/p.err)"
  v4l2-ctl -d $dev --get-parm | tee /tmp/parm.txt
  grep -q "Frames per second: 10.000" /tmp/parm.txt || die "the driver's rate is not 10 fps: $(grep -i 'per second' /tmp/parm.txt)"
}

timeout_() {
  # 1 frame per second and a 200 ms wait per next(): the probe must count timeouts and go on.
  probe --max 2 --timeout-ms 200 "v4l2:$dev?width=640&height=480&format=yuyv&fps=1" > /tmp/p.out 2> /tmp/p.err ||
    die "probe fps=1 failed: $(tail -n1 /tmp/p.err)"
  cat /tmp/p.out /tmp/p.err
  [ "$(kv frames < /tmp/p.out)" = 2 ] || die "2 frames asked, got $(kv frames < /tmp/p.out)"
  local t
  t=$(sed -n 's/.*timeouts \([0-9]*\).*/\1/p' /tmp/p.out)
  [ "${t:-0}" -ge 1 ] || die "no timeout counted at 1 fps with 200 ms waits (line: $(head -n1 /tmp/p.out))"
}

unplug() {
  # Stream, then unbind vivid under the reader: the probe must end with a disconnect error, not
  # hang in timeouts or crash.
  probe --timeout-ms 500 "v4l2:$dev?width=640&height=480&format=yuyv" > /tmp/u.out 2> /tmp/u.err &
  local pid=$!
  wait_for 30 grep -q '^opened' /tmp/u.err || die "probe did not open $dev: $(cat /tmp/u.err)"
  sleep 2  # let a few frames through (vivid runs at about 5 fps under TCG)
  echo vivid.0 > $unbind
  if ! wait_for 20 bash -c "! kill -0 $pid"; then
    kill $pid
    die "probe still running 20 s after the unbind: $(tr '\r' '\n' < /tmp/u.err | tail -n1)"
  fi
  local rc=0
  wait $pid || rc=$?
  cat /tmp/u.out /tmp/u.err
  [ $rc -eq 1 ] || die "probe exit status $rc after the unplug (expected 1)"
  grep -q "device disconnected\|device is gone" /tmp/u.err ||
    die "unplug not reported as a disconnect: $(grep 'facet-hal-probe:' /tmp/u.err | tail -n1)"
  [ ! -e $dev ] || die "$dev still exists after the unbind"
}

replug() {
  [ -e $dev ] && echo vivid.0 > $unbind
  echo vivid.0 > $bind
  wait_for 20 test -c $dev || die "$dev did not come back after bind"
  probe --max 3 "v4l2:$dev?width=640&height=480&format=yuyv" > /tmp/p.out 2> /tmp/p.err || die "probe after bind failed: $(tail -n1 /tmp/p.err)"
  cat /tmp/p.out
  [ "$(kv frames < /tmp/p.out)" = 3 ] || die "3 frames asked after the bind, got $(kv frames < /tmp/p.out)"
}

facetd_reopen() {
  # facetd on the board profile's camera: lose it (unbind), get it back (bind), frames again.
  cat > /tmp/v4l2.json <<EOF
{ "schema_version": 1, "board": "qemu",
  "camera": { "uri": "v4l2:$dev?width=640&height=480&format=yuyv", "timeout_ms": 500,
              "reopen": { "initial_ms": 100, "max_ms": 500 } },
  "sinks": { "file": { "jsonl": "/tmp/v4l2.jsonl", "video": "" } },
  "log_level": "info", "status_interval_ms": 200 }
EOF
  [ -e $dev ] || { echo vivid.0 > $bind; wait_for 20 test -c $dev; }
  "$bin/facetd" --board qemu --board-dir "$FACET_ROOT/board" --config /tmp/v4l2.json > /tmp/d.out 2> /tmp/d.err &
  local pid=$!
  trap 'tail -n 40 /tmp/d.err; tail -n 3 /tmp/d.out' EXIT
  wait_for 60 test -s /tmp/v4l2.jsonl || { kill $pid; die "facetd wrote no result from vivid: $(tail -n2 /tmp/d.err)"; }
  echo vivid.0 > $unbind
  wait_for 30 grep -q "camera lost" /tmp/d.err || { kill $pid; die "facetd did not notice the unbind: $(tail -n2 /tmp/d.err)"; }
  echo vivid.0 > $bind
  wait_for 60 grep -q "camera v4l2:.*: back" /tmp/d.err || { kill $pid; die "facetd did not reopen the camera: $(tail -n2 /tmp/d.err)"; }
  local n
  n=$(wc -l < /tmp/v4l2.jsonl)
  wait_for 60 bash -c "[ \$(wc -l < /tmp/v4l2.jsonl) -gt $((n + 2)) ]" || { kill $pid; die "no results after the reopen: $(tail -n2 /tmp/d.err)"; }
  kill -TERM $pid
  if ! wait_for 30 bash -c "! kill -0 $pid"; then
    kill -KILL $pid
    die "facetd still running 30 s after SIGTERM: $(tail -n2 /tmp/d.err)"
  fi
  local rc=0
  wait $pid || rc=$?
  [ $rc -eq 0 ] || die "facetd exit status $rc after SIGTERM"
  local last
  last=$(tail -n1 /tmp/d.out)
  [ "$(kv camera_losses <<< "$last")" = 1 ] || die "camera_losses is not 1: $last"
  [ "$(kv reopens <<< "$last")" -ge 1 ] || die "reopens is not >= 1: $last"
  grep "camera lost" /tmp/d.err | head -n1
}

check v4l2-negotiate negotiate
check v4l2-adjusted-size adjusted_size
check v4l2-refused-format refused_format
check v4l2-frame-rate frame_rate
check v4l2-timeout timeout_
check v4l2-unplug unplug
check v4l2-replug replug
check facetd-v4l2-reopen facetd_reopen
done_
