"""Oracle for host-compiler/tests/binding_drone.rs: DroneCAN messages of the
binding catalogue serialised by pydronecan (the `dronecan` package on PyPI),
one JSON line each: the data type ID, the signature, the payload bytes and
the value of every catalogue field (floats as pydronecan holds them, which
the test compares within the type's precision).

Usage: python3 dronecan_catalog.py SEED COUNT
"""
import json
import random
import sys

import dronecan
from dronecan.transport import Transfer


def payload(msg):
    # The transfer's payload: reassemble pydronecan's own frames.
    t = Transfer(payload=msg, source_node_id=1, transfer_id=0, transfer_priority=8)
    frames = t.to_frames()
    data = b"".join(bytes(f.bytes[:-1]) for f in frames)
    return data[2:] if len(frames) > 1 else data


def main():
    seed, count = int(sys.argv[1]), int(sys.argv[2])
    rng = random.Random(seed)
    eq = dronecan.uavcan.equipment
    for k in range(count):
        kind = k % 4
        if kind == 0:
            n = rng.randint(1, 20)
            m = eq.esc.RawCommand(cmd=[rng.randint(-8192, 8191) for _ in range(n)])
            fields = {f"cmd[{i}]": int(v) for i, v in enumerate(m.cmd)}
            name = "uavcan.equipment.esc.RawCommand"
        elif kind == 1:
            m = eq.ahrs.Solution()
            m.timestamp.usec = rng.randint(0, 2**56 - 1)
            m.orientation_xyzw = [rng.uniform(-1, 1) for _ in range(4)]
            fields = {"timestamp": int(m.timestamp.usec)}
            name = "uavcan.equipment.ahrs.Solution"
            floats = {f"orientation_xyzw[{i}]": float(v) for i, v in enumerate(m.orientation_xyzw)}
        elif kind == 2:
            m = eq.gnss.Fix2()
            m.timestamp.usec = rng.randint(0, 2**56 - 1)
            m.gnss_timestamp.usec = rng.randint(0, 2**56 - 1)
            m.gnss_time_standard = rng.randint(0, 7)
            m.num_leap_seconds = rng.randint(0, 255)
            m.longitude_deg_1e8 = rng.randint(-(2**36), 2**36 - 1)
            m.latitude_deg_1e8 = rng.randint(-(2**36), 2**36 - 1)
            m.height_ellipsoid_mm = rng.randint(-(2**26), 2**26 - 1)
            m.height_msl_mm = rng.randint(-(2**26), 2**26 - 1)
            m.ned_velocity = [rng.uniform(-30, 30) for _ in range(3)]
            m.sats_used = rng.randint(0, 63)
            m.status = rng.randint(0, 3)
            m.mode = rng.randint(0, 15)
            m.sub_mode = rng.randint(0, 63)
            fields = {
                "timestamp": int(m.timestamp.usec),
                "gnss_timestamp": int(m.gnss_timestamp.usec),
                "gnss_time_standard": int(m.gnss_time_standard),
                "num_leap_seconds": int(m.num_leap_seconds),
                "longitude_deg_1e8": int(m.longitude_deg_1e8),
                "latitude_deg_1e8": int(m.latitude_deg_1e8),
                "height_ellipsoid_mm": int(m.height_ellipsoid_mm),
                "height_msl_mm": int(m.height_msl_mm),
                "sats_used": int(m.sats_used),
                "status": int(m.status),
                "mode": int(m.mode),
                "sub_mode": int(m.sub_mode),
            }
            floats = {f"ned_velocity[{i}]": float(v) for i, v in enumerate(m.ned_velocity)}
            name = "uavcan.equipment.gnss.Fix2"
        else:
            m = eq.power.BatteryInfo()
            names = [
                "temperature", "voltage", "current", "average_power_10sec",
                "remaining_capacity_wh", "full_charge_capacity_wh", "hours_to_full_charge",
            ]
            for f in names:
                setattr(m, f, rng.uniform(-100, 400))
            m.status_flags = rng.randint(0, 2**11 - 1)
            m.state_of_health_pct = rng.randint(0, 127)
            m.state_of_charge_pct = rng.randint(0, 127)
            m.state_of_charge_pct_stdev = rng.randint(0, 127)
            m.battery_id = rng.randint(0, 255)
            m.model_instance_id = rng.randint(0, 2**32 - 1)
            m.model_name = [ord(c) for c in "pack"[: rng.randint(0, 4)]]
            fields = {
                f: int(getattr(m, f))
                for f in [
                    "status_flags", "state_of_health_pct", "state_of_charge_pct",
                    "state_of_charge_pct_stdev", "battery_id", "model_instance_id",
                ]
            }
            floats = {f: float(getattr(m, f)) for f in names}
            name = "uavcan.equipment.power.BatteryInfo"
        if kind == 0:
            floats = {}
        data = payload(m)
        print(json.dumps({
            "name": name,
            "dtid": m._type.default_dtid,
            "signature": m._type.get_data_type_signature(),
            "payload": data.hex(),
            "ints": fields,
            "floats": floats,
        }))


if __name__ == "__main__":
    main()
