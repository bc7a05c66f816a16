#!/bin/sh
# The arm64 guest (Debian's arm64 kernel, -M virt -cpu cortex-a72), run by busybox in the initramfs:
# the host's x86-64 build cannot run here and the aarch64 preset builds no facet tool (see
# pending.sh). What facet contributes is data made on the host: its HID report descriptor and the
# reports its hid sink wrote from the sample clip, replayed through the arm64 kernel's f_hid gadget,
# dummy_hcd and usbhid; and vivid's capture node, the one the V4L2 check would open.
. "$(dirname "$0")/../lib.sh"
plan arm64-kernel arm64-vivid-node arm64-hid-descriptor arm64-hid-reports

kernel() {
  [ "$(uname -m)" = aarch64 ] || die "uname -m is $(uname -m)"
  grep -q "Debian" /proc/version || die "not Debian's kernel: $(cat /proc/version)"
  cat /proc/version
}

vivid_node() {
  modprobe vivid n_devs=1 node_types=0x1 || die "modprobe vivid failed"
  wait_for 20 test -c /dev/video0 || die "no /dev/video0 after modprobe vivid"
  n=$(cat /sys/class/video4linux/video0/name)
  echo "video0: $n"
  [ "$n" = vivid-000-vid-cap ] || die "video0 is '$n', not vivid's capture node"
}

G=/sys/kernel/config/usb_gadget/facet
desc=$FACET_RUN/hid-desc.bin
reports=$FACET_RUN/hid-reports.bin

hid_descriptor() {
  for m in dummy_hcd libcomposite usb_f_hid usbhid hid-generic; do modprobe $m || die "modprobe $m failed"; done
  [ -s "$desc" ] || die "no $desc from the host"
  mkdir $G
  echo 0x1209 > $G/idVendor
  echo 0x0001 > $G/idProduct
  mkdir $G/strings/0x409
  echo QEMU-0000 > $G/strings/0x409/serialnumber
  mkdir -p $G/configs/c.1
  mkdir $G/functions/hid.usb0
  echo 80 > $G/functions/hid.usb0/report_length
  cat "$desc" > $G/functions/hid.usb0/report_desc
  ln -s $G/functions/hid.usb0 $G/configs/c.1/
  echo dummy_udc.0 > $G/UDC
  wait_for 30 test -c /dev/hidraw0 || die "no /dev/hidraw0: the host side did not enumerate the gadget"
  wait_for 10 test -c /dev/hidg0 || die "no /dev/hidg0"
  sys=/sys/class/hidraw/hidraw0/device/report_descriptor
  cmp "$desc" $sys || die "the kernel's report_descriptor differs from facet's ($(wc -c < $sys) vs $(wc -c < "$desc") bytes)"
  echo "report_descriptor: $(wc -c < $sys) bytes, identical"
}

hid_reports() {
  [ -c /dev/hidg0 ] || die "no gadget (hid-descriptor failed)"
  n=$(($(wc -c < "$reports") / 80))
  [ "$n" -gt 0 ] || die "no reports from the host's facetd"
  dd if=/dev/hidraw0 of=/tmp/got.bin bs=80 count=$n 2> /tmp/dd.err &
  reader=$!
  sleep 1
  dd if="$reports" of=/dev/hidg0 bs=80 count=$n 2> /dev/null || die "writing /dev/hidg0 failed"
  wait_for 30 sh -c "! kill -0 $reader" || { kill $reader; die "hidraw got $(wc -c < /tmp/got.bin) of $((n * 80)) bytes"; }
  dd if="$reports" of=/tmp/want.bin bs=80 count=$n 2> /dev/null
  cmp /tmp/want.bin /tmp/got.bin || die "the reports read from hidraw differ from those facetd wrote"
  echo "$n reports of 80 bytes arrived unchanged"
}

check arm64-kernel kernel
check arm64-vivid-node vivid_node
check arm64-hid-descriptor hid_descriptor
check arm64-hid-reports hid_reports
done_
