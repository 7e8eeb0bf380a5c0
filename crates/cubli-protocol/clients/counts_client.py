#!/usr/bin/env python3
"""A hobby cube's firmware loop as a step-protocol peer reading the sensors' counts.

    cubli run scenes/hobby-cube.ron --controller-process \
        'python3 crates/cubli-protocol/clients/counts_client.py' --input counts

Python's standard library only, as a firmware has only its own code: it gets what the board
gets (../PROTOCOL.md, input 2), the IMU's int16 registers and the encoders' 32-bit counters,
and does what its firmware does with them:

- while the cube is held still (`initial.held_s`), it calibrates: the gyro's bias is the mean
  rate, the attitude's tilt the mean accelerometer direction (yaw is unknown: it starts at 0);
- then it runs a complementary filter (the gyro integrated, pulled toward the accelerometer's
  vertical by KP_ACC) and a PD law on the estimated tilt, with the wheels' speeds damped;
- it writes 8-bit PWM with a direction pin (with COAST_WHEN_SATURATED=1 in its environment, it
  lets a driver coast where the command saturates, as many hobby firmwares do); the drivers
  coast while it calibrates;
- it names its own signals (its tilt estimate, the gyro bias, the duties), which cubli records
  beside the true state.
"""
import math
import os
import struct
import sys
import zlib

VERSION = 3  # of the protocol
KP = tuple(float(k) for k in os.environ.get("KP", "2.5,2.5").split(","))  # N m/rad, x_B, y_B
KD = tuple(float(k) for k in os.environ.get("KD", "0.25,0.25,0.02").split(","))  # N m s/rad
KW = float(os.environ.get("KW", "-0.0005"))  # N m s/rad: the wheels' speeds fed back
# Saturated commands switch the driver off (coast), as many hobby firmwares do: the cube then
# loses its torque when it needs it most (docs/your-robot.md shows the difference).
COAST_WHEN_SATURATED = os.environ.get("COAST_WHEN_SATURATED") == "1"
KP_ACC = 0.7  # 1/s: how fast the accelerometer pulls the estimate's vertical
PWM = 255  # the driver's duty at full supply
CHANNELS = [("alpha_est", "rad"), ("beta_est", "rad"), ("bias_x", "rad/s"),
            ("bias_y", "rad/s"), ("bias_z", "rad/s"), ("duty_A", ""), ("duty_B", ""),
            ("duty_C", "")]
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


def configure(p):
    """The board's description: the drive train and, with input 2, the sensors' front end."""
    axes = struct.unpack_from("<9f", p, 0)
    rm, kt, kb, v_max = struct.unpack_from("<4f", p, 36)
    dt, period = struct.unpack_from("<2f", p, 59)
    if p[67] != 2:
        return None  # this firmware reads counts only
    at = 68 + 24  # past Mahony's gains and the starting attitude: this firmware finds its own
    n, fusion = p[at], p[at + 1]
    at += 2
    imus = []
    for _ in range(n):
        gyro_lsb, accel_lsb, turned = *struct.unpack_from("<2f", p, at), p[at + 8]
        at += 9
        matrix = (1, 0, 0, 0, 1, 0, 0, 0, 1)
        if turned:
            matrix = struct.unpack_from("<9f", p, at)
            at += 36
        if fusion == 1:
            at += 4
        imus.append((gyro_lsb, accel_lsb, matrix))
    (encoder_lsb,) = struct.unpack_from("<f", p, at)
    return dict(axes=axes, rm=rm, kt=kt, kb=kb, v_max=v_max, dt=dt, every=round(period / dt),
                imus=imus, encoder_lsb=encoder_lsb)


def turned(matrix, v):
    """matrix (column by column) times v."""
    return [sum(matrix[3 * i + r] * v[i] for i in range(3)) for r in range(3)]


