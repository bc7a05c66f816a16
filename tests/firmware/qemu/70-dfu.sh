#!/usr/bin/env bash
# Signed A/B updates over USB on the emulated board (docs/updates.md), a check script for
# board/qemu/run-tests.sh (linked into board/qemu/checks/). The guest is the device and the PC:
# facet-gadget / facetd serve the gadget on dummy_udc, dfu-util 0.11 and facetctl talk to it
# through dummy_hcd. The board is a copy of board/qemu whose slots are files in /tmp and whose
# device layer trusts a key made here (the private key lives in the guest's /tmp only).
#   dfu-list             dfu-util -l finds the runtime DFU interface ("facet DFU")
#   dfu-refuse-tampered  a manifest byte flipped: dfu-util fails with errTARGET; slot b and the
#                        boot state are byte-identical afterwards
#   dfu-flash            dfu-util -t 4096 -D: DETACH, re-enumeration in DFU mode, download,
#                        manifest; slot b holds the payload, is active and installed (trial);
#                        a second later the device is back in runtime mode by itself
#   dfu-refuse-again     the tampered image again: nothing of slot b or the state changes
#   dfu-trial-good       "reboot" (a new boot id): facetd boots slot b on trial and marks it good
#                        after the board's healthy_after_s of camera, tracker and outputs up
#   facetctl-flash       facetctl flash over the control channel installs into slot a
# facet-vm-timeout: 480
. "$(dirname "$0")/lib.sh"
plan dfu-list dfu-refuse-tampered dfu-flash dfu-refuse-again dfu-trial-good facetctl-flash
for m in dummy_hcd libcomposite usb_f_hid usb_f_ncm usb_f_fs usbhid hid-generic cdc_ncm; do
  modprobe $m || die "modprobe $m failed"
done
# dfu-util finds the device again after its switch to DFU mode through libusb's hotplug list,
# which Debian's libusb keeps from udev's events: without udevd the process never sees the
# re-enumerated device ("Lost device after RESET?"). A PC runs udevd; the guest starts one.
export SYSTEMD_IGNORE_CHROOT=1
/lib/systemd/systemd-udevd --daemon || die "systemd-udevd did not start"
W=/tmp/upd
mkdir -p $W /tmp/boards
cp -r "$FACET_ROOT/board/qemu" /tmp/boards/qemu

prepare() {
  "$bin/facet-image" keygen --out $W/keys | tail -n 1
  local pub
  pub=$(cat $W/keys/facet-dev.pub)
  python3 - "$pub" << 'PY'
import json, sys
p = "/tmp/boards/qemu/board.json"
b = json.load(open(p))
b["update"] = {"slot_a": "/tmp/upd/slot-a.img", "slot_b": "/tmp/upd/slot-b.img",
               "boot_state": "/tmp/upd/boot-state", "healthy_after_s": 3}
b["device"]["trusted_keys"] = [sys.argv[1]]
json.dump(b, open(p, "w"), indent=2)
PY
  head -c 300000 /dev/urandom > $W/p1.bin
  head -c 200000 /dev/urandom > $W/p2.bin
  "$bin/facet-image" pack $W/p1.bin --key $W/keys/facet-dev.key --board qemu --version 1.1.0 --out $W/v1.img | tail -n 1
  "$bin/facet-image" pack $W/p2.bin --key $W/keys/facet-dev.key --board qemu --version 1.2.0 --out $W/v2.img | tail -n 1
  python3 -c "
b = bytearray(open('$W/v1.img', 'rb').read()); b[200] ^= 0x10
open('$W/tampered.img', 'wb').write(b)"
  if "$bin/facet-image" verify $W/tampered.img --pub "$pub" > /tmp/tv.out 2>&1; then die "facet-image verify accepted the tampered image"; fi
  tail -n 1 /tmp/tv.out
}

gadget_up() {
  "$bin/facet-gadget" up --board qemu --board-dir /tmp/boards > /tmp/fg.out 2> /tmp/fg.err &
  echo $! > /tmp/fg.pid
  wait_for 30 grep -q gadget=bound /tmp/fg.out || die "facet-gadget did not bind: $(tail -n3 /tmp/fg.err)"
  wait_for 30 bash -c "lsusb -d 1209:0001" || die "no 1209:0001 on the bus"
}

# The device side's log (facet-gadget, or facetd later), for the console when a check fails.
device_log() { tail -n 12 /tmp/fg.err 2> /dev/null; }

digest() { sha256sum $W/slot-b.img $W/boot-state 2> /dev/null | cut -d' ' -f1 | tr '\n' ' '; }

status_json() { "$bin/facetctl" update-status | sed '$d'; }

list() {
  prepare
  gadget_up
  head -n 3 /tmp/fg.err
  dfu-util -l 2>&1 | tee /tmp/l.out
  grep -q 'Found Runtime: \[1209:0001\].*name="facet DFU"' /tmp/l.out || die "dfu-util -l: no runtime facet DFU interface"
}

