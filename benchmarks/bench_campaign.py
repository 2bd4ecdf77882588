"""Campaign cores side by side: today's engine (mavaug.engine.run per run, the scalar core)
against the batch core (mavaug/campaign/batch.py), on the same episodes in one run.

Both fly every law of the spec on the same drawn episodes and check every run with the same
mavaug.campaign.checks.check_run; the rows they give must agree (printed). Time per episode (all
laws) of each, their ratio, and the same-run calibration figure. The batch core's one-time cost
in a process (loading the compiled loop from numba's cache, or compiling it) is measured apart,
on a warm-up batch, and not counted in its per-episode time. The cores alternate in rounds so a
load change on the machine hits both.

Usage::

    .venv/bin/python benchmarks/bench_campaign.py [--spec campaign-load] [--episodes 24]
                                                  [--batch 24] [--rounds 2] [--duration 8]
                                                  [--mode attitude] [--baseline geometric]

``--mode attitude`` flies the spec's vehicle in 3-DOF (the batch core's kernel3.py): the
episodes' vehicles are the base vehicle with ``mode = "attitude"``; the desired responses the
rows compare against stay the test-bed's (the same for both cores). ``--baseline`` replaces the
vehicle's baseline kind (``geometric``: 3-DOF only).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/support
from support.calibration import calibration_ns  # noqa: E402

from mavaug.campaign import batch  # noqa: E402
from mavaug.campaign.episodes import context  # noqa: E402
from mavaug.campaign.rows import batch_rows  # noqa: E402
from mavaug.campaign.spec import load_spec  # noqa: E402


def _same(a: list[dict], b: list[dict]) -> float:
    """The largest difference between two row lists' numbers (run time left out)."""
    worst = 0.0
    for ra, rb in zip(a, b):
        assert (ra["episode"], ra["law"]) == (rb["episode"], rb["law"])
        for k, v in ra.items():
            if k == "run_s" or isinstance(v, str):
                continue
            w = rb[k]
            if isinstance(v, float) and (math.isnan(v) or math.isinf(v)):
                worst = max(worst, 0.0 if (v == w or (math.isnan(v) and math.isnan(w)))
                            else math.inf)
            else:
                worst = max(worst, abs(float(v) - float(w)))
    return worst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="campaign-load")
    ap.add_argument("--episodes", type=int, default=24, help="episodes per core per round")
    ap.add_argument("--batch", type=int, default=24, help="episodes per batch-core call")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--duration", type=float, default=None, help="episode length, s")
    ap.add_argument("--mode", choices=("pitch", "attitude"), default=None,
                    help="fly the vehicle in this mode (default: the spec's)")
    ap.add_argument("--baseline", choices=("pid", "pd", "geometric"), default=None,
                    help="fly the vehicle with this baseline kind (default: its file's)")
    a = ap.parse_args(argv)
    spec = load_spec(a.spec)
    if a.duration:
        spec = dataclasses.replace(spec, campaign=dataclasses.replace(
            spec.campaign, duration_s=a.duration))
    if a.mode or a.baseline:
        ctx = context(spec)       # the one the rows use (cached per spec)
        v = ctx.base.vehicle
        v = dataclasses.replace(v, mode=a.mode or v.mode, baseline=dataclasses.replace(
            v.baseline, kind=a.baseline or v.baseline.kind))
        ctx.base = dataclasses.replace(ctx.base, vehicle=v)
        print(f"vehicle mode: {v.mode}, baseline {v.baseline.kind}; the batch core's fallback: "
              f"{[batch.scalar_reason(lf, ctx.base.vehicle) for lf in ctx.law_files.values()]}")
    n = a.episodes
    print(f"spec {spec.campaign.name} ({spec.path}): episodes of {spec.campaign.duration_s:g} s, "
          f"laws {', '.join(spec.laws)}; {n} episodes per core per round, {a.rounds} rounds")
    print(f"calibration: {calibration_ns():.1f} ns per plain-float loop iteration")
    t0 = time.perf_counter()
    batch_rows(spec, 10_000_000, 10_000_001, core="batch")   # warm-up: load or compile
    print(f"batch core one-time cost in this process: {time.perf_counter() - t0:.2f} s "
          "(numba cache load or compile, the first batch)")
    tot = {"scalar": 0.0, "batch": 0.0}
    worst = 0.0
    for r in range(a.rounds):
        lo = r * n
        t0 = time.perf_counter()
        slow = batch_rows(spec, lo, lo + n, core="scalar")
        ts = time.perf_counter() - t0
        t0 = time.perf_counter()
        fast = []
        for b in range(lo, lo + n, a.batch):
            fast += batch_rows(spec, b, min(lo + n, b + a.batch), core="batch")
        tb = time.perf_counter() - t0
        worst = max(worst, _same(slow, fast))
        tot["scalar"] += ts
        tot["batch"] += tb
        print(f"  round {r}: scalar {ts / n * 1e3:8.1f} ms/episode, batch {tb / n * 1e3:7.2f} "
              f"ms/episode, ratio {ts / tb:6.1f}")
    ms = {k: v / (n * a.rounds) * 1e3 for k, v in tot.items()}
    print(f"per episode ({len(spec.laws)} laws, checks included): today's engine "
          f"{ms['scalar']:.1f} ms, batch core {ms['batch']:.2f} ms: ratio "
          f"{ms['scalar'] / ms['batch']:.1f} (target 20)")
    print(f"largest difference between the two cores' rows: {worst:.3g}")
    print(f"calibration: {calibration_ns():.1f} ns per plain-float loop iteration")
    return 0 if worst <= 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main())
