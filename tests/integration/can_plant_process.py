"""Run the Plant with its ESC bus in real time, in its own process (for the two-process test).

    python tests/integration/can_plant_process.py IFACE DURATION_S

Prints ``ready`` once the bus is open, then one JSON line of CanBusStats at the end.
"""

from __future__ import annotations

import json
import sys
import time


def main(iface: str, duration_s: float) -> None:
    from mavaug.config import load_vehicle
    from sitl_plant.can_bus import CanEscBus
    from sitl_plant.sim import Plant

    plant = Plant(load_vehicle("vehicle.toml"))
    with CanEscBus(plant, iface) as bus:
        print("ready", flush=True)
        t0 = time.monotonic()
        late_ticks = 0
        while plant.time_s < duration_s:
            plant.sense()
            plant.advance()
            bus.service()
            wait = t0 + plant.time_s - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            else:
                late_ticks += 1
        out = bus.stats.as_dict()
        out["late_ticks"] = late_ticks
        out["d_pct"] = list(plant.faults.d_pct)
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]))
