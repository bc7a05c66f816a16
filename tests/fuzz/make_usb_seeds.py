#!/usr/bin/env python3
"""Writes the seed inputs of the dfu and control fuzz targets (tests/fuzz/fuzz_dfu.cpp,
fuzz_control.cpp; their headers define the event encoding) into DIR/dfu and DIR/control.
Usage: tests/fuzz/make_usb_seeds.py DIR   (the checked-in seeds: tests/fuzz/corpus)"""
import json, os, struct, sys, zlib

# ── dfu: events ──
IN, STD = 0x80, 0x40
DETACH, DNLOAD, UPLOAD, GETSTATUS, CLRSTATUS, GETSTATE, ABORT = range(7)


def req(r, value=0, length_code=0, data=None):
    """op 1: a request to the DFU interface; data: the OUT data stage (all bytes)."""
    b = bytes([1, r]) + struct.pack('<H', value) + bytes([length_code])
    if data is not None:
        b += bytes([0]) + data
    return b


def status():
    return req(IN | GETSTATUS, 0, 252)


def bus(kind):  # 0 BIND, 1 UNBIND, 2 ENABLE, 3 DISABLE, 4 SUSPEND, 5 RESUME, 6 unknown
    return bytes([3, kind])


def tick(ms):
    return bytes([4]) + struct.pack('<H', ms)


OWNER, RELEASE = bytes([5]), bytes([7])


def faults(begin=0, write_after=0, wf=0, hold=0):
    return bytes([6, begin, write_after, wf, hold])


to_dfu = status() + req(IN | GETSTATE, 0, 1) + req(DETACH, 1000, 0, b'') + bus(3) + bus(2) + OWNER


def block(n, size=16):
    return req(DNLOAD, n, size, bytes([n & 0xFF]) * size) + status()


download = block(0) + block(1) + req(DNLOAD, 2, 0, b'') + status() + status()
dfu = {
    'download': to_dfu + download + status() + tick(1500) + OWNER + status(),
    'errors': to_dfu + req(IN | UPLOAD, 0, 16) + status() + req(CLRSTATUS, 0, 0, b'') + block(0) +
              req(DNLOAD, 5, 16, b'x' * 16) + status() + req(CLRSTATUS, 0, 0, b'') + block(0) +
              req(ABORT, 0, 0, b'') + status() + req(DNLOAD, 0, 251) + req(CLRSTATUS, 0, 0, b'') +
              req(DNLOAD, 0, 16) + bytes([0x85]) + b'abcde' + status() + req(CLRSTATUS, 0, 0, b'') +
              req(DNLOAD, 0, 16, b'y' * 16) + req(DNLOAD, 1, 16) + status() + req(CLRSTATUS, 0, 0, b'') + status(),
    'held_manifest': to_dfu + faults(hold=1) + block(0) + req(DNLOAD, 1, 0, b'') + status() + status() +
                     req(ABORT, 0, 0, b'') + status() + RELEASE + status() + status(),
    'refused': to_dfu + faults(write_after=0, begin=1) + block(0) + status() + req(CLRSTATUS, 0, 0, b'') +
               faults(wf=0x19) + download + tick(11000) + OWNER,
    'raw_events': bytes([2, 30]) + bytes(range(30)) + bytes([0, 0xA1, 0x01, 0x00, 0x03, 0x00, 0x00, 0x40, 0x00]) +
                  bytes([0, 0x81, 0x06, 0x00, 0x22, 0x00, 0x00, 0x40, 0x00]) + bus(6) + bytes([8, 2]) +
                  req(STD | GETSTATUS | IN, 0, 6) + bus(1) + bus(0),
}

# ── control: events ──


def frame(op, seq, payload=b'', split=0, flip=0, update_offset=False):
    """op 1: a frame with the right CRC; payload ≤ 127 bytes."""
    assert len(payload) < 128
    c = len(payload) | (0x80 if update_offset else 0)
    return bytes([1, op]) + struct.pack('<H', seq) + bytes([c]) + payload + bytes([split, flip])


def js(op, obj):
    text = json.dumps(obj, separators=(',', ':')).encode()
    return bytes([5, op, len(text)]) + text


def raw(b):
    return bytes([0, len(b)]) + b


def wire(op, seq, payload=b''):  # a frame as bytes on the wire (for raw events)
    h = b'fc' + bytes([1, op]) + struct.pack('<HHI', seq, 0, len(payload)) + payload
    return h + struct.pack('<I', zlib.crc32(h))


def wait(ms):
    return bytes([2]) + struct.pack('<H', ms)


def handler(code=0, no_installer=False, begin=0, write_after=0, wf=0):
    return bytes([4, code | (0x80 if no_installer else 0), begin, write_after, wf])


control = {
    'requests': b''.join(frame(op, 0x100 + op) for op in (1, 2, 5, 6, 7, 11)) + frame(1, 0x106) +
                js(3, {'log_level': 'debug', 'sinks': [{'name': 'file'}]}) + js(2, {}) + frame(4, 7) +
                frame(4, 7) + js(4, {'schema_version': 1}),
    'errors': raw(b'garbage') + raw(wire(1, 9)[:7]) + wait(600) + raw(b'fc\x02\x01' + bytes(12)) +
              raw(b'fc\x01\x01\x00\x00\x00\x00\xff\xff\xff\xff') + frame(1, 3, flip=13) + frame(0x81, 4) +
              frame(0x33, 5) + frame(3, 6, b'[1,2]') + frame(3, 8, b'{') + frame(4, 10) + handler(1) +
              frame(1, 11) + frame(6, 12) + handler(0),
    'chunks': frame(3, 20, b'{"a":{"b":[1,2,3]}}', split=5) + raw(wire(1, 21) + wire(2, 22) + wire(5, 23)) +
              raw(wire(1, 24)[:3]) + raw(wire(1, 24)[3:]) + frame(1, 25, split=15) + bytes([3]) + frame(1, 25),
    'update': js(8, {'size': 40}) + frame(9, 30, b'0123456789' * 2, update_offset=True) +
              frame(9, 31, b'abcdefghij' * 2, update_offset=True) + frame(10, 32) + frame(11, 33) +
              frame(9, 34, b'late', update_offset=True) + js(8, {'size': 40}) +
              frame(9, 35, b'\x05' + bytes(7) + b'xx') + js(8, {'size': 0}) + handler(0, True) + js(8, {'size': 4}) +
              handler(0, False, 0, 1, 0) + js(8, {'size': 100}) + frame(9, 36, b'z' * 40, update_offset=True) +
              js(8, {'size': 8}) + bytes([3]) + frame(10, 37),
}

out = sys.argv[1] if len(sys.argv) > 1 else 'tests/fuzz/corpus'
for name, seeds in (('dfu', dfu), ('control', control)):
    os.makedirs(os.path.join(out, name), exist_ok=True)
    for k, v in seeds.items():
        with open(os.path.join(out, name, k), 'wb') as f:
            f.write(v)
print('seeds:', sum(len(s) for s in (dfu, control)))
