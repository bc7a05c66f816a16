#!/usr/bin/env bash
# facetd's USB webcam (output/usb/uvc, docs/uvc.md) on the patched, isochronous-capable dummy_hcd:
# a check script for the emulated board's harness (board/qemu/checks/, its lib.sh protocol).
# facetd serves UVC (plus HID, head tracker, control, NCM) from a replayed test pattern; the same
# guest's uvcvideo stands for the PC and captures through facet's own V4L2 backend
# (facet-hal-probe --save writes the luma it read), which is compared pixel by pixel with the
# pattern; then STREAMOFF/ON cycles, a format change, an unplug/replug (soft_connect), a UDC
# unbind/rebind (facetd reattaches to the new node), HID reports throughout, and a clean stop.
# Run on Debian's 6.1.0-59 kernel with the patched dummy_hcd: all 9 checks passed (VM 261 s).
# facet-vm-timeout: 600
# (facetd, the tracker and the encoder share two TCG vCPUs with the host side: about 6 minutes)
. "$(dirname "$0")/lib.sh"
plan uvc-up uvc-formats uvc-yuyv uvc-mjpeg uvc-restream uvc-hid-alongside uvc-replug uvc-rebind uvc-down
# Host-side drivers first, so the gadget is claimed as soon as it enumerates.
for m in dummy_hcd libcomposite usb_f_hid usb_f_ncm usb_f_fs usb_f_uvc usbhid hid-generic cdc_ncm uvcvideo; do
  modprobe $m || die "modprobe $m failed"
done
G=/sys/kernel/config/usb_gadget/facet
PAT=/tmp/pattern.y4m

