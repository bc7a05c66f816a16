#!/usr/bin/env bash
# facetd's display sink with the kms backend (DRM/KMS + GBM + EGL; Mesa's software rasteriser, as
# bochs has no render driver) on bochs-drm, qemu's bochs-display: the host takes a screendump over
# QMP while facetd shows the avatar, and the picture is checked. Also the driver's resources as
# facet reads them (facet-avatar kms-dump, the snapshot fixtures' recorder).
# Shares its VM with 51-kms-vkms.sh (a boot saved) and leaves it a kernel without bochs-drm: with
# both cards present facet's display sink on card1 dropped every frame (docs/emulated-board.md).
# facet-vm-group: kms
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/kms.sh"
plan kms-dump-bochs kms-bochs-screen

bochs=$(load_card bochs bochs-drm)

bochs_screen() {
  [ -s "$clip" ] || die "no sample clip in the run folder"
  [ -n "$bochs" ] || die "no bochs-drm card"
  local dri=/sys/kernel/debug/dri/${bochs#/dev/dri/card}
  facetd_display "$bochs" bochs
  # A tracked face, then a frame presented (each frame takes seconds: llvmpipe under TCG).
  wait_for 150 grep -q "faces=1" /tmp/bochs.err || { stop_facetd bochs; die "facetd tracked no face: $(tail -n1 /tmp/bochs.err)"; }
  wait_for 150 presented "$dri" || { stop_facetd bochs; die "no 640x480 frame presented on bochs-drm ($dri/state)"; }
  sleep 1  # the modeset's frame may be the neutral head; let the next (tracked) one land
  local reply
  reply=$(host_request screendump bochs)
  stop_facetd bochs
  case "$reply" in ok\ *) ;; *) die "screendump: $reply" ;; esac
  python3 - "${reply#ok }" << 'EOF' || die "$(tail -n1 /tmp/py.err)"
import sys
def bad(msg):
    open("/tmp/py.err", "w").write(msg + "\n")
    sys.exit(msg)
data = open(sys.argv[1], "rb").read()
# Binary PPM: "P6\n<w> <h>\n<max>\n" then RGB.
parts = data.split(b"\n", 3)
magic, (w, h), pix = parts[0], map(int, parts[1].split()), parts[3]
if magic != b"P6":
    bad(f"not a P6 PPM: {magic!r}")
if (w, h) != (640, 480):
    bad(f"the screen is {w}x{h}, facetd asked for 640x480")
px = lambda x, y: pix[3 * (y * w + x):3 * (y * w + x) + 3]
bg = px(2, 2)
def share(x0, y0, x1, y1):
    n = k = 0
    for y in range(y0, y1, 2):
        for x in range(x0, x1, 2):
            n += 1
            k += max(abs(a - b) for a, b in zip(px(x, y), bg)) > 24
    return k / n
centre = share(w * 2 // 5, h * 2 // 5, w * 3 // 5, h * 3 // 5)
corner = share(0, 0, w // 8, h // 8)
print(f"{w}x{h} background {bg.hex()}: {centre:.0%} of the centre and {corner:.1%} of the top-left corner differ from it")
if corner > 0.02:
    bad(f"the corner is not plain background ({corner:.0%} differs): no avatar picture")
if centre < 0.5:
    bad(f"only {centre:.0%} of the centre differs from the background: no face where the avatar is framed")
EOF
}

check kms-dump-bochs kms_dump "$bochs" bochs
check kms-bochs-screen bochs_screen
# For the next script of the group: no bochs card (facetd has ended; nothing else holds it).
rmmod bochs 2> /dev/null || echo "rmmod bochs failed: $(lsmod | grep bochs)"
done_