def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def up_in_body(q):
    """The world's vertical in B: the third row of R(q)."""
    w, x, y, z = q
    return (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


def from_up(up):
    """The attitude of least rotation whose vertical in B is `up` (yaw 0)."""
    n = math.sqrt(sum(u * u for u in up)) or 1.0
    ux, uy, uz = (u / n for u in up)
    # The rotation taking `up` (in B) onto z_W: about up x z by the angle between them.
    w = math.sqrt(max(0.0, (1 + uz) / 2))
    s = 1 / (2 * w) if w > 1e-6 else 0.0
    return (w, uy * s, -ux * s, 0.0)


class Firmware:
    def __init__(self, board):
        self.b = board
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.bias = [0.0, 0.0, 0.0]
        self.sums, self.calibrated = [0.0] * 6 + [0], False
        self.wide, self.last, self.since = None, None, 0
        self.wheel = [0.0] * 3
        self.volts, self.torque, self.modes, self.duty = [0.0] * 3, [0.0] * 3, [1, 1, 1], [0] * 3

    def wheels(self, raw):
        """The encoders' counters, extended past their 32 bits by step-to-step differences."""
        if self.wide is None:
            self.wide = list(raw)
        else:
            for j in range(3):
                self.wide[j] += (raw[j] - self.last[j] + 2**31) % 2**32 - 2**31
        self.last = raw
        return self.wide

    def step(self, flags, counts, raw_wheels):
        b, dt = self.b, self.b["dt"]
        gyro_lsb, accel_lsb, matrix = b["imus"][0]
        gyro = turned(matrix, [c * gyro_lsb for c in counts[0:3]])
        force = turned(matrix, [c * accel_lsb for c in counts[3:6]])
        angle = [c * b["encoder_lsb"] for c in self.wheels(raw_wheels)]
        self.since += 1
        if self.since == 1:
            self.angle0 = angle
        if not self.calibrated:
            # Held still: sum the rates and the vertical until the cube is let go (its rate
            # leaves the noise) or 2 s have passed.
            moving = self.sums[6] > 50 and max(abs(g - s / self.sums[6]) for g, s in
                                               zip(gyro, self.sums[0:3])) > 0.05
            if moving or self.sums[6] >= 2000:
                k = max(self.sums[6], 1)
                self.bias = [s / k for s in self.sums[0:3]]
                self.q = from_up([s / k for s in self.sums[3:6]])
                self.calibrated = True
            else:
                for i in range(3):
                    self.sums[i] += gyro[i]
                    self.sums[3 + i] += force[i]
                self.sums[6] += 1
        rate = [g - bi for g, bi in zip(gyro, self.bias)]
        if self.calibrated:
            up = up_in_body(self.q)
            n = math.sqrt(sum(f * f for f in force)) or 1.0
            meas = [f / n for f in force]
            pull = [meas[1] * up[2] - meas[2] * up[1], meas[2] * up[0] - meas[0] * up[2],
                    meas[0] * up[1] - meas[1] * up[0]]
            w = [r + KP_ACC * e for r, e in zip(rate, pull)]
            dq = quat_mul(self.q, (0.0, *(0.5 * dt * x for x in w)))
            q = [a + d for a, d in zip(self.q, dq)]
            n = math.sqrt(sum(x * x for x in q))
            self.q = tuple(x / n for x in q)
        if flags & 1:
            every = b["every"] * dt
            if self.since > 1:
                self.wheel = [(a - a0) / every for a, a0 in zip(angle, self.angle0)]
            self.angle0 = angle
            self.control(rate)
        return rate

    def control(self, rate):
        b = self.b
        w, x, y, z = self.q
        alpha = math.atan2(2 * (y * z + w * x), 1 - 2 * (x * x + y * y))
        beta = math.asin(max(-1.0, min(1.0, -2 * (x * z - w * y))))
        self.est = (alpha, beta)
        if not self.calibrated:
            self.volts, self.torque, self.modes, self.duty = [0.0] * 3, [0.0] * 3, [1] * 3, [0] * 3
            return
        a = b["axes"]
        # The wheels' speeds about x_B, y_B, z_B (their axes are A's columns).
        spin = [sum(a[3 * j + i] * self.wheel[j] for j in range(3)) for i in range(3)]
        self.torque = [-KP[0] * alpha - KD[0] * rate[0] + KW * spin[0],
                       -KP[1] * beta - KD[1] * rate[1] + KW * spin[1],
                       -KD[2] * rate[2] + KW * spin[2]]
        rotor = [-sum(a[3 * j + i] * self.torque[i] for i in range(3)) for j in range(3)]
        v_max = b["v_max"]
        for j in range(3):
            v = b["rm"] / b["kt"] * rotor[j] + b["kb"] * self.wheel[j]
            duty = min(PWM, round(abs(v) / v_max * PWM))
            self.duty[j] = math.copysign(duty, v)
            self.modes[j] = 1 if COAST_WHEN_SATURATED and abs(v) > v_max else 0
            self.volts[j] = self.duty[j] / PWM * v_max

    def reply(self, rate):
        alpha, beta = getattr(self, "est", (0.0, 0.0))
        signals = [alpha, beta, *self.bias, *self.duty]
        read = struct.pack("<7f", *self.q, *rate)
        drivers = struct.pack("<3B3f", *self.modes, 0.0, 0.0, 0.0)
        # Contents: what the law read (it estimates), the drivers' modes, the channels.
        return (struct.pack("<B6fI", 1 | 4 | 8, *self.volts, *self.torque, 0) + read + drivers
                + struct.pack(f"<{len(signals)}f", *signals))


def ready():
    out = struct.pack("<BBIB", 0, 0, 0, len(CHANNELS))
    for name, unit in CHANNELS:
        out += bytes([len(name)]) + name.encode() + bytes([len(unit)]) + unit.encode()
    return out


firmware, last = None, None
while True:
    intact, kind, seq, p = read_frame()
    if not intact:
        send(0xE0, seq, struct.pack("<BBH", 1, VERSION, seq))  # bad CRC: the host sends it again
    elif kind == 0x01:
        board = configure(p)
        if board is None:
            send(0xE0, seq, struct.pack("<BBH", 6, VERSION, seq))  # not counts: cannot run it
        else:
            firmware, last = Firmware(board), None
            send(0x81, seq, ready())
    elif kind == 0x02 and firmware:
        if last and last[0] == seq:
            send(0x82, seq, last[1])  # asked again: the same reply, not stepped twice
            continue
        n = len(firmware.b["imus"])
        flags = p[0]
        counts = struct.unpack_from(f"<{6 * n}h", p, 13)
        raw_wheels = [c & 0xFFFFFFFF for c in struct.unpack_from("<3i", p, 13 + 12 * n)]
        rate = firmware.step(flags, counts, raw_wheels)
        last = (seq, firmware.reply(rate))
        send(0x82, seq, last[1])
    else:
        send(0xE0, seq, struct.pack("<BBH", 5 if kind == 0x02 else 4, VERSION, seq))
