#!/usr/bin/env bash
# facet's USB peripheral on dummy_hcd, a check script for the emulated board's harness
# (board/qemu/checks/, its lib.sh protocol; copy it there to run it with board/qemu/run-tests.sh).
# facet-gadget, then facetd --usb, build the composite gadget of board qemu (f_hid report 1,
# FunctionFS head tracker + control, NCM); the same guest's host side (usbhid, hidraw, cdc_ncm,
# libusb through facetctl) stands for the PC. Needs the sample clip in the run folder (facetd part).
# Run on Debian's 6.1.0-59 kernel with dummy_hcd: all 14 checks passed.
# facet-vm-timeout: 480
# (202 s measured on a quiet machine; at a load average of 7 on 2 cores the VM passed 300 s mid-run)
. "$(dirname "$0")/lib.sh"
plan usb-bind usb-enumerate usb-hid-descriptors usb-head-tracker usb-control usb-dhcp usb-teardown facetd-usb-up facetd-stream facetd-head-tracker-reports facetd-control facetd-replug facetd-apply facetd-usb-down
for m in dummy_hcd libcomposite usb_f_hid usb_f_ncm usb_f_fs usbhid hid-generic cdc_ncm; do
  modprobe $m || die "modprobe $m failed"
done
G=/sys/kernel/config/usb_gadget/facet

bind() {
  "$bin/facet-gadget" up --board qemu --board-dir "$FACET_ROOT/board" > /tmp/fg.out 2> /tmp/fg.err &
  echo $! > /tmp/fg.pid
  wait_for 30 grep -q gadget=bound /tmp/fg.out || die "facet-gadget did not bind: $(tail -n3 /tmp/fg.err)"
  cat /tmp/fg.out /tmp/fg.err
  cat $G/UDC
  find $G -maxdepth 3 | sort | head -60
}

enumerate() {
  wait_for 30 bash -c "lsusb -d 1209:0001" || die "lsusb shows no 1209:0001: $(lsusb | tr '\n' ';')"
  lsusb -t
  lsusb -d 1209:0001 -v 2>&1 | grep -E "iManufacturer|iProduct|iSerial|bInterfaceClass|bInterfaceNumber|bEndpointAddress|wMaxPacketSize|bInterval|Report Descriptor|MS OS" || true
  "$bin/facetctl" list
  dmesg | grep -iE "usb|hid|ncm|ffs" | tail -n 30
}

hid_descriptors() {
  local n=0
  for u in /sys/class/hidraw/*/device/uevent; do
    grep -q 'HID_ID=0003:00001209:00000001' "$u" || continue
    d=$(dirname "$u")
    echo "$(dirname "$(dirname "$u")") $(od -An -tx1 "$d/report_descriptor" | tr -s ' \n' ' ' | cut -c1-60)"
    n=$((n + 1))
  done
  [ $n -eq 2 ] || die "$n facet hidraw devices, expected 2 (report 1, head tracker)"
  for u in /sys/class/hidraw/*/device/uevent; do
    grep -q 'HID_ID=0003:00001209:00000001' "$u" || continue
    d=$(dirname "$u")
    if cmp -s "$d/report_descriptor" $G/functions/hid.usb0/report_desc; then echo "report 1 descriptor matches configfs"; fi
  done
}

