"""Lockstep over UDP against an older source tree and against the transport floor, in one run.

    python benchmarks/bench_lockstep.py [--old DIR] [--rounds 3]

Each round runs, alternating so that the machine's drift hits both alike:

- this tree's lockstep loop (``bench_udp.py``'s: ``sitl-plant --lockstep`` as a subprocess,
  the companion runtime in-process, paper-load, 10,000 ticks at 500 Hz), in ticks/s;
- the same loop from ``--old DIR`` (a checkout of an older commit, e.g. made with
  ``git worktree add /tmp/old_main <commit>``), run from that tree's own bench_udp.py;
- the floor: a raw ping-pong between two processes over UDP on 127.0.0.1, a 64-byte
  ``struct``-packed datagram each way per round trip (what one lockstep tick needs at least);
- with ``--cpu``, the CPU time per tick of each of the two processes (user + system, from
  getrusage), for this tree and the old one: the plant's process less its start-up (a one-tick
  run of the same command, measured alike), the companion's over its ``run`` only. CPU time
  depends less on the machine's load than ticks/s do (a tick waits for the other process, and,
  on a busy machine, for the cores).

- with ``--path``, the critical path of a tick, for this tree and the old one: the plant's
  time from the return of the ``recvfrom`` that brought the echo to the ``sendto`` of the next
  tick, and the companion's from the tick's ``recvfrom`` to its answer's ``sendto`` (a timing
  wrapper around ``UdpLink``'s receive and send methods in both processes, which adds its own
  small cost; the first 10 % of the ticks left out), as p10 / p50 / p90 / mean, and what is
  left of the tick's wall time: the two transits with their wake-ups. Whatever either process
  does after its send overlaps with the other's work; whatever it does between receiving and
  sending is on the path.

Printed: the calibration figure, the medians, and the ratios new / old and new / floor (and
with ``--cpu`` the CPU us/tick of both processes and their ratio new / old; with ``--path``
the critical path's parts).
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


CPU_RUN = r"""
import json, os, resource, subprocess, sys, tempfile
from mavaug.companion import Companion
from mavaug.config import law_for, load_scenario
from mavaug.mavlink.links.udp import UdpLink

