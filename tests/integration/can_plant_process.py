"""Run the Plant with its ESC bus in real time, in its own process (for the two-process test).

    python tests/integration/can_plant_process.py IFACE MAX_DURATION_S

Prints ``ready`` once the bus is open, runs paced at the control rate until a line (or end of
file) arrives on stdin, or ``MAX_DURATION_S`` of plant time has passed, then prints one JSON line
of CanBusStats.
"""

from __future__ import annotations

import json
import select
import sys
import time


def main(iface: str, max_duration_s: float) -> None:
    from mavaug.config import load_vehicle
    from sitl_plant.can_bus import CanEscBus
    from sitl_plant.sim import Plant

    plant = Plant(load_vehicle("vehicle.toml"))
    with CanEscBus(plant, iface) as bus:
        print("ready", flush=True)
        t0 = time.monotonic()
        late_ticks = 0
        stdin = (sys.stdin,)
        while plant.time_s < max_duration_s:
            plant.sense()
            plant.advance()
            bus.service()
            wait = t0 + plant.time_s - time.monotonic()
            if wait <= 0:
                late_ticks += 1
            if select.select(stdin, (), (), max(0.0, wait))[0]:
                break  # told to stop (a line, or the parent closed the pipe)
        out = bus.stats.as_dict()
        out["late_ticks"] = late_ticks
        out["d_pct"] = list(plant.faults.d_pct)
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]))
