#!/usr/bin/env bash
# hal's libcamera: backend (facet-hal-probe) against vimc, the kernel's virtual media-controller
# camera, through Debian's libcamera and its vimc pipeline handler; udevd runs (libcamera finds
# cameras through udev).
# facet-vm-group: cameras
. "$(dirname "$0")/lib.sh"
plan libcamera-list libcamera-capture

modprobe vimc || die "modprobe vimc failed"
export SYSTEMD_IGNORE_CHROOT=1  # else udevadm refuses to work in a chroot
/lib/systemd/systemd-udevd --daemon
udevadm trigger --action=add
udevadm settle -t 60 || echo "udevadm settle timed out"
cam -l > /tmp/cam-l.txt 2>&1 || true
cp /tmp/cam-l.txt /out/ 2>/dev/null

list() {
  "$bin/facet-hal-probe" list | tee /tmp/list.txt
  grep -q "^libcamera:" /tmp/list.txt || die "facet lists no libcamera camera (cam -l: $(grep -c "^[0-9]*:" /tmp/cam-l.txt) cameras)"
}

capture() {
  local uri
  uri=$(grep -m1 "^libcamera:" /tmp/list.txt | cut -f1)
  [ -n "$uri" ] || die "no libcamera camera listed"
  if ! "$bin/facet-hal-probe" --max 5 --timeout-ms 5000 --save /tmp/lc.pgm "$uri" > /tmp/p.out 2> /tmp/p.err; then
    cat /tmp/p.err
    # A camera whose formats facet cannot read is a missing feature of the backend, not a
    # broken path: reported pending with the formats the camera has.
    if grep -q "ENOTSUP: .*camera offers .* (facet reads " /tmp/p.err; then
      cam -c1 -I > /tmp/cam-info.txt 2>&1 || true
      local have
      have=$(sed -n 's/.*Pixelformat: \([A-Za-z0-9_]*\).*/\1/p' /tmp/cam-info.txt | sort -u | tr '\n' ' ')
      skip_pending "$(grep -o "camera offers .*" /tmp/p.err | tail -n1); the camera's stream formats: ${have:-see cam -c1 -I}"
    fi
    die "probe $uri failed: $(grep 'facet-hal-probe:' /tmp/p.err | tail -n1)"
  fi
  cat /tmp/p.out /tmp/p.err
  [ "$(kv frames < /tmp/p.out)" = 5 ] || die "5 frames asked, got $(kv frames < /tmp/p.out)"
  local w h
  w=$(kv width < /tmp/p.out)
  h=$(kv height < /tmp/p.out)
  [ "$w" -gt 0 ] && [ "$h" -gt 0 ] || die "frames have no size: $(tail -n1 /tmp/p.out)"
  grep -q "${w}x${h}" /tmp/p.err || die "frame size ${w}x${h} differs from the opened line: $(head -n1 /tmp/p.err)"
  # vimc draws a test pattern: the luma the tracker would read has content, not one flat value.
  python3 - /tmp/lc.pgm "$w" "$h" << 'PY' || die "$(tail -n 1 /tmp/py.err)"
import sys
data = open(sys.argv[1], 'rb').read()
w, h = int(sys.argv[2]), int(sys.argv[3])
pix = data[len(data) - w * h:]
levels = len(set(pix))
lo, hi = min(pix), max(pix)
print(f"luma {w}x{h}: {levels} levels, range {lo}..{hi}")
if levels < 8 or hi - lo < 64:
    open('/tmp/py.err', 'w').write(f"the captured luma is flat: {levels} levels, range {lo}..{hi}\n")
    sys.exit(1)
PY
}

check libcamera-list list
check libcamera-capture capture
done_
