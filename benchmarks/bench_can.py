"""ESC bus capacity: 4 ESCs at 400 Hz for 60 s of plant time, lockstep, one process.

    python benchmarks/bench_can.py [--iface virtual:bench] [--rate-hz 400] [--duration-s 60]
    python benchmarks/bench_can.py --two-process 10


Runs the real Plant with its CanEscBus and the companion's EscBusListener on the same bus, a
d = -12 % step on motor 2 at 10 s (through GetSet, like `mavaug inject thrust-loss --via can:`),
and prints: commands sent / received / lost, frames and data bytes per second of plant time,
the load this traffic would put on a 1 Mbit/s CAN bus, the host cost per tick, and the time for
d_hat to come within 1 point of the step. Not a timed test: figures only.

``--two-process N``: N trials of the real-time, two-process setup of
tests/integration/test_can_two_process.py (the plant in its own process on udp_multicast, paced
at 500 Hz): the wall time for d_hat to come within 1 point of a d = -12 % step written through
GetSet, and the wall time from the plant process's last tick until the listener reports all four
ESCs silent. The test checks that both happen; these are the figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from mavaug.can import EscBusListener, EstimatorParams, set_esc_d
from mavaug.config import load_vehicle
from sitl_plant.can_bus import CanEscBus
from sitl_plant.sim import Plant

#: 29-bit data frame bits besides data: SOF, id, SRR, IDE, RTR, r1, r0, DLC, CRC, delims, ACK,
#: EOF, intermission; worst-case stuffing adds one bit per 4 of the 54 + 8n stuffable bits
FRAME_OVERHEAD_BITS = 67


def two_process(trials: int) -> None:
    """The real-time figures of the two-process setup (module docstring)."""
    import os
    import random
    import subprocess
    import sys
    from pathlib import Path

    import numpy as np

    root = Path(__file__).resolve().parents[1]
    script = root / "tests" / "integration" / "can_plant_process.py"
    vehicle = load_vehicle("vehicle.toml")
    settle, silent = [], []
    for _ in range(trials):
        iface = f"udp_multicast:239.74.163.2@{random.randint(20000, 60000)}"
        lis = EscBusListener(iface, EstimatorParams.from_vehicle(vehicle), start_s=time.monotonic())
        env = dict(os.environ, PYTHONPATH=str(root))
        proc = subprocess.Popen([sys.executable, str(script), iface, "600"], env=env,
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready"

        def until(pred, timeout_s=30.0, lis=lis):
            end = time.monotonic() + timeout_s
            while time.monotonic() < end:
                lis.poll(time.monotonic(), timeout_s=0.002)
                if pred(lis.status(time.monotonic())):
                    return time.monotonic()
            return None

        until(lambda s: s["commands"] > 100 and None not in s["d_hat_pct"])
        set_esc_d(iface, 2, -12.0, timeout_s=5.0)
        t_w = time.monotonic()
        t_ok = until(lambda s: abs(s["d_hat_pct"][1] + 12.0) < 1.0)
        settle.append(np.nan if t_ok is None else t_ok - t_w)
        proc.stdin.write("stop\n")
        proc.stdin.flush()
        proc.stdout.readline()            # the final stats: the last tick has been sent
        t_end = time.monotonic()
        t_s = until(lambda s: len(s["silent_motors"]) == 4)
        silent.append(np.nan if t_s is None else t_s - t_end)
        proc.wait(30)
        lis.close()
    for name, v in (("d_hat within 1 point of the step", settle),
                    ("all 4 ESCs reported silent after the plant's last tick", silent)):
        a = np.array(v) * 1e3
        print(f"  {name}: median {np.nanmedian(a):.0f} ms, max {np.nanmax(a):.0f} ms "
              f"over {len(a)} trials ({int(np.isnan(a).sum())} never)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iface", default="virtual:bench")
    ap.add_argument("--rate-hz", type=float, default=400.0)
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--bitrate", type=float, default=1e6)
    ap.add_argument("--two-process", type=int, default=0, metavar="N",
                    help="N real-time trials with the plant in another process (udp_multicast)")
    a = ap.parse_args()
    if a.two_process:
        print(f"ESC bus, two processes on udp_multicast, real time: {a.two_process} trials")
        two_process(a.two_process)
        return

    base = load_vehicle("vehicle.toml")
    vehicle = dataclasses.replace(base, control_rate_hz=a.rate_hz, physics_rate_hz=a.rate_hz * 5)
    plant = Plant(vehicle)
    bus = CanEscBus(plant, a.iface)
    lis = EscBusListener(a.iface, EstimatorParams.from_vehicle(vehicle))
    n_ticks = int(round(a.duration_s * a.rate_hz))
    t_bus = t_lis = 0.0
    t_step = None
    within_s = None

    def step():
        nonlocal t_bus, t_lis
        plant.sense()
        plant.advance()
        t0 = time.perf_counter()
        bus.service()
        t1 = time.perf_counter()
        lis.poll(plant.time_s)
        t_bus += t1 - t0
        t_lis += time.perf_counter() - t1

    wall0 = time.perf_counter()
    while plant.tick < n_ticks:
        if t_step is None and plant.time_s >= min(10.0, a.duration_s / 2):
            set_esc_d(a.iface, 2, -12.0, timeout_s=1.0, pump=step)
            t_step = plant.time_s
        step()
        if t_step is not None and within_s is None:
            d = lis.status()["d_hat_pct"]
            if abs(d[1] + 12.0) < 1.0 and all(abs(d[i]) < 1.0 for i in (0, 2, 3)):
                within_s = plant.time_s - t_step
    wall = time.perf_counter() - wall0
    st = bus.stats
    s = lis.status()
    sim_s = plant.time_s
    bits = FRAME_OVERHEAD_BITS * st.frames_sent + 8 * st.data_bytes_sent
    stuffed = bits + (54 * st.frames_sent + 8 * st.data_bytes_sent) / 4
    print(f"ESC bus benchmark: {a.iface}, {plant.n_motors}"
          f" ESCs, {a.rate_hz:g} Hz, {sim_s:.1f} s plant time ({plant.tick} ticks), lockstep")
    print(f"  commands sent {st.commands_sent}, received by the ESCs {st.commands_received}, "
          f"lost {st.commands_lost}, mismatched {st.command_mismatch}")
    print(f"  listener: commands {s['commands']}, esc.Status {s['statuses']}, "
          f"malformed {s['malformed']}, foreign {s['foreign']}")
    print(f"  frames sent {st.frames_sent} = {st.frames_sent / sim_s:.0f} frames/s "
          f"({st.frames_sent / plant.tick:.2f} per tick: RawCommand 1 + 4 x esc.Status 3 "
          f"+ NodeStatus), {st.data_bytes_sent / sim_s:.0f} data bytes/s")
    print(f"  on a {a.bitrate / 1e6:g} Mbit/s CAN bus: {bits / sim_s / 1e3:.0f} kbit/s = "
          f"{100 * bits / sim_s / a.bitrate:.0f} % load ({100 * stuffed / sim_s / a.bitrate:.0f} "
          f"% with worst-case bit stuffing)")
    print(f"  host cost per tick: bus.service {1e6 * t_bus / plant.tick:.0f} us, listener.poll "
          f"{1e6 * t_lis / plant.tick:.0f} us; wall {wall:.1f} s = "
          f"{sim_s / wall:.2f} x real time (plant + bus + listener)")
    print(f"  d = -12 % on motor 2 at t = {t_step:.2f} s: d_hat within 1 point after "
          f"{within_s if within_s is None else f'{within_s * 1e3:.0f} ms'}; at the end "
          f"d_hat = [{', '.join(f'{d:+.2f}' for d in s['d_hat_pct'])}] %, faulty motor "
          f"{s['faulty_motor']}")
    bus.close()
    lis.close()


if __name__ == "__main__":
    main()