head_tracker() {
  python3 - << 'PY' || die "$(tail -n1 /tmp/py.err)"
import fcntl, glob, os, sys
def bad(m):
    open("/tmp/py.err", "w").write(m + "\n"); print(m); sys.exit(1)
def ioc(dir_, nr, size):  # _IOC(dir, 'H', nr, size)
    return (dir_ << 30) | (size << 16) | (ord('H') << 8) | nr
node = None
for u in glob.glob("/sys/class/hidraw/*/device/uevent"):
    if "HID_ID=0003:00001209:00000001" not in open(u).read(): continue
    desc = open(os.path.join(os.path.dirname(u), "report_descriptor"), "rb").read()
    if desc[:4] == bytes([0x05, 0x20, 0x09, 0xe1]):
        node = "/dev/" + u.split("/")[4]
if not node: bad("no hidraw with the head tracker's descriptor (05 20 09 e1)")
fd = os.open(node, os.O_RDWR)
buf = bytearray(40); buf[0] = 4
n = fcntl.ioctl(fd, ioc(3, 0x07, 40), buf, True)  # HIDIOCGFEATURE(40)
print("feature 4:", n, bytes(buf).hex())
if bytes(buf[1:24]) != b"#AndroidHeadTracker#1.0": bad("feature 4 description: %r" % bytes(buf[1:24]))
if bytes(buf[24:40]) == bytes(16): bad("persistent unique ID is all zero")
st = bytearray([3, 0x03 | (5 << 2)])
fcntl.ioctl(fd, ioc(3, 0x06, 2), st, True)  # HIDIOCSFEATURE(2)
got = bytearray(2); got[0] = 3
fcntl.ioctl(fd, ioc(3, 0x07, 2), got, True)
print("feature 3 after set:", bytes(got).hex())
if got != st: bad("feature 3 reads %s after setting %s" % (bytes(got).hex(), bytes(st).hex()))
PY
}

control() {
  "$bin/facetctl" status | tee /tmp/status.out
  grep -q '"board": "qemu"' /tmp/status.out || die "status: $(tr '\n' ' ' < /tmp/status.out)"
  "$bin/facetctl" config get | tail -n 3
  "$bin/facetctl" config set '{"log_level":"debug"}' | tail -n 2
  if "$bin/facetctl" config set '{"log_level":"loud"}' > /tmp/bad.out 2>&1; then die "an invalid patch was accepted"; fi
  cat /tmp/bad.out
  grep -q "log_level" /tmp/bad.out || die "the refusal does not name log_level: $(cat /tmp/bad.out)"
  if "$bin/facetctl" stats > /tmp/stats.out 2>&1; then die "stats answered without a loop"; fi
  grep -q "EAGAIN" /tmp/stats.out || die "stats: $(cat /tmp/stats.out)"
}

