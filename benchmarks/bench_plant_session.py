"""The vehicle side of the lockstep loop, one source tree against another in the same run.

    python benchmarks/bench_plant_session.py [--tree NAME=DIR ...] [--runs 3] [--json]

``--tree old=DIR`` adds another checkout (e.g. a git worktree of an earlier commit) to measure
beside this one ("new"); it may be repeated. Runs of the trees alternate, so all see the same
machine load.

1. ``calibration``: a plain-float loop of 1,000,000 iterations, in ns per iteration, before and
   after the runs (the CPU is shared: compare trees within one run, or by ticks/s x calib).
2. ``free``: :class:`sitl_plant.endpoint.PlantEndpoint` with no link and no companion, lockstep,
   10,000 ticks of paper-load, in a subprocess of each tree: the per-tick cost of the session and
   the runner (sense, encode the tick's datagram, advance) without any I/O. Ticks/s.
3. ``udp``: ``python -m sitl_plant.cli --lockstep`` of each tree (a subprocess, PYTHONPATH and
   working directory the tree) against this tree's :class:`mavaug.companion.Companion` in this
   process, paper-load 20 s at 500 Hz = 10,000 ticks, L1 engaged. Ticks/s is the plant's own
   count (``--stats-json``), from its first to its last tick.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # tests/support

from support.calibration import CALIB_N  # noqa: E402
from support.calibration import calibration_ns as _calibration_ns  # noqa: E402

FREE_RUN = """
import json, time
from mavaug.config import load_scenario
from sitl_plant.endpoint import PlantEndpoint
from sitl_plant.session import EndpointConfig
from sitl_plant.sim import Plant
plant = Plant(load_scenario("paper-load").vehicle)
n = {ticks}
ep = PlantEndpoint(plant, [], EndpointConfig(lockstep=True, duration_s=n * plant.dt_s),
                   log=lambda s: None)
st = ep.run()
print(json.dumps({{"ticks": st.ticks, "ticks_per_s": st.ticks / st.wall_s}}))
"""


def calibration_ns() -> float:
    """The same-run calibration figure (tests/support/calibration.py), by the wall clock."""
    return _calibration_ns(CALIB_N)


def _env(tree: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    return env


def free_run(tree: Path, ticks: int = 10_000) -> float:
    out = subprocess.run([sys.executable, "-c", FREE_RUN.format(ticks=ticks)], cwd=tree,
                         env=_env(tree), capture_output=True, text=True, check=True, timeout=300)
    return json.loads(out.stdout)["ticks_per_s"]


def udp_run(tree: Path, tmp: Path) -> dict:
    from mavaug.companion import Companion
    from mavaug.config import law_for, load_scenario
    from mavaug.mavlink.links.udp import UdpLink
    sc = load_scenario("paper-load")
    link = UdpLink("udp:127.0.0.1:0")
    stats = tmp / "plant.json"
    proc = subprocess.Popen([sys.executable, "-m", "sitl_plant.cli", "--scenario", "paper-load",
                             "--lockstep", "--out", f"udpout:127.0.0.1:{link.local_address[1]}",
                             "--wait-companion", "30", "--quiet", "--stats-json", str(stats)],
                            cwd=tree, env=_env(tree), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    comp = Companion(link, law_for("l1", sc), sc.vehicle, quiet=True, out=lambda s: None)
    try:
        comp.connect(30.0)
        comp.run(until=lambda: proc.poll() is not None)
    finally:
        comp.close()
    _, err = proc.communicate(timeout=60)
    if proc.returncode != 0:
        raise RuntimeError(f"{tree}: sitl-plant exited {proc.returncode}: {err.decode()}")
    ps = json.loads(stats.read_text())
    return {"ticks": ps["ticks"], "ticks_per_s": ps["ticks_per_s"],
            "lockstep_misses": ps["lockstep_misses"]}


def _median(xs):
    xs = sorted(xs)
    return xs[len(xs) // 2]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", action="append", default=[], metavar="NAME=DIR",
                    help="another source tree to measure beside this one (repeatable)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    trees = {}
    for spec in a.tree:
        name, _, d = spec.partition("=")
        trees[name] = Path(d).resolve()
    trees["new"] = ROOT
    res = {"cpus": os.cpu_count(), "load_avg_start": os.getloadavg()[0],
           "calibration_ns_start": calibration_ns(), "trees": {k: str(v) for k, v in trees.items()},
           "free": {k: [] for k in trees}, "udp": {k: [] for k in trees}}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(a.runs):
            for name, tree in trees.items():
                res["free"][name].append(free_run(tree))
                res["udp"][name].append(udp_run(tree, Path(d)))
    res["calibration_ns_end"] = calibration_ns()
    res["load_avg_end"] = os.getloadavg()[0]
    for kind in ("free", "udp"):
        res[f"{kind}_median_ticks_per_s"] = {
            k: _median([r if kind == "free" else r["ticks_per_s"] for r in v])
            for k, v in res[kind].items()}
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print(f"machine: {res['cpus']} CPUs, load average {res['load_avg_start']:.2f} -> "
          f"{res['load_avg_end']:.2f}; calibration {res['calibration_ns_start']:.1f} -> "
          f"{res['calibration_ns_end']:.1f} ns per plain-float iteration ({CALIB_N:,})")
    for name, tree in trees.items():
        free = res["free"][name]
        udp = [r["ticks_per_s"] for r in res["udp"][name]]
        misses = sum(r["lockstep_misses"] for r in res["udp"][name])
        print(f"{name:>4} ({tree}):")
        print(f"  free run, no I/O:    median {_median(free):7.0f} ticks/s  runs "
              + " ".join(f"{x:.0f}" for x in free))
        print(f"  UDP lockstep + L1:   median {_median(udp):7.0f} ticks/s  runs "
              + " ".join(f"{x:.0f}" for x in udp) + f"  (lockstep misses {misses})")


if __name__ == "__main__":
    main()
