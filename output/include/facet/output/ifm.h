#pragma once
// iFacialMocap sink (DESIGN §5.1): the text stream the iFacialMocap iOS app sends to VSeeFace,
// VTube Studio and other iFacialMocap receivers, over UDP port 49983.
//
// Handshake (the vendor's page, ifacialmocap.com/for-developer): a receiver sends the ASCII string
// "iFacialMocap_sahuasouryya9218sauhuiayeta91555dy3719" to the device's UDP 49983; the device then
// streams to the sender's address, port 49983 (option `port`). facet listens on bind:listen_port,
// polls it (non-blocking) on every publish and switches the destination to the latest sender; a
// handshake that also contains "sendDataVersion=v2" selects the v2 separator. With `host` set, facet
// streams there from the start and opens no listener (no handshake; v2 only with option `v2`): the
// way to feed a receiver on the same machine, which itself holds port 49983 (VMagicMirror's
// iFacialMocapReceiver.ThreadMethod binds UdpClient(49983) and only reads — it sends no
// handshake; the user names the device's address instead). A listener port already in use makes
// open() fail (facetd retries it, firmware/loop.h).
//
// One ASCII datagram per tracked result (none while not tracking or before a handshake — the
// latter counted as dropped):
//   name-V|name-V|…|=head#rx,ry,rz,tx,ty,tz|rightEye#rx,ry,rz|leftEye#rx,ry,rz|
// 52 items in DESIGN §3 order, V = round(weight·100) (0–100), names are ARKit's raw strings:
// sided shapes end in _L/_R ("eyeBlink_L", "mouthSmile_R"), the direction shapes keep their names
// ("mouthLeft", "jawRight"); v2 uses '&' instead of '-' between name and value. Every item ends
// with '|' and '=' appears once. Angles in degrees with 4 decimals, positions with 5.
//
// How VMagicMirror reads it (malaybaku/VMagicMirror, iFacialMocapReceiver.cs,
// DeserializeMessageWithLessGcAlloc / ApplyDeserializeResult): spaces dropped, exactly one '=',
// each name is what precedes the first '-' (so only v1 parses there), a head# with 6 numbers is
// rotation + position, applied as UnityEngine.Quaternion.Euler(rx, ry, rz) (z, then x, then y);
// the eye rotations are not read (it takes the eyeLook* shapes). VMagicMirror calibrates the
// neutral itself (Calibrate: the inverse of the current head rotation).
// Head and eye conventions: ARKit's face-anchor frame, which is facet's head frame (x = the face's
// left, y up, z out of the face), with right-handed rotations about it:
//   rx = −pitch (+ = chin down), ry = +yaw (+ = turn to the subject's left), rz = −roll
//   tx, ty, tz = (x, −y, −z) of the camera-frame translation, metres (absolute; the vendor's
//   sample shows z ≈ −0.66 for a face in front of the phone)
//   eyes: rx = 25°·(eyeLookDown − eyeLookUp), ry = 30°·(look toward the subject's left − toward
//   the right), rz = 0 — the eyeLook shapes are 0 until pupils are tracked (issue 33), so the eye
//   rotations are 0 today.
// What is verified (tests/output/receiver_decoders.h): the fields, their order and the Euler
// composition VMagicMirror applies (each single-axis motion ends up about one Unity axis, with the
// sign above). Not verified: that a real iPhone running iFacialMocap uses the same sign for each
// axis — no capture from the app was available; the vendor page gives only "Euler angles X, Y, Z
// (degree), position X, Y, Z".
//
// Options ("sinks.ifm"):
//   bind         IPv4 string  "0.0.0.0"   address the handshake listener binds
//   listen_port  int 0–65535  49983       (0 = any free port; tests)
//   port         int 1–65535  49983       destination port
//   host         IPv4 string  ""          fixed destination instead of the handshake (no listener)
//   v2           bool  false              with `host`: the v2 separator ('&')
//   rate_hz      number 0–1000  60        at most this many datagrams per second of capture time
//   mirror       bool  false
// Thread safety: the encoder is a pure function; the sink is single-threaded.

#include <string>
#include <string_view>

#include "facet/output/pose.h"

namespace facet::output::ifm {

inline constexpr int kDefaultPort = 49983;
inline constexpr std::string_view kHandshake = "iFacialMocap_sahuasouryya9218sauhuiayeta91555dy3719";
inline constexpr std::string_view kVersion2 = "sendDataVersion=v2";

// ARKit's raw name of a blendshape ("eyeBlinkLeft" → "eyeBlink_L", "mouthLeft" → "mouthLeft").
std::string raw_name(int arkit_index);
std::string encode(const HeadPose& pose, bool v2);

}  // namespace facet::output::ifm
