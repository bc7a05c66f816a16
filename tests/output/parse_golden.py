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


def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def rot_x(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return [[1, 0, 0], [0, c, -s], [0, s, c]]


def rot_y(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return [[c, 0, s], [0, 1, 0], [-s, 0, c]]


def rot_z(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def camera_rotation():
    """head -> OpenCV camera: 180 deg about x (looking into the camera) then the relative pose."""
    return mat_mul(rot_x(180), mat_mul(rot_y(20), rot_x(-10)))


def blend(i):
    return 0.0 if i == 51 else i / 51.0


ARKIT = ("browDownLeft browDownRight browInnerUp browOuterUpLeft browOuterUpRight cheekPuff "
         "cheekSquintLeft cheekSquintRight eyeBlinkLeft eyeBlinkRight eyeLookDownLeft "
         "eyeLookDownRight eyeLookInLeft eyeLookInRight eyeLookOutLeft eyeLookOutRight eyeLookUpLeft "
         "eyeLookUpRight eyeSquintLeft eyeSquintRight eyeWideLeft eyeWideRight jawForward jawLeft "
         "jawOpen jawRight mouthClose mouthDimpleLeft mouthDimpleRight mouthFrownLeft mouthFrownRight "
         "mouthFunnel mouthLeft mouthLowerDownLeft mouthLowerDownRight mouthPressLeft mouthPressRight "
         "mouthPucker mouthRight mouthRollLower mouthRollUpper mouthShrugLower mouthShrugUpper "
         "mouthSmileLeft mouthSmileRight mouthStretchLeft mouthStretchRight mouthUpperUpLeft "
         "mouthUpperUpRight noseSneerLeft noseSneerRight tongueOut").split()


def landmark(i):
    return (200.0 + 3.0 * i, 150.0 + 2.0 * (i % 17))


def opentrack(data):
    check(len(data) == 48, f"opentrack is {len(data)} bytes, not 48")
    x, y, z, yaw, pitch, roll = struct.unpack("<6d", data)
    check(all(math.isfinite(v) for v in (x, y, z, yaw, pitch, roll)), "finite")
    # First tracked frame = translation reference: offsets 0. Yaw + = right turn in opentrack.
    near(x, 0, 1e-9, "x")
    near(y, 0, 1e-9, "y")
    near(z, 0, 1e-9, "z")
    near(yaw, -20, 1e-3, "yaw")
    near(pitch, 10, 1e-3, "pitch")
    near(roll, 0, 1e-3, "roll")


# OpenSeeFace point i -> iBUG point (pupils: -1 right, -2 left), from the reference's model.
OSF_TO_IBUG = list(range(48)) + [49, 50, 51, 52, 53, 55, 56, 57, 58, 59, 48, 61, 62, 63, 54, 65, 66, 67, -1, -2]


def osf(data):
    check(len(data) == 1785, f"osf record is {len(data)} bytes, not 1785")
    t, fid, w, h, reye, leye, ok, err = struct.unpack_from("<di2f2fBf", data, 0)
    near(t, 1700000000.25, 1e-6, "time")
    check(fid == 0, "face id")
    check((w, h) == (640.0, 480.0), "size")
    near(reye, 1 - 9 / 51, 1e-6, "right eye open")
    near(leye, 1 - 8 / 51, 1e-6, "left eye open")
    check(ok == 1 and err == 0.0, "success / error")
    qx, qy, qz, qw = struct.unpack_from("<4f", data, 33)
    ex, ey, ez = struct.unpack_from("<3f", data, 49)
    tx, ty, tz = struct.unpack_from("<3f", data, 61)
    # M = P . R . S as the reference's solvePnP sees it (transposed image, model x = subject's right).
    P = [[0, 1, 0], [1, 0, 0], [0, 0, 1]]
    S = [[-1, 0, 0], [0, 1, 0], [0, 0, 1]]
    R = camera_rotation()
    M = mat_mul(mat_mul(P, R), S)
    # The sent quaternion is that of M^T (OpenSeeFace's matrix_to_quaternion): rotating by it must
    # give M^T (sign of q free).
    qq = (qw, qx, qy, qz)
    n = math.sqrt(sum(v * v for v in qq))
    check(abs(n - 1) < 1e-5, f"quaternion norm {n}")
    w_, x_, y_, z_ = qq
    Q = [[1 - 2 * (y_ * y_ + z_ * z_), 2 * (x_ * y_ - w_ * z_), 2 * (x_ * z_ + w_ * y_)],
         [2 * (x_ * y_ + w_ * z_), 1 - 2 * (x_ * x_ + z_ * z_), 2 * (y_ * z_ - w_ * x_)],
         [2 * (x_ * z_ - w_ * y_), 2 * (y_ * z_ + w_ * x_), 1 - 2 * (x_ * x_ + y_ * y_)]]
    for i in range(3):
        for j in range(3):
            near(Q[i][j], M[j][i], 1e-5, f"quaternion matrix [{i}][{j}] vs M^T")
    # RQDecomp3x3's Euler angles recompose M as Rz . Ry . Rx (degrees).
    E = mat_mul(rot_z(ez), mat_mul(rot_y(ey), rot_x(ex)))
    for i in range(3):
        for j in range(3):
            near(E[i][j], M[i][j], 1e-4, f"euler recomposition [{i}][{j}]")
    k = 90.0 / 0.6318
    o = (0.0, -0.2983 * k, 0.2851 * k)
    t_mm = (12.5, -30.25, 612.0)
    nose = [t_mm[i] + sum(R[i][j] * o[j] for j in range(3)) for i in range(3)]
    near(tx, nose[1] / k, 1e-4, "translation x' (image down)")
    near(ty, nose[0] / k, 1e-4, "translation y' (image right)")
    near(tz, nose[2] / k, 1e-4, "translation z")
    conf = struct.unpack_from("<68f", data, 73)
    check(all(abs(c - 0.8) < 1e-6 for c in conf), "confidences")
    pts = struct.unpack_from("<136f", data, 345)
    for i in range(68):
        k_ = OSF_TO_IBUG[i]
        if k_ >= 0:
            ex_, ey_ = landmark(k_)
        else:
            first = 36 if k_ == -1 else 42
            ex_ = sum(landmark(first + j)[0] for j in range(6)) / 6
            ey_ = sum(landmark(first + j)[1] for j in range(6)) / 6
        near(pts[2 * i], ex_, 1e-3, f"point {i} x")
        near(pts[2 * i + 1], ey_, 1e-3, f"point {i} y")
    p3 = struct.unpack_from("<210f", data, 889)
    check(all(math.isfinite(v) for v in p3), "3D points finite")
    # The eye outer corners sit on either side: x (subject's right +) of iBUG 36 > 0 > iBUG 45.
    check(p3[3 * 36] > 0 > p3[3 * 45], "3D points: x toward the subject's right")
    # OSF's model frame as facetracker.py packs it (x, -y, -z): the nose tip (30) at the origin,
    # the eyes above it (sent y < 0) and behind it (sent z > 0), the jaw corner further behind:
    # the face has depth, not one plane. OSF's own model: eye corner 36 at (0.316, -0.298, 0.285).
    for a in range(3):
        near(p3[3 * 30 + a], 0.0, 1e-6, f"nose tip axis {a}")
    check(p3[3 * 36 + 1] < -0.15 and p3[3 * 36 + 2] > 0.15, "eye corner above and behind the nose tip")
    check(p3[3 * 0 + 2] > p3[3 * 36 + 2] + 0.2, "jaw corner behind the eyes")
    near(p3[3 * 36], 0.316, 0.05, "eye corner x vs OSF's model")
    # Eyeball centres (68, 69) behind the pupils (66, 67).
    check(p3[3 * 68 + 2] > p3[3 * 66 + 2] and p3[3 * 69 + 2] > p3[3 * 67 + 2], "eyeballs behind the pupils")
    feats = struct.unpack_from("<14f", data, 1729)
    check(all(-1 <= v <= 1 for v in feats), "features in [-1, 1]")
    near(feats[12], 24 / 51, 1e-6, "mouth_open = jawOpen")


def ifm_name(n):
    for side, tag in (("Left", "L"), ("Right", "R")):
        if n.endswith(side) and n[:-len(side)] not in ("mouth", "jaw"):
            return n[:-len(side)] + "_" + tag
    return n


def ifm(data, sep="-"):
    text = data.decode("ascii")
    check(text.count("=") == 1 and text.endswith("|"), "one '=', ends with '|'")
    shapes, rest = text.split("=")
    items = shapes.split("|")
    check(items[-1] == "", "shape items end with '|'")
    values = dict(item.split(sep) for item in items[:-1])
    check(len(values) == 52, f"{len(values)} shapes")
    for i, n in enumerate(ARKIT):
        check(values.get(ifm_name(n)) == str(round(blend(i) * 100)), f"shape {n}")
    parts = rest.split("|")
    check(parts[0].startswith("head#") and parts[1].startswith("rightEye#") and parts[2].startswith("leftEye#"), "head / eyes")
    head = [float(v) for v in parts[0][5:].split(",")]
    check(len(head) == 6, "head has 6 numbers")
    near(head[0], -10, 1e-3, "head rx = -pitch")
    near(head[1], 20, 1e-3, "head ry = yaw")
    near(head[2], 0, 1e-3, "head rz")
    near(head[3], 0.0125, 1e-5, "head x (m)")
    near(head[4], 0.03025, 1e-5, "head y (m, up)")
    near(head[5], -0.612, 1e-5, "head z (m)")


DECODERS = {
    "opentrack.bin": opentrack,
    "osf.bin": osf,
    "ifm.txt": ifm,
    "ifm_v2.txt": lambda d: ifm(d, "&"),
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
