#!/usr/bin/env python3
"""Independent decoders for the golden packets in tests/output/golden/ (run by ctest).

Each packet is unpacked with Python's struct from the layouts written in DESIGN §4 / §5.1 (not
from the C++ encoders) and its fields are checked against the fixed TrackResult of
tests/output/pose_fixtures.h (golden_result): seq 70001, capture 5000123456789 ns, tracking,
confidence 0.8, pose = yaw +20° (subject's left) then pitch +10° (chin up) relative to looking into
the camera, translation (12.5, -30.25, 612) mm, blendshape i = i/51 (tongueOut 0), stage times
800.5 + 2100.25 + 300 + 50 us, landmarks (200 + 3i, 150 + 2(i mod 17)), 640x480, focal 640.
Usage: parse_golden.py GOLDEN_DIR [packet ...]   (exit status 0 = all checks passed)
"""
import math
import struct
import sys

FAILS = []


def check(cond, what):
    if not cond:
        FAILS.append(what)


def near(a, b, tol, what):
    check(abs(a - b) <= tol, f"{what}: {a} != {b} (tol {tol})")


def rel_quat():
    """Ry(20 deg) * Rx(-10 deg), w x y z: the neutral-relative head rotation of golden_result."""
    c10, s10 = math.cos(math.radians(10)), math.sin(math.radians(10))
    c5, s5 = math.cos(math.radians(5)), math.sin(math.radians(5))
    return (c10 * c5, -c10 * s5, s10 * c5, s10 * s5)


def hid_report1(data):
    check(len(data) == 80, f"hid report 1 is {len(data)} bytes, not 80")
    f = struct.unpack("<BBHIBBH4h3h52BH", data)
    rid, ver, seq, cap_us, state, conf, tr_us = f[:7]
    quat, trans, shapes, reserved = f[7:11], f[11:14], f[14:66], f[66]
    check(rid == 1 and ver == 1, "report id / version")
    check(seq == 70001 % 65536, f"seq {seq}")
    check(cap_us == (5000123456789 // 1000) % 2**32, f"capture us {cap_us}")
    check(state == 1, "state")
    check(conf == round(0.8 * 255), f"confidence {conf}")
    check(tr_us == 3251, f"tracker us {tr_us}")
    for got, want, name in zip(quat, rel_quat(), "wxyz"):
        near(got / 16384.0, want, 1.0 / 16384, f"quat {name}")
    check(trans == (125, -303, 6120), f"translation {trans}")
    check(list(shapes[:51]) == [5 * i for i in range(51)] and shapes[51] == 0, "blendshapes")
    check(reserved == 0, "reserved")


def hid_head_tracker3(data):
    check(len(data) == 14, f"head tracker input is {len(data)} bytes, not 14")
    rid, rx, ry, rz, wx, wy, wz, reset = struct.unpack("<B3h3hB", data)
    check(rid == 3, "report id")
    # Rotation vector of the relative rotation, converted to Android axes (-x, z, y).
    w, x, y, z = rel_quat()
    s = math.sqrt(x * x + y * y + z * z)
    ang = 2 * math.atan2(s, w)
    v = (x / s * ang, y / s * ang, z / s * ang)
    android = (-v[0], v[2], v[1])
    for got, want, name in zip((rx, ry, rz), android, "xyz"):
        near(got * math.pi / 32767, want, 2 * math.pi / 32767, f"rotation vector {name}")
    for got, want, name in zip((wx, wy, wz), (0.5, -0.25, 0.125), "xyz"):
        near(got * 32 / 32767, want, 32 / 32767, f"angular velocity {name}")
    check(reset == 2, "reset counter")


DECODERS = {
    "hid_report1.bin": hid_report1,
    "hid_head_tracker3.bin": hid_head_tracker3,
}


def main(argv):
    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(__doc__)
        return 0 if len(argv) >= 2 else 2
    names = argv[2:] or sorted(DECODERS)
    for name in names:
        with open(f"{argv[1]}/{name}", "rb") as fh:
            before = len(FAILS)
            DECODERS[name](fh.read())
            print(f"{name}: {'ok' if len(FAILS) == before else 'FAIL'}", file=sys.stderr)
    for f in FAILS:
        print("FAIL:", f, file=sys.stderr)
    print(f"packets={len(names)} failures={len(FAILS)}")
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