refuse() {
  local before after
  before=$(digest)
  echo "uptime before dfu-util: $(cut -d' ' -f1 /proc/uptime)"
  if dfu-util -d 1209:0001 -t 4096 -D $W/tampered.img > /tmp/t.out 2>&1; then die "dfu-util accepted the tampered image"; fi
  echo "uptime after dfu-util: $(cut -d' ' -f1 /proc/uptime)"
  tail -n 8 /tmp/t.out
  device_log
  dmesg | grep -E "usb 1-1|dummy" | tail -n 12
  grep -q 'status(1)' /tmp/t.out || die "dfu-util does not report status 1 (errTARGET): $(tail -n 2 /tmp/t.out | tr '\n' ' ')"
  wait_for 30 "$bin/facetctl" update-status > /dev/null || die "the control channel did not come back"
  status_json > /tmp/s.json
  python3 - << 'PY' || die "$(cat /tmp/py.err)"
import json
s = json.load(open("/tmp/s.json"))
print("dfu:", s.get("dfu"), "last_error:", s.get("last_error"))
ok = s.get("dfu", {}).get("last_status") == "errTARGET" and "EKEYREJECTED" in s.get("last_error", "") \
     and "signature" in s.get("dfu", {}).get("message", "")
if not ok: open("/tmp/py.err", "w").write("update-status: %s" % s)
raise SystemExit(0 if ok else 1)
PY
  after=$(digest)
  echo "slot b + boot state before: $before"
  echo "slot b + boot state after:  $after"
  [ "$before" = "$after" ] || die "the refused image changed slot b or the boot state"
}

flash() {
  local size
  # Without -R: dfu-util 0.11 exits non-zero when the device leaves during its final reset
  # (LIBUSB_ERROR_NOT_FOUND is its return value); facet goes back to runtime mode by itself.
  timeout 300 dfu-util -d 1209:0001 -t 4096 -D $W/v1.img > /tmp/f.out 2>&1 ||
    { tail -n 12 /tmp/f.out; device_log; die "dfu-util -D failed: $(tail -n 3 /tmp/f.out | tr '\n' ' ')"; }
  grep -E "Deducing|Found|Download|state|Done|Resetting|Transfer" /tmp/f.out | tail -n 12
  wait_for 60 bash -c "dfu-util -l 2>/dev/null | grep -q 'Found Runtime: \[1209:0001\]'" || die "not back in runtime mode: $(dfu-util -l 2>&1 | tail -n 2)"
  wait_for 30 "$bin/facetctl" update-status > /dev/null || die "the control channel did not come back"
  status_json | tee /tmp/s.json | head -n 40
  python3 - << 'PY' || die "$(cat /tmp/py.err)"
import json
s = json.load(open("/tmp/s.json"))
b = s["slots"][1]
ok = s["active"] == "b" and b["state"] == "installed" and b["version"] == "1.1.0" and s["tries_left"] == 3 \
     and s["dfu"]["installs_ok"] == 1 and s["dfu"]["mode"] == "runtime"
if not ok: open("/tmp/py.err", "w").write("update-status after the download: %s" % s)
raise SystemExit(0 if ok else 1)
PY
  size=$(stat -c %s $W/p1.bin)
  cmp -n "$size" $W/slot-b.img $W/p1.bin || die "slot b does not hold the payload"
  echo "slot b holds the $size payload bytes"
}

trial_good() {
  kill -TERM "$(cat /tmp/fg.pid)"
  wait_for 20 bash -c "! kill -0 $(cat /tmp/fg.pid) 2>/dev/null" || die "facet-gadget did not exit"
  local clip=$clip_y4m
  [ -s "$clip" ] || die "no sample clip in the run folder"
  cat > /tmp/usb.json << EOF2
{ "schema_version": 1, "board": "qemu", "camera": { "uri": "replay:$clip?loop=1" },
  "sinks": {}, "usb": { "enabled": true, "ncm": false }, "log_level": "info" }
EOF2
  # A reboot: a new boot id runs the boot selection again.
  spawn d /tmp/d.out /tmp/d.err env FACET_BOOT_ID=00112233445566778899aabbccddeeff \
    "$bin/facetd" --board qemu --board-dir /tmp/boards --config /tmp/usb.json
  wait_for 60 grep -q "update: " /tmp/d.err || die "facetd logged no boot decision: $(tail -n 3 /tmp/d.err)"
  grep "update: " /tmp/d.err
  grep -q "booting slot b (trial)" /tmp/d.err || die "facetd did not boot slot b on trial"
  wait_for 120 grep -q "marked good" /tmp/d.err || die "slot b was not marked good: $(tail -n 3 /tmp/d.err)"
  grep "marked good" /tmp/d.err
  wait_for 30 "$bin/facetctl" update-status > /dev/null || die "no control channel"
  status_json > /tmp/s.json
  python3 -c "
import json; s = json.load(open('/tmp/s.json')); print(s['booted'], s['trial'], s['slots'][1])
raise SystemExit(0 if s['booted'] == 'b' and not s['trial'] and s['slots'][1]['state'] == 'good' else 1)" ||
    die "update-status: $(tr '\n' ' ' < /tmp/s.json)"
}

control_flash() {
  timeout 300 "$bin/facetctl" flash $W/v2.img > /tmp/cf.out 2> /tmp/cf.err || die "facetctl flash: $(tail -n 2 /tmp/cf.err)"
  cat /tmp/cf.out
  status_json > /tmp/s.json
  python3 -c "
import json; s = json.load(open('/tmp/s.json')); a = s['slots'][0]; print(s['active'], a)
raise SystemExit(0 if s['active'] == 'a' and a['state'] == 'installed' and a['version'] == '1.2.0' else 1)" ||
    die "update-status after facetctl flash: $(tr '\n' ' ' < /tmp/s.json)"
  cmp -n "$(stat -c %s $W/p2.bin)" $W/slot-a.img $W/p2.bin || die "slot a does not hold the payload"
  stop_spawned d 60
}

check dfu-list list
check dfu-refuse-tampered refuse
check dfu-flash flash
check dfu-refuse-again refuse
check dfu-trial-good trial_good
check facetctl-flash control_flash
done_
