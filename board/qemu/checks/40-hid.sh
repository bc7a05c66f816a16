#!/usr/bin/env bash
# facetd's hid sink on a real f_hid gadget: dummy_hcd connects the gadget (device side) to a USB
# host in the same guest, whose usbhid/hidraw stand for the PC. The gadget is built here in
# configfs with the report descriptor of facet's own encoder (facet-hid-descriptor); facetd
# (replay camera on the sample clip) writes report 1 to /dev/hidg0, the host side reads hidraw.
# 60-usb.sh runs after this script in the same VM: the gadget is removed at the end.
# facet-vm-group: usb
. "$(dirname "$0")/lib.sh"
plan hid-enumerate hid-report-descriptor hid-reports

for m in dummy_hcd libcomposite usb_f_hid usbhid hid-generic; do
  modprobe $m || die "modprobe $m failed"
done
G=/sys/kernel/config/usb_gadget/facet
vid=$(sed -n 's/.*"usb_vid": *"\([0-9a-fA-F]*\)".*/\1/p' "$FACET_ROOT/board/qemu/board.json")
pid=$(sed -n 's/.*"usb_pid": *"\([0-9a-fA-F]*\)".*/\1/p' "$FACET_ROOT/board/qemu/board.json")
udc=$(sed -n 's/.*"udc": *"\([^"]*\)".*/\1/p' "$FACET_ROOT/board/qemu/board.json")
"$bin/facet-hid-descriptor" tracking > /tmp/desc.bin

gadget() {
  [ -e "/sys/class/udc/$udc" ] || die "no UDC $udc (board.json) under /sys/class/udc: $(ls /sys/class/udc)"
  mkdir $G
  echo "0x$vid" > $G/idVendor
  echo "0x$pid" > $G/idProduct
  echo 0x0200 > $G/bcdUSB
  mkdir $G/strings/0x409
  echo QEMU-0000 > $G/strings/0x409/serialnumber
  echo facet > $G/strings/0x409/manufacturer
  echo "facet face tracker" > $G/strings/0x409/product
  mkdir -p $G/configs/c.1/strings/0x409
  echo 250 > $G/configs/c.1/MaxPower
  mkdir $G/functions/hid.usb0
  echo 0 > $G/functions/hid.usb0/protocol
  echo 0 > $G/functions/hid.usb0/subclass
  echo 80 > $G/functions/hid.usb0/report_length  # report 1 with its ID (output/include/facet/output/hid.h)
  cat /tmp/desc.bin > $G/functions/hid.usb0/report_desc
  ln -s $G/functions/hid.usb0 $G/configs/c.1/
  echo "$udc" > $G/UDC
  wait_for 30 test -c /dev/hidg0 || die "no /dev/hidg0 after binding $udc"
  # The host side: the hidraw node whose HID device has our IDs.
  local want
  want=$(printf 'HID_ID=0003:%08X:%08X' "0x$vid" "0x$pid")
  wait_for 30 bash -c "grep -l '$want' /sys/class/hidraw/*/device/uevent" ||
    die "the host side enumerated no HID device $vid:$pid: $(lsusb 2>&1 | tr '\n' ';')"
  hidraw=/dev/$(basename "$(dirname "$(dirname "$(grep -l "$want" /sys/class/hidraw/*/device/uevent | head -n1)")")")
  echo "$hidraw" > /tmp/hidraw
  lsusb -d "$vid:$pid" -v 2>/dev/null | grep -E "idVendor|idProduct|bInterfaceClass|wMaxPacketSize|bInterval" || true
  lsusb -t
  [ -c "$hidraw" ] || die "no $hidraw"
}

descriptor() {
  local hidraw sys
  hidraw=$(cat /tmp/hidraw)
  sys=/sys/class/hidraw/$(basename "$hidraw")/device/report_descriptor
  od -An -tx1 "$sys" | tr -s ' \n' ' '
  echo
  cmp /tmp/desc.bin "$sys" || die "the kernel's report_descriptor ($(stat -c %s "$sys") bytes) differs from facet's ($(stat -c %s /tmp/desc.bin) bytes)"
  # The host parsed it into one input report of 80 bytes with ID 1 (hid-generic, no quirks).
  dmesg | grep -i "hid-generic.*$vid:$pid" | tail -n 2
  dmesg | grep -qi "hidraw.*USB HID.*Device \[facet facet face tracker\]" ||
    die "hid-generic did not claim the device: $(dmesg | grep -i hid | tail -n 1)"
}

