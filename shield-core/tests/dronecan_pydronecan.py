"""Oracle for shield-core/tests/dronecan_pydronecan.rs: DroneCAN transfers
made by pydronecan (the `dronecan` package on PyPI), one JSON line each.

Usage: python3 dronecan_pydronecan.py SEED COUNT
"""
import json
import random
import sys

import dronecan
from dronecan.transport import Transfer


def frames(msg, node, tid, prio):
    t = Transfer(payload=msg, source_node_id=node, transfer_id=tid, transfer_priority=prio)
    return [{"id": f.message_id, "data": f.bytes.hex()} for f in t.to_frames()]


def main():
    seed, count = int(sys.argv[1]), int(sys.argv[2])
    rng = random.Random(seed)
    esc = dronecan.uavcan.equipment.esc.RawCommand
    bat = dronecan.uavcan.equipment.power.BatteryInfo
    for k in range(count):
        node, tid, prio = rng.randint(1, 127), rng.randint(0, 31), rng.randint(0, 31)
        if k % 2 == 0:
            cmd = [rng.randint(-8192, 8191) for _ in range(rng.randint(0, 20))]
            m = esc(cmd=cmd)
            case = {"kind": "esc", "cmd": cmd}
            cls = esc
        else:
            m = bat(
                voltage=rng.uniform(0, 60),
                current=rng.uniform(-100, 100),
                state_of_charge_pct=rng.randint(0, 127),
                battery_id=rng.randint(0, 255),
                model_name=[ord(c) for c in "shield-test"[: rng.randint(0, 11)]],
            )
            # The values as the wire holds them (float16 rounding).
            case = {
                "kind": "battery",
                "voltage": float(m.voltage),
                "current": float(m.current),
                "soc": m.state_of_charge_pct,
                "battery_id": m.battery_id,
            }
            cls = bat
        case.update(
            {
                "node": node,
                "tid": tid,
                "prio": prio,
                "dtid": cls.default_dtid,
                "signature": m._type.get_data_type_signature(),
                "frames": frames(m, node, tid, prio),
            }
        )
        print(json.dumps(case))


if __name__ == "__main__":
    main()
