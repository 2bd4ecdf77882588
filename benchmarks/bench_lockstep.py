"""Lockstep over UDP against an older source tree and against the transport floor, in one run.

    python benchmarks/bench_lockstep.py [--old DIR] [--rounds 3]

Each round runs, alternating so that the machine's drift hits both alike:

- this tree's lockstep loop (``bench_udp.py``'s: ``sitl-plant --lockstep`` as a subprocess,
  the companion runtime in-process, paper-load, 10,000 ticks at 500 Hz), in ticks/s;
- the same loop from ``--old DIR`` (a checkout of an older commit, e.g. made with
  ``git worktree add /tmp/old_main <commit>``), run from that tree's own bench_udp.py;
- the floor: a raw ping-pong between two processes over UDP on 127.0.0.1, a 64-byte
  ``struct``-packed datagram each way per round trip (what one lockstep tick needs at least).

Printed: the calibration figure, the medians, and the ratios new / old and new / floor.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # tests/support

from support.calibration import calibration_ns  # noqa: E402

PONG = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
while True:
    data, addr = s.recvfrom(2048)
    if data == b"stop":
        break
    s.sendto(data, addr)
"""


def ping_pong(n: int = 10_000) -> float:
    """Round trips per second between two processes, one struct-packed datagram each way."""
    p = subprocess.Popen([sys.executable, "-c", PONG], stdout=subprocess.PIPE, text=True)
    port = int(p.stdout.readline())
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    pack = struct.Struct("<Q7f").pack
    t0 = time.perf_counter()
    for k in range(n):
        s.sendto(pack(k, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7) + bytes(28), ("127.0.0.1", port))
        s.recvfrom(2048)
    rate = n / (time.perf_counter() - t0)
    s.sendto(b"stop", ("127.0.0.1", port))
    p.wait(10)
    s.close()
    return rate


def lockstep(tree: Path) -> float:
    """One lockstep run of ``tree``'s bench_udp.py: its loop's ticks/s."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    r = subprocess.run([sys.executable, str(tree / "benchmarks" / "bench_udp.py"), "--runs", "1",
                        "--rt-seconds", "1.5", "--json"], cwd=tree, env=env,
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        raise RuntimeError(f"{tree}: {r.stderr.strip().splitlines()[-1:]}")
    return json.loads(r.stdout)["lockstep"]["median_loop_ticks_per_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", type=Path, default=None)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    new, old, floor = [], [], []
    for _ in range(a.rounds):
        new.append(lockstep(ROOT))
        if a.old is not None:
            old.append(lockstep(a.old))
        floor.append(ping_pong())

    def med(v):
        return sorted(v)[len(v) // 2]

    print(f"calibration: {calibration_ns():.1f} ns per plain-float loop iteration")
    print(f"lockstep over UDP, this tree: {med(new):.0f} ticks/s (runs "
          f"{', '.join(f'{x:.0f}' for x in new)})")
    if old:
        print(f"lockstep over UDP, {a.old}: {med(old):.0f} ticks/s (runs "
              f"{', '.join(f'{x:.0f}' for x in old)})")
    print(f"floor, raw struct UDP ping-pong between two processes: {med(floor):.0f} round trips/s")
    if old:
        print(f"ratio new / old: {med(new) / med(old):.2f}")
    print(f"ratio new / floor: {med(new) / med(floor):.3f}")


if __name__ == "__main__":
    main()