reports() {
  local hidraw clip=$clip_y4m
  hidraw=$(cat /tmp/hidraw)
  [ -s "$clip" ] || die "no sample clip in the run folder"
  # The .y4m at its own 24 fps, looped: at pace=fast its reads cost nothing, so the capture thread
  # either reached the end of its 300 frames while the tracker had done 2 (seen on a quiet
  # machine) or, looped, counted frame numbers past the reports' 16 bits (seen: "go backwards").
  cat > /tmp/hid.json <<EOF
{ "schema_version": 1, "board": "qemu",
  "camera": { "uri": "replay:$clip?loop=1" },
  "sinks": { "hid": { "path": "/dev/hidg0" }, "file": { "jsonl": "/tmp/hid.jsonl", "video": "" } },
  "log_level": "info" }
EOF
  # The PC: read every report from hidraw. A report facet wrote can be lost on the host side
  # before the reader has the node open: usbhid polls the interrupt endpoint only while hidraw is
  # open, so f_hid keeps the first report queued, and when the reader opens, usbhid_open() drops
  # what arrives in its first 50 ms (HID_RESUME_RUNNING, drivers/hid/usbhid/hid-core.c, 6.1) — that
  # queued report. So the reader opens the node first and says so (/tmp/hid.ready, after os.open
  # has returned, i.e. after those 50 ms), and facetd starts only then. hidraw also drops a report
  # silently when a reader is 64 reports behind (HIDRAW_BUFFER_SIZE): the reader does nothing
  # but read. It stops once it has read the number of reports facetd says it wrote (in
  # /tmp/hid.done, written when facetd has ended), or 30 s after that without a report (a report
  # still in flight when facetd exits arrives later under load); 900 s bound a broken run.
  rm -f /tmp/hid.done /tmp/hid.ready
  python3 - "$hidraw" /tmp/reports.bin /tmp/hid.ready /tmp/hid.done << 'EOF' &
import os, select, sys, time
fd = os.open(sys.argv[1], os.O_RDONLY)
open(sys.argv[3], "w").close()
got, idle, t0 = 0, 0, time.monotonic()
with open(sys.argv[2], "wb") as out:
    while time.monotonic() - t0 < 900:
        if select.select([fd], [], [], 1.0)[0]:
            r = os.read(fd, 256)
            out.write(len(r).to_bytes(2, "little") + r)
            out.flush()
            got, idle = got + 1, 0
            continue
        try:
            want = int(open(sys.argv[4]).read())
        except (OSError, ValueError):
            continue  # facetd is still running
        idle += 1
        if got >= want or idle >= 30:
            break
EOF
  local reader=$!
  wait_for 120 test -e /tmp/hid.ready ||
    die "the hidraw reader did not open $hidraw in 120 s ($(kill -0 $reader 2>/dev/null && echo running || echo ended))"
  local rc=0
  "$bin/facetd" --board qemu --board-dir "$FACET_ROOT/board" --config /tmp/hid.json --max-frames 150 \
    > /tmp/d.out 2> /tmp/d.err || rc=$?
  [ $rc -eq 0 ] || { kill $reader; die "facetd exit status $rc: $(tail -n1 /tmp/d.err)"; }
  grep "sink hid\|sink file" /tmp/d.out
  local published drops
  published=$(sed -n 's/.*sink hid *published=\([0-9]*\).*/\1/p' /tmp/d.out)
  drops=$(sed -n 's/.*sink hid .*own_drops=\([0-9]*\).*/\1/p' /tmp/d.out)
  # The reader reads the number once the file is whole (rename).
  echo "${published:-0}" > /tmp/hid.done.new && mv /tmp/hid.done.new /tmp/hid.done
  wait $reader || die "the hidraw reader failed"
  # Both sinks get every result (no queue drops at this rate): each file row is one report
  # written, or dropped by the writer when f_hid is busy.
  grep -q "sink hid .*queue_drops=0 " /tmp/d.out || die "the hid sink's queue dropped results: $(grep 'sink hid' /tmp/d.out)"
  python3 - /tmp/reports.bin /tmp/hid.jsonl "${published:-0}" "${drops:-0}" << 'EOF' || die "$(tail -n1 /tmp/py.err)"
import json, struct, sys
def bad(msg):
    open("/tmp/py.err", "w").write(msg + "\n")
    print(msg, file=sys.stderr)
    sys.exit(1)
data = open(sys.argv[1], "rb").read()
reps = []
i = 0
while i < len(data):
    n = int.from_bytes(data[i:i + 2], "little")
    reps.append(data[i + 2:i + 2 + n])
    i += 2 + n
rows = {r["seq"] % 65536: r for r in map(json.loads, open(sys.argv[2]))}
print(f"{len(reps)} reports read from hidraw, {len(rows)} results in the file sink")
if not reps:
    bad("no report arrived at hidraw")
if any(len(r) != 80 or r[0] != 1 or r[1] != 1 for r in reps):
    bad(f"a report is not 80 bytes with ID 1 and layout 1: {[(len(r), r[:2].hex()) for r in reps[:3]]}")
# f_hid takes one report at a time: a write while the previous one is still in flight fails with
# EAGAIN, and facet's writer drops that report (counted, never blocking). Under TCG the host side
# sometimes polls late, so a few may go; most must arrive. The sink's own account must hold
# exactly: written = arrived, written + dropped = results. When it does not, the message names
# the results that did not arrive (dropped by the writer or lost after the write) and where they
# were in the run: the first ones point at the reader's start, the last at its stop, a run of
# them in the middle at a reader 64 reports behind.
seqs = [struct.unpack_from("<H", r, 2)[0] for r in reps]
order = [r["seq"] % 65536 for r in map(json.loads, open(sys.argv[2]))]
arrived = set(seqs)
missing = [(k, s) for k, s in enumerate(order) if s not in arrived]
def where(k):
    n = len(order)
    return "first" if k < 5 else "last" if k >= n - 5 else "middle"
desc = ", ".join(f"{s} (result {k + 1} of {len(order)}, {where(k)})" for k, s in missing[:12])
if len(missing) > 12:
    desc += f", ... {len(missing) - 12} more"
published, drops = int(sys.argv[3]), int(sys.argv[4])
if published != len(reps) or published + drops != len(rows):
    bad(f"the hid sink counted {published} written and {drops} dropped; {len(reps)} arrived of "
        f"{len(rows)}; not arrived: {desc or 'none'}")
if len(reps) < 0.9 * len(rows):
    bad(f"only {len(reps)} reports arrived for {len(rows)} results; not arrived: {desc}")
if missing:
    print(f"{len(missing)} reports dropped by the writer while the previous one was in flight: {desc}")
names = list(next(iter(rows.values()))["blendshapes"].keys())
states = {"searching": 0, "tracking": 1, "lost": 2}
for r, seq in zip(reps, seqs):
    row = rows.get(seq)
    if row is None:
        bad(f"report seq {seq} matches no row of the file sink")
    if r[8] != states[row["state"]]:
        bad(f"seq {seq}: state byte {r[8]}, the file sink says {row['state']}")
    for k, name in enumerate(names):
        want = round(min(max(row["blendshapes"][name], 0.0), 1.0) * 255)
        if abs(r[26 + k] - want) > 1:
            bad(f"seq {seq}: {name} byte {r[26 + k]}, the file sink's weight gives {want}")
    if row["state"] == "tracking":
        q = [v / 16384 for v in struct.unpack_from("<4h", r, 12)]
        if abs(sum(v * v for v in q) - 1) > 0.01:
            bad(f"seq {seq}: Q14 quaternion {q} is not unit")
if seqs != sorted(seqs):
    bad("report sequence numbers go backwards")
tracked = sum(1 for r in reps if r[8] == 1)
print(f"sequence {seqs[0]}..{seqs[-1]}, {tracked} tracking reports; bytes match the file sink")
EOF
}

check hid-enumerate gadget
check hid-report-descriptor descriptor
check hid-reports reports
# Remove the gadget (unbind, then configfs in reverse), so that a script after this one in the same
# VM (the group's next) finds the UDC free.
if [ -e $G ]; then
  echo "" > $G/UDC 2>/dev/null
  rm -f $G/configs/c.1/hid.usb0
  rmdir $G/configs/c.1/strings/0x409 $G/configs/c.1 $G/functions/hid.usb0 $G/strings/0x409 $G ||
    echo "the hid gadget could not be removed: $(find $G | head -n 5 | tr '\n' ' ')"
fi
done_