dhcp() {
  local host_if gad_if
  gad_if=$(cat $G/functions/ncm.usb0/ifname)
  ip addr show "$gad_if"
  ip -4 addr show "$gad_if" | grep -q "169.254.77.1/16" || die "$gad_if has no 169.254.77.1/16"
  for n in /sys/class/net/*; do
    [ "$(basename "$(readlink "$n/device/driver" 2>/dev/null)")" = cdc_ncm ] && host_if=$(basename "$n")
  done
  [ -n "$host_if" ] || die "no cdc_ncm interface on the host side"
  ip netns add pc
  ip link set "$host_if" netns pc
  ip -n pc link set "$host_if" up
  ip netns exec pc python3 - "$host_if" << 'PY' || die "$(tail -n1 /tmp/py.err)"
import socket, struct, sys, os
def bad(m):
    open("/tmp/py.err", "w").write(m + "\n"); print(m); sys.exit(1)
ifn = sys.argv[1]
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
s.setsockopt(socket.SOL_SOCKET, socket.SO_BINDTODEVICE, ifn.encode())
s.bind(("0.0.0.0", 68))
s.settimeout(5)
mac = bytes.fromhex(open("/sys/class/net/%s/address" % ifn).read().strip().replace(":", ""))
def msg(t, extra=b""):
    p = bytearray(240); p[0:3] = b"\x01\x01\x06"; p[4:8] = b"\x12\x34\x56\x78"; p[10] = 0x80
    p[28:34] = mac; p[236:240] = b"\x63\x82\x53\x63"
    return bytes(p) + bytes([53, 1, t]) + extra + b"\xff"
for t, want in ((1, 2), (3, 5)):
    s.sendto(msg(t, b"\x32\x04" + bytes([169, 254, 77, 2]) if t == 3 else b""), ("255.255.255.255", 67))
    try:
        r, _ = s.recvfrom(1500)
    except socket.timeout:
        bad("no DHCP reply to message type %d" % t)
    yi = ".".join(map(str, r[16:20]))
    print("reply type", r[242], "yiaddr", yi)
    if r[242] != want or yi != "169.254.77.2": bad("reply %d yiaddr %s to type %d" % (r[242], yi, t))
PY
  ip -n pc addr add 169.254.77.2/16 dev "$host_if"
  ip netns exec pc ping -c 3 -W 2 169.254.77.1 || die "no ping over NCM"
}

teardown() {
  kill -TERM "$(cat /tmp/fg.pid)"
  wait_for 20 bash -c "! kill -0 $(cat /tmp/fg.pid) 2>/dev/null" || die "facet-gadget did not exit"
  cat /tmp/fg.out; tail -n 5 /tmp/fg.err
  [ ! -e $G ] || die "the gadget folder is still there: $(ls $G)"
  ! lsusb -d 1209:0001 || die "the device is still on the bus"
}

check usb-bind bind
check usb-enumerate enumerate
check usb-hid-descriptors hid_descriptors
check usb-head-tracker head_tracker
check usb-control control
check usb-dhcp dhcp
check usb-teardown teardown

facetd_up() {
  local clip=$FACET_RUN/franck.mp4
  [ -s "$clip" ] || die "no sample clip in the run folder"
  cat > /tmp/usb.json <<EOF2
{ "schema_version": 1, "board": "qemu", "camera": { "uri": "replay:$clip?loop=1" },
  "sinks": {}, "usb": { "enabled": true }, "log_level": "info" }
EOF2
  ip netns del pc 2>/dev/null || true
  "$bin/facetd" --board qemu --board-dir "$FACET_ROOT/board" --config /tmp/usb.json > /tmp/d.out 2> /tmp/d.err &
  echo $! > /tmp/d.pid
  wait_for 60 bash -c "lsusb -d 1209:0001" || die "facetd's gadget did not enumerate: $(tail -n3 /tmp/d.err)"
  wait_for 60 bash -c "ls /sys/class/hidraw/ | grep -q hidraw" || die "no hidraw"
  sleep 2
  tail -n 5 /tmp/d.err
}

facetd_stream() {
  timeout 120 "$bin/facetctl" stream --json --count 20 --timeout-ms 20000 > /tmp/stream.out 2> /tmp/stream.err ||
    die "facetctl stream: $(tail -n1 /tmp/stream.err) $(tail -n1 /tmp/stream.out)"
  head -n 2 /tmp/stream.out | cut -c1-300
  tail -n 1 /tmp/stream.out
  [ "$(grep -c '^{' /tmp/stream.out)" -eq 20 ] || die "$(grep -c '^{' /tmp/stream.out) JSON lines, expected 20"
  timeout 60 "$bin/facetctl" stream --count 3 | tail -n 2
}

facetd_head_tracker_reports() {
  python3 - << 'PY' || die "$(tail -n1 /tmp/py.err)"
import fcntl, glob, os, select, sys, time
def bad(m):
    open("/tmp/py.err", "w").write(m + "\n"); print(m); sys.exit(1)
def ioc(d, nr, size): return (d << 30) | (size << 16) | (ord('H') << 8) | nr
node = None
for u in glob.glob("/sys/class/hidraw/*/device/uevent"):
    if "HID_ID=0003:00001209:00000001" not in open(u).read(): continue
    if open(os.path.join(os.path.dirname(u), "report_descriptor"), "rb").read()[:4] == bytes([5, 0x20, 9, 0xe1]):
        node = "/dev/" + u.split("/")[4]
if not node: bad("no head-tracker hidraw")
fd = os.open(node, os.O_RDWR | os.O_NONBLOCK)
def read_for(seconds):
    got, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        if select.select([fd], [], [], 0.2)[0]:
            try: got.append(os.read(fd, 64))
            except BlockingIOError: pass
    return got
off = read_for(3)
print("while off:", len(off), "reports")
if off: bad("%d input reports while reporting and power are off" % len(off))
fcntl.ioctl(fd, ioc(3, 0x06, 2), bytearray([3, 0x03 | (63 << 2)]), True)  # on, 100 ms
on = read_for(8)
print("while on (100 ms):", len(on), "reports; first", on[0].hex() if on else "-")
if not on: bad("no input report 3 while reporting and power are on (is the face tracked?)")
if any(len(r) != 14 or r[0] != 3 for r in on): bad("a report is not 14 bytes with ID 3: %s" % on[0].hex())
fcntl.ioctl(fd, ioc(3, 0x06, 2), bytearray([3, 0x00]), True)
time.sleep(0.5); read_for(0.5)
after = read_for(3)
print("after off:", len(after), "reports")
if after: bad("%d input reports after turning reporting off" % len(after))
PY
}