def plant(port, extra, stats):
    return subprocess.Popen([sys.executable, "-m", "sitl_plant.cli", "--scenario", "paper-load",
                             "--lockstep", "--out", f"udpout:127.0.0.1:{port}", "--quiet",
                             "--stats-json", stats] + extra,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

def cpu(ru):
    return ru.ru_utime + ru.ru_stime

with tempfile.TemporaryDirectory() as d:
    stats = os.path.join(d, "plant.json")
    c0 = cpu(resource.getrusage(resource.RUSAGE_CHILDREN))
    plant(9, ["--duration", "0.002", "--wait-companion", "0"], stats).wait(120)
    c1 = cpu(resource.getrusage(resource.RUSAGE_CHILDREN))
    sc = load_scenario("paper-load")
    link = UdpLink("udp:127.0.0.1:0")
    proc = plant(link.local_address[1], ["--wait-companion", "30"], stats)
    comp = Companion(link, law_for("l1", sc), sc.vehicle, quiet=True, out=lambda s: None)
    comp.connect(30.0)
    r0 = cpu(resource.getrusage(resource.RUSAGE_SELF))
    comp.run(until=lambda: proc.poll() is not None)
    r1 = cpu(resource.getrusage(resource.RUSAGE_SELF))
    comp.close()
    proc.wait(60)
    c2 = cpu(resource.getrusage(resource.RUSAGE_CHILDREN))
    ticks = json.load(open(stats))["ticks"]
print(json.dumps({"plant_us": 1e6 * ((c2 - c1) - (c1 - c0)) / ticks,
                  "companion_us": 1e6 * (r1 - r0) / ticks, "ticks": ticks}))
"""


PATH_PATCH = r"""
import atexit, json, os, time
from mavaug.mavlink.links import udp
_ns, EV = time.monotonic_ns, []
_ap = EV.append
def _wrap_recv(f):
    def g(self, *a):
        r = f(self, *a)
        if r is not None:
            _ap((0, _ns()))
        return r
    return g
def _sendto(self, data, addr, _f=udp.UdpLink.sendto):
    _ap((1, _ns()))
    return _f(self, data, addr)
udp.UdpLink.recv, udp.UdpLink.sendto = _wrap_recv(udp.UdpLink.recv), _sendto
if hasattr(udp.UdpLink, "recv_polling"):
    udp.UdpLink.recv_polling = _wrap_recv(udp.UdpLink.recv_polling)
atexit.register(lambda: json.dump(EV, open(os.environ["PATH_EVENTS"], "w")))
"""
PATH_PLANT = PATH_PATCH + r"""
import sys
from sitl_plant.cli import main
sys.argv = ["sitl-plant"] + sys.argv[1:]
main()
"""
PATH_RUN = PATH_PATCH + r"""
import json, os, subprocess, sys
from mavaug.companion import Companion
from mavaug.config import law_for, load_scenario
from mavaug.mavlink.links.udp import UdpLink
d = sys.argv[1]
sc = load_scenario("paper-load")
link = UdpLink("udp:127.0.0.1:0")
env = dict(os.environ, PATH_EVENTS=os.path.join(d, "plant.json"))
proc = subprocess.Popen([sys.executable, "-c", sys.argv[2], "--scenario", "paper-load",
                         "--lockstep", "--out", f"udpout:127.0.0.1:{link.local_address[1]}",
                         "--wait-companion", "30", "--quiet", "--stats-json",
                         os.path.join(d, "stats.json")], env=env,
                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
comp = Companion(link, law_for("l1", sc), sc.vehicle, quiet=True, out=lambda s: None)
comp.connect(30.0)
comp.run(until=lambda: proc.poll() is not None)
comp.close()
proc.wait(60)
"""


def _recv_to_send_us(events: list) -> list:
    """us from each receive to the send right after it (no other event between), sorted."""
    d = [(t1 - t0) / 1000.0 for (k0, t0), (k1, t1) in zip(events, events[1:])
         if k0 == 0 and k1 == 1]
    return sorted(d[len(d) // 10:])


def critical_path(tree: Path) -> dict:
    """The parts of a lockstep tick's critical path with ``tree``'s code (module docstring)."""
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, PYTHONPATH=str(tree), PATH_EVENTS=os.path.join(d, "comp.json"))
        r = subprocess.run([sys.executable, "-c", PATH_RUN, d, PATH_PLANT], cwd=tree, env=env,
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            raise RuntimeError(f"{tree}: {r.stderr.strip().splitlines()[-1:]}")
        out = {"tick_us": 1e6 / json.loads(Path(d, "stats.json").read_text())["ticks_per_s"]}
        for who in ("plant", "comp"):
            v = _recv_to_send_us(json.loads(Path(d, f"{who}.json").read_text()))
            out[who] = {"p10": v[len(v) // 10], "p50": v[len(v) // 2],
                        "p90": v[9 * len(v) // 10], "mean": sum(v) / len(v)}
        return out


def cpu_per_tick(tree: Path) -> dict:
    """CPU us per lockstep tick of the plant's and the companion's processes, ``tree``'s code."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    r = subprocess.run([sys.executable, "-c", CPU_RUN], cwd=tree, env=env, capture_output=True,
                       text=True, timeout=600)
    if r.returncode != 0:
        raise RuntimeError(f"{tree}: {r.stderr.strip().splitlines()[-1:]}")
    return json.loads(r.stdout)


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
    ap.add_argument("--cpu", action="store_true", help="also CPU us/tick of both processes")
    ap.add_argument("--path", action="store_true", help="also the critical path of a tick")
    a = ap.parse_args()
    new, old, floor, cpu_new, cpu_old, path_new, path_old = [], [], [], [], [], [], []
    for _ in range(a.rounds):
        new.append(lockstep(ROOT))
        if a.old is not None:
            old.append(lockstep(a.old))
        floor.append(ping_pong())
        if a.cpu:
            cpu_new.append(cpu_per_tick(ROOT))
            if a.old is not None:
                cpu_old.append(cpu_per_tick(a.old))
        if a.path:
            path_new.append(critical_path(ROOT))
            if a.old is not None:
                path_old.append(critical_path(a.old))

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
    for label, runs in (("this tree", cpu_new), (str(a.old), cpu_old)):
        if runs:
            p, c = med([r["plant_us"] for r in runs]), med([r["companion_us"] for r in runs])
            print(f"CPU per tick, {label}: plant {p:.1f} us, companion {c:.1f} us, "
                  f"both {p + c:.1f} us (median of {len(runs)})")
    for label, runs in (("this tree", path_new), (str(a.old), path_old)):
        if runs:
            tick = med([r["tick_us"] for r in runs])
            parts = []
            for who, name in (("plant", "plant echo-in -> tick-out"),
                              ("comp", "companion tick-in -> answer-out")):
                p = {k: med([r[who][k] for r in runs]) for k in ("p10", "p50", "p90", "mean")}
                parts.append(p["mean"])
                print(f"critical path, {label}: {name}: p10 {p['p10']:.1f} p50 {p['p50']:.1f} "
                      f"p90 {p['p90']:.1f} mean {p['mean']:.1f} us")
            print(f"critical path, {label}: tick {tick:.1f} us = plant {parts[0]:.1f} + "
                  f"companion {parts[1]:.1f} + transits and wake-ups "
                  f"{tick - parts[0] - parts[1]:.1f} us (median of {len(runs)})")
    if cpu_new and cpu_old:
        both = [r["plant_us"] + r["companion_us"] for r in cpu_new]
        both_old = [r["plant_us"] + r["companion_us"] for r in cpu_old]
        print(f"ratio of CPU per tick, old / new: {med(both_old) / med(both):.2f}")


if __name__ == "__main__":
    main()
