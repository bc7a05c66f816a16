#!/usr/bin/env bash
# facetd's display sink with the kms backend on vkms, the board profile's display (card0,
# Virtual-1): no screen, so modeset and page flips are seen in the driver's atomic state and
# facetd's counters. Also vkms's resources as facet reads them (facet-avatar kms-dump).
# Runs after 50-kms-bochs.sh in the same VM, which unloads bochs-drm: vkms is the only card.
# facet-vm-group: kms
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/kms.sh"
plan kms-dump-vkms kms-vkms-flips

others=$(ls /sys/class/drm | grep -x 'card[0-9]*' | tr '\n' ' ')
vkms=$(load_card vkms vkms)

vkms_flips() {
  [ -s "$clip" ] || die "no sample clip in the run folder"
  [ -n "$vkms" ] || die "no vkms card"
  [ -z "$others" ] || die "another DRM card was present before vkms ($others): the two-card case is not this check's"
  local dri=/sys/kernel/debug/dri/${vkms#/dev/dri/card}
  facetd_display "$vkms" vkms
  wait_for 150 presented "$dri" || { stop_facetd vkms; die "no 640x480 frame presented on vkms ($dri/state)"; }
  # While facetd runs: the CRTC is active with a 640x480 framebuffer on the primary plane.
  cat "$dri/state" > /tmp/vkms-state.txt 2>&1 || true
  wait_for 150 bash -c "[ \$(grep -c 'status:.*faces=1' /tmp/vkms.err) -ge 3 ]" || true
  stop_facetd vkms
  grep -E "crtc\[|active=|mode:|fb=|size=" /tmp/vkms-state.txt | head -n 12
  grep -q "active=1" /tmp/vkms-state.txt || die "vkms CRTC not active while facetd ran ($dri/state)"
  grep -q "size=640x480" /tmp/vkms-state.txt || die "no 640x480 framebuffer on a vkms plane ($dri/state)"
  local published errors
  published=$(sed -n 's/.*sink display *published=\([0-9]*\).*/\1/p' /tmp/vkms.out)
  errors=$(sed -n 's/.*sink display .*errors=\([0-9]*\).*/\1/p' /tmp/vkms.out)
  [ "${published:-0}" -ge 3 ] || die "the display sink published ${published:-0} frames (page flips) on vkms"
  [ "${errors:-1}" = 0 ] || die "the display sink counted ${errors:-?} errors on vkms"
}

check kms-dump-vkms kms_dump "$vkms" vkms
check kms-vkms-flips vkms_flips
done_
