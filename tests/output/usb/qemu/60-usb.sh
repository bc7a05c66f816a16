#!/usr/bin/env bash
# facet's USB peripheral on dummy_hcd, a check script for the emulated board's harness
# (board/qemu/checks/, its lib.sh protocol; copy it there to run it with board/qemu/run-tests.sh).
# facet-gadget, then facetd --usb, build the composite gadget of board qemu (f_hid report 1,
# FunctionFS head tracker + control, NCM); the same guest's host side (usbhid, hidraw, cdc_ncm,
# libusb through facetctl) stands for the PC. Needs the sample clip in the run folder (facetd part).
# Run on Debian's 6.1.0-59 kernel with dummy_hcd: all 15 checks passed (facetd-ncm-vmc-osf twice; the
# others in earlier runs; facetd-apply/-usb-down did not finish under load 17–25 in the last run);
# all 16 with facetd-head-tracker-unpolled (session 20, --only usb, VM 89–129 s at load 3–7).
# facet-vm-timeout: 1200
# (202 s measured on a quiet machine; at a load average of 7 on 2 cores the VM passed 300 s mid-run,
# at 10–12 it passed 480 s, after 40-hid in the same VM at 17–25 it passed 900 s: the limit only
# catches a hung guest)
# Runs after board/qemu/checks/40-hid.sh in the same VM (one boot for both):
# facet-vm-group: usb
. "$(dirname "$0")/lib.sh"
plan usb-bind usb-enumerate usb-hid-descriptors usb-head-tracker usb-control usb-dhcp usb-teardown facetd-usb-up facetd-ncm-vmc-osf facetd-stream facetd-head-tracker-reports facetd-head-tracker-unpolled facetd-control facetd-replug facetd-apply facetd-usb-down
for m in dummy_hcd libcomposite usb_f_hid usb_f_ncm usb_f_fs usbhid hid-generic cdc_ncm; do
  modprobe $m || die "modprobe $m failed"
done
G=/sys/kernel/config/usb_gadget/facet