# 640×480 grey: top half a left→right ramp 0..255, bottom half the mirrored ramp.
python3 - "$PAT" << 'PY'
import sys
w, h = 640, 480
row = bytes(round(255 * x / (w - 1)) for x in range(w))
img = row * (h // 2) + bytes(reversed(row)) * (h // 2)
with open(sys.argv[1], "wb") as f:
    f.write(b"YUV4MPEG2 W640 H480 F10:1 Ip A1:1 Cmono\n")
    for _ in range(4):
        f.write(b"FRAME\n" + img)
PY

host_node() {  # the uvcvideo capture node of 1209:0001 (index 0; index 1 is its metadata node)
  local v
  for v in /sys/class/video4linux/video*; do
    [ "$(basename "$(readlink -f "$v/device/driver")")" = uvcvideo ] || continue
    [ "$(cat "$v/index")" = 0 ] || continue
    echo "/dev/$(basename "$v")"
    return 0
  done
  return 1
}

no_host_node() { ! host_node > /dev/null; }

# capture NAME URI-QUERY COUNT: host-side capture through facet's v4l2 backend, luma saved to /tmp/NAME.pgm
capture() {
  local node
  node=$(host_node) || die "no uvcvideo node on the host side"
  timeout 120 "$bin/facet-hal-probe" --max "$3" --timeout-ms 20000 --save "/tmp/$1.pgm" "v4l2:$node?$2" \
    > "/tmp/$1.out" 2> "/tmp/$1.err" || {
    grep uvc /tmp/d.err | tail -n 8
    dmesg | grep -iE "uvc|usb 1-1" | tail -n 8
    die "capture $1 ($node?$2): $(tail -n 1 /tmp/$1.err)"
  }
  cat "/tmp/$1.err" "/tmp/$1.out"
  [ "$(kv frames < "/tmp/$1.out")" = "$3" ] || die "capture $1: $(tail -n 1 /tmp/$1.out)"
}

# verify PGM MAX_MEAN_ERR MAX_ERR [jpeg]: the luma against the pattern's grey value at the same
# relative position: YUYV carries BT.601 limited range (16 + 219 g / 255, exact at the camera's
# size), a JPEG full range (JFIF: Y = g); rows near the middle seam left out when scaled.
verify() {
  python3 - "$1" "$2" "$3" "${4:-yuyv}" << 'PY' || die "$(tail -n 1 /tmp/py.err)"
import sys
def bad(m):
    open("/tmp/py.err", "w").write(m + "\n"); print(m); sys.exit(1)
data = open(sys.argv[1], "rb").read()
parts = data.split(b"\n", 3)
w, h = map(int, parts[1].split()); pix = parts[3]
if len(pix) != w * h: bad("%s: %d bytes for %dx%d" % (sys.argv[1], len(pix), w, h))
def grey(x, y):  # the pattern at output pixel (x, y), sampled at its centre
    sx = (x + 0.5) * 640 / w - 0.5; sy = (y + 0.5) * 480 / h
    g = 255 * min(max(sx, 0), 639) / 639
    return g if sy < 240 else 255 * min(max((640 - 1) - sx, 0), 639) / 639
err, worst, n = 0, 0, 0
for y in range(0, h, 2):
    if w != 640 and abs((y + 0.5) * 480 / h - 240) < 8: continue
    for x in range(y % 4, w, 4):
        g = grey(x, y)
        if sys.argv[4] == "jpeg": want = g
        elif w == 640: want = (220 * round(g) + 128) // 256 + 16
        else: want = 16 + 219 * g / 255
        d = abs(pix[y * w + x] - want)
        err += d; worst = max(worst, d); n += 1
mean = err / n
print("%s: %dx%d, %d pixels compared, mean |error| %.2f, max %.0f" % (sys.argv[1], w, h, n, mean, worst))
if mean > float(sys.argv[2]) or worst > float(sys.argv[3]):
    bad("%s differs from the pattern: mean %.2f (limit %s), max %.0f (limit %s)" % (sys.argv[1], mean, sys.argv[2], worst, sys.argv[3]))
PY
}

up() {
  cat > /tmp/uvc.json << EOF2
{ "schema_version": 1, "board": "qemu", "camera": { "uri": "replay:$PAT?loop=1&fps=10" },
  "sinks": { "uvc": { "overlay": true } }, "usb": { "enabled": true }, "log_level": "info" }
EOF2
  spawn d /tmp/d.out /tmp/d.err "$bin/facetd" --board qemu --board-dir "$FACET_ROOT/board" --config /tmp/uvc.json
  wait_for 90 bash -c "lsusb -d 1209:0001" || die "facetd's gadget did not enumerate: $(tail -n 5 /tmp/d.err)"
  wait_for 60 host_node || die "uvcvideo made no node: $(dmesg | grep -i uvc | tail -n 5)"
  grep -E "uvc" /tmp/d.err
  ls $G/functions/uvc.usb0/streaming/uncompressed/u $G/functions/uvc.usb0/streaming/mjpeg/m
  cat $G/functions/uvc.usb0/streaming_maxpacket
  lsusb -d 1209:0001 -v 2>/dev/null | grep -E "bInterfaceClass|wMaxPacketSize|bInterval" || true
}

formats() {
  local node
  node=$(host_node)
  v4l2-ctl -d "$node" --list-formats-ext | tee /tmp/fmt.out
  grep -q "'YUYV'" /tmp/fmt.out || die "no YUYV format: $(tr '\n' ' ' < /tmp/fmt.out)"
  grep -q "'MJPG'" /tmp/fmt.out || die "no MJPEG format"
  grep -q "Size: Discrete 640x480" /tmp/fmt.out || die "no 640x480"
  grep -q "Size: Discrete 1280x720" /tmp/fmt.out || die "no 1280x720"
  # The replayed pattern runs at 10 fps: the camera caps every mode there.
  grep -q "(10.000 fps)" /tmp/fmt.out || die "no 10 fps interval (the camera's rate)"
  ! grep -q "(30.000 fps)" /tmp/fmt.out || die "30 fps offered although the camera gives 10"
}

yuyv() {
  capture yuyv "width=640&height=480&format=yuyv" 8
  # Same size as the camera: the grey → YUYV conversion is exact (BT.601 limited range).
  verify /tmp/yuyv.pgm 0 0
}

mjpeg() {
  capture mjpeg "width=1280&height=720&format=mjpeg" 5
  verify /tmp/mjpeg.pgm 3 40 jpeg
  grep "committed\|streaming" /tmp/d.err | tail -n 4
}

restream() {
  local n before after
  before=$(grep -c "uvc: streaming" /tmp/d.err)
  for n in 1 2; do capture "again$n" "width=640&height=480&format=yuyv" 3; done
  verify /tmp/again2.pgm 0 0
  after=$(grep -c "uvc: streaming" /tmp/d.err)
  [ $((after - before)) -eq 2 ] || die "facetd logged $((after - before)) STREAMONs for 2 captures"
  [ "$(grep -c 'uvc: host stopped streaming' /tmp/d.err)" -ge 4 ] || die "STREAMOFF not seen each time: $(grep -c 'host stopped' /tmp/d.err)"
}

hid_alongside() {
  # Report 1 keeps flowing while the webcam streams.
  timeout 120 "$bin/facetctl" stream --json --count 10 --timeout-ms 20000 > /tmp/stream.out 2> /tmp/stream.err &
  local spid=$!
  capture during "width=640&height=480&format=yuyv" 5
  wait $spid || die "facetctl stream while streaming: $(tail -n 1 /tmp/stream.err)"
  [ "$(grep -c '^{' /tmp/stream.out)" -eq 10 ] || die "$(grep -c '^{' /tmp/stream.out) HID reports, expected 10"
  tail -n 1 /tmp/stream.out | cut -c1-200
}

replug() {
  # The PC lets go of the device and takes it again (deauthorize / authorize the port's device:
  # SET_CONFIGURATION 0 then 1, i.e. DISCONNECT then CONNECT on the gadget). facetd keeps the node
  # open and serves again. (dummy_udc's soft_connect disconnect/connect left the device
  # unenumerable in one run, EPROTO on every descriptor read; not tried without UVC: not used.)
  local dev
  dev=$(dirname "$(grep -l '^1209$' /sys/bus/usb/devices/*/idVendor | head -n 1)")
  [ -n "$dev" ] || die "no 1209:0001 in /sys/bus/usb/devices"
  echo 0 > "$dev/authorized"
  wait_for 20 no_host_node || die "the uvcvideo node stayed after deauthorizing"
  wait_for 20 grep -q "uvc: host disconnected" /tmp/d.err || die "facetd saw no DISCONNECT"
  echo 1 > "$dev/authorized"
  wait_for 60 host_node || die "no uvcvideo node after the replug"
  capture replug "width=640&height=480&format=yuyv" 3
  verify /tmp/replug.pgm 0 0
  timeout 120 "$bin/facetctl" stream --count 3 --timeout-ms 20000 | tail -n 1 || die "report 1 did not come back"
}

rebind() {
  # The gadget is unbound and bound again under facetd: the kernel unregisters the UVC node and
  # waits for facetd to let go of it; facetd then reattaches to the new one.
  timeout 30 sh -c "echo '' > $G/UDC" || die "unbinding the UDC hung (facetd did not release the UVC node)"
  wait_for 20 bash -c "! lsusb -d 1209:0001" || die "still on the bus after unbinding"
  grep "closed; waiting" /tmp/d.err | tail -n 1
  echo dummy_udc.0 > $G/UDC
  wait_for 60 bash -c "grep -q 'uvc: reattached' /tmp/d.err" || die "facetd did not reattach: $(grep uvc /tmp/d.err | tail -n 3)"
  wait_for 60 bash -c "lsusb -d 1209:0001" || die "not back on the bus after binding again"
  wait_for 60 host_node || die "no uvcvideo node after the rebind"
  capture rebind "width=1280&height=720&format=mjpeg" 3
  verify /tmp/rebind.pgm 3 40 jpeg
  kill -0 "$(cat /tmp/d.pid)" || die "facetd exited (status $(cat /tmp/d.rc 2>/dev/null)): $(tail -n 3 /tmp/d.err)"
}

down() {
  stop_spawned d 60  # its exit status too: a crash in the stop path ends facetd without its stop lines
  grep "uvc: stopped" /tmp/d.err || die "no uvc stop line: $(tail -n 3 /tmp/d.err)"
  grep "sink" /tmp/d.out || true
  grep -q "^end=stopped" /tmp/d.out || die "facetd's summary: $(tail -n 1 /tmp/d.out | cut -c1-200)"
  grep -q "uvc: stopped: attaches=2 .* buffers_mapped=0" /tmp/d.err || die "$(grep 'uvc: stopped' /tmp/d.err)"
  local published
  published=$(sed -n 's/.*sink uvc *published=\([0-9]*\).*/\1/p' /tmp/d.out | tail -n 1)
  [ "${published:-0}" -ge 30 ] || die "the uvc sink published ${published:-?} frames for 30 captured"
  [ ! -e $G ] || die "the gadget folder is still there"
}

check uvc-up up
check uvc-formats formats
check uvc-yuyv yuyv
check uvc-mjpeg mjpeg
check uvc-restream restream
check uvc-hid-alongside hid_alongside
check uvc-replug replug
check uvc-rebind rebind
check uvc-down down
done_
