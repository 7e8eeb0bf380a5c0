#!/usr/bin/env python3
"""A PD controller in the loop: `cubli run SCENE --controller-process 'python3 pd_client.py'`.

Speaks the step protocol (../PROTOCOL.md) over stdin and stdout with the standard library
only: takes the configuration's drive train, then answers every step with the volts of
u = KP (reference - angle) - KD omega per axis, allocated to the wheels as eq. (8) inverts.
"""
import math
import struct
import sys
import zlib

VERSION = 3  # of the protocol
KP = (150.0, 150.0, 100.0)  # N m/rad, about x_B, y_B, z_B
KD = (4.0, 4.0, 2.3)  # N m s/rad
IN, OUT = sys.stdin.buffer, sys.stdout.buffer


def read_frame():
    """(intact, kind, seq, payload) of the next frame; exits at the end of the input."""
    last = b""
    while True:
        byte = IN.read(1)
        if not byte:
            sys.exit(0)
        if last == b"\xb1" and byte == b"\xc0":
            break
        last = byte
    head = IN.read(6)
    version, kind, seq, n = struct.unpack("<BBHH", head)
    payload, crc = IN.read(n), IN.read(4)
    intact = version == VERSION and struct.unpack("<I", crc)[0] == zlib.crc32(head + payload)
    return intact, kind, seq, payload


def send(kind, seq, payload):
    body = struct.pack("<BBHH", VERSION, kind, seq, len(payload)) + payload
    OUT.write(b"\xb1\xc0" + body + struct.pack("<I", zlib.crc32(body)))
    OUT.flush()


drive, volts, torque = None, [0.0] * 3, [0.0] * 3
while True:
    intact, kind, seq, p = read_frame()
    if not intact:
        send(0xE0, seq, struct.pack("<BBH", 1, VERSION, seq))  # bad CRC: the host sends it again
    elif kind == 0x01:  # configuration: the wheel axes (columns) and the motors
        drive = struct.unpack_from("<9f", p, 0), *struct.unpack_from("<4f", p, 36)
        send(0x81, seq, struct.pack("<BBIB", 0, 0, 0, 0))  # no ticks counted, no channels
    elif kind == 0x02 and drive:  # step, with the measured state (a process gets it)
        flags, *v = struct.unpack("<B13f", p)
        ref, (w, x, y, z), omega, wheel = v[0:3], v[3:7], v[7:10], v[10:13]
        angles = (
            math.atan2(2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
            math.asin(max(-1.0, min(1.0, -2 * (x * z - w * y)))),
            math.atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z)),
        )
        if flags & 1:
            a, rm, kt, kb, v_max = drive
            torque = [KP[k] * (ref[k] - angles[k]) - KD[k] * omega[k] for k in range(3)]
            rotor = [-sum(a[3 * j + i] * torque[i] for i in range(3)) for j in range(3)]
            volts = [max(-v_max, min(v_max, rm / kt * rotor[j] + kb * wheel[j])) for j in range(3)]
        # The command alone: no estimate to report, no telemetry, no ticks counted.
        send(0x82, seq, struct.pack("<B6fI", 0, *volts, *torque, 0))
    else:
        send(0xE0, seq, struct.pack("<BBH", 5 if kind == 0x02 else 4, VERSION, seq))
