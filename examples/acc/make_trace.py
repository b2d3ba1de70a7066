#!/usr/bin/env python3
"""Generates trace.candump: an ACC drive on a Toyota CAN bus (the signal
layouts of acc.dbc, which are Toyota's), deterministic, no dependencies.

Every 100 ms the car sends SPEED (0xB4), LEAD_INFO (0x2E6) and KINEMATICS
(0x24); every second the ACC controller sends its ACC_CONTROL (0x343)
command. The controller is naive: it always asks for +1.0 m/s^2 below
100 km/h. The car's actual motion in the log is what the shielded car
does (it brakes at -3 m/s^2 whenever the lead is closer than 30 m), so
the sensor frames after an intervention show the braking the shield
commanded. At the end LEAD_INFO stops (a radar dropout): its signal goes
stale and the shield sends the fail-safe command.

Usage: python3 make_trace.py [-v] > trace.candump
"""

import sys

VERBOSE = "-v" in sys.argv
SPEED, LEAD_INFO, KINEMATICS, ACC_CONTROL, OTHER = 0xB4, 0x2E6, 0x24, 0x343, 0x3BC


def put_motorola(data, start, length, raw):
    """Writes `raw` into a big-endian (DBC @0) signal whose MSB is `start`."""
    pos = start
    for i in range(length):
        bit = (raw >> (length - 1 - i)) & 1
        byte, b = divmod(pos, 8)
        data[byte] = (data[byte] & ~(1 << b) & 0xFF) | (bit << b)
        pos = (byte + 1) * 8 + 7 if b == 0 else pos - 1


def physical(value, factor, offset, length, signed):
    raw = round((value - offset) / factor)
    lo, hi = (-(1 << (length - 1)), (1 << (length - 1)) - 1) if signed else (0, (1 << length) - 1)
    return max(lo, min(hi, raw)) & ((1 << length) - 1)


def toyota_checksum(can_id, data):
    return (len(data) + (can_id & 0xFF) + (can_id >> 8) + sum(data[:-1])) & 0xFF


def frame(can_id, signals, checksum):
    data = [0] * 8
    for start, length, factor, offset, signed, value in signals:
        put_motorola(data, start, length, physical(value, factor, offset, length, signed))
    if checksum:
        data[7] = toyota_checksum(can_id, data)
    return can_id, data


def line(t, can_id, data):
    return f"({t:.6f}) can0 {can_id:03X}#{''.join(f'{b:02X}' for b in data)}"


def main():
    t0 = 1700000000.0
    speed = 75.0 / 3.6          # own speed, m/s
    lead_speed = 70.0 / 3.6     # lead car, m/s
    dist = 55.0                 # m
    accel = 0.0
    out = []
    ticks = 400                 # 40 s
    dropout = 370               # LEAD_INFO stops here
    for tick in range(ticks):
        t = t0 + tick * 0.1
        # The lead car slows down between 10 s and 20 s.
        lead_speed = max(0.0, lead_speed - (0.08 if 100 <= tick < 200 else 0.0))
        speed = max(0.0, speed + accel * 0.1)
        dist = max(0.0, dist + (lead_speed - speed) * 0.1)
        out.append(line(t, *frame(SPEED, [(47, 16, 0.01, 0.0, False, speed * 3.6)], True)))
        if tick < dropout:
            out.append(line(t + 0.001, *frame(LEAD_INFO, [
                (7, 13, 0.05, 0.0, False, min(dist, 300.0)),
                (23, 12, 0.025, 0.0, True, lead_speed - speed),
            ], True)))
        out.append(line(t + 0.002, *frame(KINEMATICS, [(17, 10, 0.03589, -18.375, False, accel)], False)))
        if tick % 25 == 0:
            out.append(line(t + 0.003, OTHER, [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00]))
        if tick % 10 == 9:
            proposal = 1.0 if speed * 3.6 < 100.0 else 0.0
            out.append(line(t + 0.005, *frame(ACC_CONTROL, [(7, 16, 0.001, 0.0, True, proposal)], True)))
            if VERBOSE:
                print(f"# t={tick / 10:5.1f} dist={dist:5.1f} m speed={speed * 3.6:5.1f} km/h lead={lead_speed * 3.6:5.1f} km/h accel={accel:+.1f}", file=sys.stderr)
            # What the shielded car then does.
            accel = -3.0 if dist < 30.0 else proposal
    print("\n".join(out))


if __name__ == "__main__":
    main()