facetd_control() {
  "$bin/facetctl" stats | tee /tmp/stats.out | head -n 20
  grep -q '"frames_tracked"' /tmp/stats.out || die "stats: $(tail -n1 /tmp/stats.out)"
  "$bin/facetctl" recenter | tail -n 1
  "$bin/facetctl" status | grep '"state"'
}

facetd_replug() {
  # The PC goes away and comes back (the cable): facetd keeps running, the gadget serves again.
  echo "" > $G/UDC
  wait_for 20 bash -c "! lsusb -d 1209:0001" || die "still on the bus after unbinding"
  sleep 2
  echo dummy_udc.0 > $G/UDC
  wait_for 60 bash -c "lsusb -d 1209:0001" || die "not back on the bus after binding again"
  wait_for 60 "$bin/facetctl" status || die "the control channel did not come back: $("$bin/facetctl" status 2>&1 | tail -n2)"
  timeout 120 "$bin/facetctl" stream --count 5 --timeout-ms 20000 | tail -n 2 || die "report 1 did not come back"
  kill -0 "$(cat /tmp/d.pid)" || die "facetd exited: $(tail -n 3 /tmp/d.err)"
}

facetd_apply() {
  # A config change saved over USB: facetd saves its --config file and runs again in place.
  "$bin/facetctl" config set '{"log_level":"debug"}' | tail -n 1
  "$bin/facetctl" config apply | tee /tmp/apply.out
  grep -q '"saved": "/tmp/usb.json"' /tmp/apply.out || die "apply: $(tr '\n' ' ' < /tmp/apply.out)"
  wait_for 60 bash -c "[ \$(grep -c 'facetd 0.1.0' /tmp/d.err) -ge 2 ]" || die "facetd did not start again: $(tail -n 3 /tmp/d.err)"
  wait_for 90 "$bin/facetctl" status > /dev/null || die "the device did not come back after the restart"
  "$bin/facetctl" config get | grep '"log_level": "debug"' || die "the running config is not the applied one"
  grep -q '"log_level": "debug"' /tmp/usb.json || die "/tmp/usb.json: $(cat /tmp/usb.json)"
  kill -0 "$(cat /tmp/d.pid)" || die "facetd's process is gone"
  timeout 120 "$bin/facetctl" stream --count 3 --timeout-ms 30000 | tail -n 1 || die "no report 1 after the restart"
}

facetd_down() {
  kill -TERM "$(cat /tmp/d.pid)"
  wait_for 60 bash -c "! kill -0 $(cat /tmp/d.pid) 2>/dev/null" || die "facetd did not exit"
  grep "sink" /tmp/d.out || true
  tail -n 1 /tmp/d.out
  local published
  published=$(sed -n 's/.*sink hid *published=\([0-9]*\).*/\1/p' /tmp/d.out | tail -n 1)  # the last run's
  [ "${published:-0}" -gt 0 ] || die "the summary says hid published=${published:-?}: $(grep 'sink hid' /tmp/d.out)"
  [ ! -e $G ] || die "the gadget folder is still there"
}

check facetd-usb-up facetd_up
check facetd-stream facetd_stream
check facetd-head-tracker-reports facetd_head_tracker_reports
check facetd-control facetd_control
check facetd-replug facetd_replug
check facetd-apply facetd_apply
check facetd-usb-down facetd_down
done_