# The head tracker's hidraw node: facet's HID_ID and a report descriptor that begins 05 20 09 e1
# (sensor page, its head-tracker collection); prints nothing when there is none.
head_tracker_hidraw() {
  local u
  for u in /sys/class/hidraw/*/device/uevent; do
    grep -q 'HID_ID=0003:00001209:00000001' "$u" || continue
    [ "$(head -c 4 "$(dirname "$u")/report_descriptor" | od -An -tx1 | tr -d ' \n')" = 052009e1 ] || continue
    echo "/dev/$(echo "$u" | cut -d/ -f5)"
  done
}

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
  local node
  node=$(head_tracker_hidraw)
  [ -n "$node" ] || die "no hidraw with the head tracker's descriptor (05 20 09 e1)"
  python3 - "$node" << 'PY' || die "$(tail -n1 /tmp/py.err)"
import fcntl, os, sys
def bad(m):
    open("/tmp/py.err", "w").write(m + "\n"); print(m); sys.exit(1)
def ioc(dir_, nr, size):  # _IOC(dir, 'H', nr, size)
    return (dir_ << 30) | (size << 16) | (ord('H') << 8) | nr
node = sys.argv[1]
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
  # The PC's link opened in the check's namespace. Linux 6.1's usbnet can drop the device's
  # connection notification when it arrives while the link is being opened (output/usb dhcp.h
  # LinkAnnouncer): the device re-announces its link while it hears nothing from the PC (at most
  # 16 s apart). Seen in full suites under load before it did: carrier 0 for 40 s, no DHCP reply.
  ip netns add pc
  ip link set "$host_if" netns pc
  ip -n pc link set "$host_if" up
  wait_for 30 ip netns exec pc grep -q 1 /sys/class/net/$host_if/carrier || echo "no carrier on $host_if after 30 s"
  echo "device: link re-announced $(grep -c 're-announced' /tmp/fg.err) times"
  # On a failure, what each side looked like: the PC's link and carrier, the device's socket on :67.
  dhcp_state() {
    echo "pc: $(ip -n pc -br link show "$host_if" | tr -s ' ') carrier=$(ip netns exec pc cat /sys/class/net/$host_if/carrier 2>&1)"
    echo "device: $(ss -uapn 2>/dev/null | grep ':67 ' | tr -s ' ' | head -n 2 | tr '\n' ';')"
  }
  ip netns exec pc python3 - "$host_if" << 'PY' || { dhcp_state; die "$(tail -n1 /tmp/py.err) ($(dhcp_state | tr '\n' ' '))"; }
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
    # Sent again after each 5 s without a reply, as a DHCP client retransmits (RFC 2131 4.1): the
    # link's carrier may come up after the first message under a loaded TCG guest.
    r = None
    for attempt in range(8):
        s.sendto(msg(t, b"\x32\x04" + bytes([169, 254, 77, 2]) if t == 3 else b""), ("255.255.255.255", 67))
        try:
            while r is None:
                got, _ = s.recvfrom(1500)
                if len(got) > 242 and got[242] == want: r = got
                else: print("skipped a reply of %d bytes (an answer to an earlier attempt)" % len(got))
            break
        except socket.timeout:
            print("no reply to message type %d within 5 s (attempt %d)" % (t, attempt + 1))
    if r is None:
        bad("no DHCP reply to message type %d (8 attempts, 5 s each)" % t)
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
  local clip=$clip_y4m
  [ -s "$clip" ] || die "no sample clip in the run folder"
  cat > /tmp/usb.json <<EOF2
{ "schema_version": 1, "board": "qemu", "camera": { "uri": "replay:$clip?loop=1" },
  "sinks": { "vmc": {}, "osf": {}, "file": { "jsonl": "/tmp/usb-results.jsonl", "video": "" } },
  "usb": { "enabled": true }, "log_level": "info" }
EOF2
  ip netns del pc 2>/dev/null || true
  spawn d /tmp/d.out /tmp/d.err "$bin/facetd" --board qemu --board-dir "$FACET_ROOT/board" --config /tmp/usb.json
  wait_for 60 bash -c "lsusb -d 1209:0001" || die "facetd's gadget did not enumerate: $(tail -n3 /tmp/d.err)"
  wait_for 60 bash -c "ls /sys/class/hidraw/ | grep -q hidraw" || die "no hidraw"
  sleep 2
  tail -n 5 /tmp/d.err
}

facetd_ncm_vmc_osf() {
  # facetd's vmc and osf sinks have no host: with NCM on they send to the PC's 169.254.77.2. The
  # host side's cdc_ncm interface, in its own network namespace (the PC), takes that address and
  # receives; each datagram is decoded from the bytes (OSC 1.0; OpenSee.cs's 1785-byte record) and
  # matched against a row of the file sink's results.jsonl from the same run.
  local host_if=""
  find_pc_if() {
    for n in /sys/class/net/*; do
      [ "$(basename "$(readlink "$n/device/driver" 2>/dev/null)")" = cdc_ncm ] && host_if=$(basename "$n")
    done
    [ -n "$host_if" ]
  }
  wait_for 30 find_pc_if || die "no cdc_ncm interface on the host side"
  ip netns add pc
  ip link set "$host_if" netns pc
  ip -n pc addr add 169.254.77.2/16 dev "$host_if"
  ip -n pc link set "$host_if" up
  ip -n pc addr show "$host_if"
  ip netns exec pc python3 - /tmp/usb-results.jsonl << 'PY' || die "$(tail -n1 /tmp/py.err)"
import json, math, select, socket, struct, sys, time
def bad(m):
    open("/tmp/py.err", "w").write(m + "\n"); print(m); sys.exit(1)
socks = {}
for name, port in (("vmc", 39539), ("osf", 11573)):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("169.254.77.2", port))
    socks[s] = name
def osc_string(b, p):
    e = b.index(b"\0", p)
    return b[p:e].decode(), (e + 4) & ~3
def osc_elements(b):  # a bundle's messages, nested bundles flattened (OSC 1.0)
    if b.startswith(b"#bundle\0"):
        p, out = 16, []
        while p < len(b):
            (n,) = struct.unpack_from(">i", b, p)
            out += osc_elements(b[p + 4:p + 4 + n]); p += 4 + n
        return out
    addr, p = osc_string(b, 0)
    tags, p = osc_string(b, p)
    if not tags.startswith(","): raise ValueError("no type tags after " + addr)
    args = []
    for t in tags[1:]:
        if t == "i": args.append(struct.unpack_from(">i", b, p)[0]); p += 4
        elif t == "f": args.append(struct.unpack_from(">f", b, p)[0]); p += 4
        elif t == "s": v, p = osc_string(b, p); args.append(v)
        else: raise ValueError("type %r in %s" % (t, addr))
    return [(addr, tags[1:], args)]
vmc_frames, cur, osf = [], None, []
end = time.monotonic() + 90
while time.monotonic() < end and (len(osf) < 3 or len(vmc_frames) < 3):
    for s in select.select(list(socks), [], [], 1.0)[0]:
        d, src = s.recvfrom(65536)
        if src[0] != "169.254.77.1": bad("a datagram from %s, not the device" % src[0])
        if socks[s] == "osf":
            osf.append(d); continue
        try: msgs = osc_elements(d)
        except (ValueError, struct.error, UnicodeDecodeError) as e: bad("VMC datagram of %d bytes: %s" % (len(d), e))
        for m in msgs:
            if m[0] == "/VMC/Ext/OK": cur = []
            if cur is not None: cur.append(m)
            if m[0] == "/VMC/Ext/Blend/Apply" and cur is not None:
                vmc_frames.append(cur); cur = None
print("received over NCM: %d VMC frames, %d OSF datagrams" % (len(vmc_frames), len(osf)))
if not vmc_frames: bad("no complete VMC frame (OK ... Blend/Apply) on 169.254.77.2:39539")
if not osf: bad("no OpenSeeFace datagram on 169.254.77.2:11573")
def row_matching(pred):  # the file sink's row of the same result may be written a moment later
    for _ in range(50):
        for r in [json.loads(l) for l in open(sys.argv[1]) if l.strip()]:
            if r["state"] == "tracking" and pred(r): return r
        time.sleep(0.2)
    return None
# VMC: the tracking frame's messages as the spec has them, weights those of a results.jsonl row.
fr = vmc_frames[-1]
ok = [m for m in fr if m[0] == "/VMC/Ext/OK"][0]
if ok[1] != "iiii" or ok[2][0] != 1 or ok[2][3] != 1: bad("/VMC/Ext/OK %s %s (want loaded 1, tracking 1)" % (ok[1], ok[2]))
bones = {m[2][0]: m[2][1:] for m in fr if m[0] == "/VMC/Ext/Bone/Pos"}
if "Head" not in bones or [m[1] for m in fr if m[0] == "/VMC/Ext/Bone/Pos"][0] != "sfffffff":
    bad("no /VMC/Ext/Bone/Pos Head ,sfffffff: %s" % sorted(bones))
qn = math.sqrt(sum(v * v for v in bones["Head"][3:7]))
if abs(qn - 1) > 1e-3: bad("Head rotation norm %.4f" % qn)
blend = {m[2][0]: m[2][1] for m in fr if m[0] == "/VMC/Ext/Blend/Val"}
if len(blend) != 52 or "JawOpen" not in blend or "EyeBlinkLeft" not in blend:
    bad("%d /VMC/Ext/Blend/Val names (want the 52 Perfect Sync ones): %s" % (len(blend), sorted(blend)[:5]))
if not all(0 <= v <= 1 for v in blend.values()): bad("a Blend/Val outside [0, 1]")
ps = lambda n: n[0].upper() + n[1:]
r = row_matching(lambda r: all(abs(min(max(r["blendshapes"][k], 0), 1) - blend[ps(k)]) < 1e-5 for k in r["blendshapes"]))
if r is None: bad("the VMC weights (JawOpen %.4f) match no tracking row of results.jsonl" % blend["JawOpen"])
print("VMC: Head (%.3f %.3f %.3f %.3f), 52 weights = results.jsonl seq %d (JawOpen %.4f)" % (*bones["Head"][3:7], r["seq"], blend["JawOpen"]))
# OpenSeeFace: the record's fields (OpenSee.cs readFromPacket) and its 2D points those of a row.
d = osf[-1]
if len(d) != 1785: bad("OSF datagram of %d bytes, not one 1785-byte record" % len(d))
t, fid, w, h, reo, leo = struct.unpack_from("<diffff", d, 0)
if abs(t - time.time()) > 600: bad("OSF time %.1f is not now (%.1f)" % (t, time.time()))
if d[28] != 1: bad("OSF 3D-fit flag %d" % d[28])
q = struct.unpack_from("<4f", d, 33)
if abs(math.sqrt(sum(v * v for v in q)) - 1) > 1e-3: bad("OSF quaternion norm %.4f" % math.sqrt(sum(v * v for v in q)))
conf = struct.unpack_from("<68f", d, 73)
pts = struct.unpack_from("<136f", d, 345)
p3 = struct.unpack_from("<210f", d, 889)
feats = struct.unpack_from("<14f", d, 1729)
if not all(0 <= c <= 1 for c in conf): bad("an OSF confidence outside [0, 1]")
if not (0 <= reo <= 1 and 0 <= leo <= 1): bad("OSF eye open %.3f %.3f" % (reo, leo))
if not all(0 <= pts[2 * i] <= w and 0 <= pts[2 * i + 1] <= h for i in range(68)): bad("an OSF point outside %gx%g" % (w, h))
if not all(math.isfinite(v) and abs(v) < 5 for v in p3): bad("an OSF 3D point not finite or beyond 5 model units")
if not all(-1 <= v <= 1 for v in feats): bad("an OSF feature outside [-1, 1]")
r = row_matching(lambda r: r["frame_width"] == w and r["frame_height"] == h and
                 all(abs(r["landmarks"][i][0] - pts[2 * i]) < 1e-3 and abs(r["landmarks"][i][1] - pts[2 * i + 1]) < 1e-3 for i in range(48)))
if r is None: bad("the OSF points (point 0 at %.2f, %.2f) match no tracking row of results.jsonl" % (pts[0], pts[1]))
print("OSF: id %d, %gx%g, eyes open %.2f %.2f, quaternion (%.3f %.3f %.3f %.3f); points 0-47 = results.jsonl seq %d" % (fid, w, h, reo, leo, *q, r["seq"]))
PY
}

facetd_stream() {
  timeout 120 "$bin/facetctl" stream --json --count 20 --timeout-ms 20000 > /tmp/stream.out 2> /tmp/stream.err ||
    die "facetctl stream: $(tail -n1 /tmp/stream.err) $(tail -n1 /tmp/stream.out)"
  head -n 2 /tmp/stream.out | cut -c1-300
  tail -n 1 /tmp/stream.out
  [ "$(grep -c '^{' /tmp/stream.out)" -eq 20 ] || die "$(grep -c '^{' /tmp/stream.out) JSON lines, expected 20"
  timeout 120 "$bin/facetctl" stream --count 3 | tail -n 2  # a bound for a hang: 60 s passed once at load 20
}

facetd_head_tracker_reports() {
  local node
  node=$(head_tracker_hidraw)
  [ -n "$node" ] || die "no head-tracker hidraw"
  python3 - "$node" << 'PY' || die "$(tail -n1 /tmp/py.err)"
import fcntl, os, select, sys, time
def bad(m):
    open("/tmp/py.err", "w").write(m + "\n"); print(m); sys.exit(1)
def ioc(d, nr, size): return (d << 30) | (size << 16) | (ord('H') << 8) | nr
node = sys.argv[1]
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

facetd_head_tracker_unpolled() {
  # Linux's usbhid polls the head tracker's interrupt IN endpoint only while its hidraw is open
  # (usbhid_open submits the interrupt URB, usbhid_close kills it; no HID_QUIRK_ALWAYS_POLL for
  # 1209:0001): seen with usbmon in this VM, no URB submitted for 14 s with the hidraw closed. With
  # reporting on and the hidraw closed, facetd's head-tracker thread writes a report nobody takes:
  # the write must end at kHeadTrackerReportTimeoutNs (3 s, ffs_function.h) and the report count
  # as dropped (facetctl stats: the usb_head_tracker sink's `dropped`; at most one per 3 s), while
  # the control channel keeps answering. A recenter while closed marks the reports made after it
  # (the reset counter, byte 13); once the sink has published twice since, the hidraw is opened
  # again: the first report must come within 1 s and every report read must be current. The one
  # written before the open (up to 3 s old) is the host's first, taken within 1 ms of the URB, and
  # usbhid_open discards what arrives in its first 50 ms (HID_RESUME_RUNNING; usbmon saw it), so no
  # reader on Linux gets it.
  local node
  node=$(head_tracker_hidraw)
  [ -n "$node" ] || die "no head-tracker hidraw"
  python3 - "$node" "$bin/facetctl" << 'PY' || die "$(tail -n1 /tmp/py.err)"
import fcntl, json, os, select, subprocess, sys, time
def bad(m):
    open("/tmp/py.err", "w").write(m + "\n"); print(m); sys.exit(1)
def ioc(d, nr, size): return (d << 30) | (size << 16) | (ord('H') << 8) | nr
def ctl(*args):
    t = time.monotonic()
    p = subprocess.run([sys.argv[2], *args], capture_output=True, text=True, timeout=120)
    dt = time.monotonic() - t
    if p.returncode != 0: bad("facetctl %s: exit %d after %.1f s: %s" % (args[0], p.returncode, dt, (p.stderr or p.stdout).strip()[-200:]))
    return p.stdout, dt
def ht_sink():
    out, dt = ctl("stats")
    j = json.loads(out[:out.rindex("facetctl=ok")])
    s = [s for s in j["sinks"] if s["name"] == "usb_head_tracker"]
    if not s: bad("stats lists no usb_head_tracker sink: %s" % [x["name"] for x in j["sinks"]])
    return s[0], dt
node = sys.argv[1]
def read_for(fd, seconds, until=None):
    got, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        if select.select([fd], [], [], 0.05)[0]:
            try: got.append((time.monotonic(), os.read(fd, 64)))
            except BlockingIOError: pass
            if until and until(got): break
    return got
fd = os.open(node, os.O_RDWR | os.O_NONBLOCK)
fcntl.ioctl(fd, ioc(3, 0x06, 2), bytearray([3, 0x03 | (63 << 2)]), True)  # reporting and power on, 100 ms
on = read_for(fd, 8, lambda g: len(g) >= 5)
if not on: bad("no input report 3 with the hidraw open and reporting on (is the face tracked?)")
count0 = on[-1][1][13]
before, _ = ht_sink()
print("open: %d reports, reset counter %d; usb_head_tracker published %d dropped %d" % (len(on), count0, before["published"], before["dropped"]))
os.close(fd)  # nobody has it open now: nobody polls (reporting stays on in the device)
t_close = time.monotonic()
answers = []
while time.monotonic() - t_close < 9:
    _, dt = ctl("status"); answers.append(dt)
    time.sleep(1)
after, _ = ht_sink()
closed_s = time.monotonic() - t_close
dropped = after["dropped"] - before["dropped"]
print("closed %.1f s: usb_head_tracker dropped %d -> %d (+%d), published %d; %d status answers (slowest %.2f s)" %
      (closed_s, before["dropped"], after["dropped"], dropped, after["published"], len(answers), max(answers)))
if dropped < 1: bad("no head-tracker report dropped in %.1f s with nobody polling (dropped %d -> %d): the write is not bounded" % (closed_s, before["dropped"], after["dropped"]))
if dropped > closed_s / 3 + 1: bad("%d reports dropped in %.1f s: more than one per 3 s bound" % (dropped, closed_s))
ctl("recenter")  # reports made from the next tracked frame on carry reset counter count0 + 1
t_rc = time.monotonic()
p_rc = ht_sink()[0]["published"]
while ht_sink()[0]["published"] < p_rc + 2:  # the sink applies it at its next tracked result
    if time.monotonic() - t_rc > 60: bad("the head tracker's sink published nothing in 60 s after the recenter")
    time.sleep(0.2)
fd = os.open(node, os.O_RDWR | os.O_NONBLOCK)
t_open = time.monotonic()
got = read_for(fd, 8, lambda g: len(g) >= 10)
os.close(fd)
if not got: bad("no report within 8 s of opening the hidraw again")
first = got[0][0] - t_open
print("opened again %.1f s after the recenter: %d reports; the first %.3f s after open; reset counters %s" %
      (t_open - t_rc, len(got), first, [r[13] for _, r in got]))
if first > 1: bad("the first report came %.2f s after opening the hidraw (bound 1 s)" % first)
new = (count0 + 1) & 0xFF
if any(r[13] != new for _, r in got): bad("reports not current: reset counters %s, the recenter's is %d" % ([r[13] for _, r in got], new))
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
  kill -0 "$(cat /tmp/d.pid)" || die "facetd exited (status $(cat /tmp/d.rc 2>/dev/null)): $(tail -n 3 /tmp/d.err)"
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
  kill -0 "$(cat /tmp/d.pid)" || die "facetd's process is gone (status $(cat /tmp/d.rc 2>/dev/null))"
  timeout 120 "$bin/facetctl" stream --count 3 --timeout-ms 30000 | tail -n 1 || die "no report 1 after the restart"
}

facetd_down() {
  stop_spawned d 60
  grep "sink" /tmp/d.out || true
  tail -n 1 /tmp/d.out
  local published
  published=$(sed -n 's/.*sink hid *published=\([0-9]*\).*/\1/p' /tmp/d.out | tail -n 1)  # the last run's
  [ "${published:-0}" -gt 0 ] || die "the summary says hid published=${published:-?}: $(grep 'sink hid' /tmp/d.out)"
  [ ! -e $G ] || die "the gadget folder is still there"
}

check facetd-usb-up facetd_up
check facetd-ncm-vmc-osf facetd_ncm_vmc_osf
check facetd-stream facetd_stream
check facetd-head-tracker-reports facetd_head_tracker_reports
check facetd-head-tracker-unpolled facetd_head_tracker_unpolled
check facetd-control facetd_control
check facetd-replug facetd_replug
check facetd-apply facetd_apply
check facetd-usb-down facetd_down
done_
