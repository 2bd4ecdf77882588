"""Law-core and loop throughput: prints figures beside the targets (a script, not a timed test).

    .venv/bin/python benchmarks/bench_laws.py [--steps N] [--repeat R]

- us per 3-axis L1 step, per MRAC step, per off step (law.step on realistic inputs)
- us per Augmenter.step with L1 (the law plus the safety wrapper), with and without the chatter
  guard (their ratio, measured in the same run)
- in-process control ticks per second: engine.run on paper-load with L1 (plant + augmenter)

Targets: at most 5 us per law step; at least 20,000 control ticks/s in one process.
The best of ``--repeat`` runs is reported (the machine is shared; the minimum is the cost).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

from mavaug import engine
from mavaug.augmenter import Augmenter
from mavaug.config import law_for, load_scenario
from mavaug.laws import LawInput, make_law

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/support
from support.calibration import calibration_ns  # noqa: E402

LAW_TARGET_US = 5.0
TICKS_TARGET = 20_000.0


def _inputs(n: int) -> list[LawInput]:
    """Three-axis inputs that keep the estimates moving but inside their bounds."""
    out = []
    for k in range(n):
        t = k * 0.002
        w = (0.3 * math.sin(3.1 * t), 0.5 * math.sin(2.0 * t), 0.2 * math.cos(1.3 * t))
        ub = (0.4 * math.sin(2.9 * t), 0.8 * math.cos(2.0 * t), 0.1 * math.sin(1.1 * t))
        ua = (0.05 * math.sin(t), -0.1 * math.cos(t), 0.01)
        out.append(LawInput(w, ub, ua))
    return out


def _best(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_law(kind: str, vehicle, inputs, repeat: int) -> float:
    law = make_law(law_for(kind).law, vehicle)
    dt = vehicle.control_dt_s

    def run():
        law.reset()
        step = law.step
        for inp in inputs:
            step(inp, dt)

    return _best(run, repeat) / len(inputs) * 1e6


def bench_augmenter(vehicle, inputs, repeat: int, guard: bool = True) -> float:
    import dataclasses
    lf = law_for("l1")
    lf = dataclasses.replace(lf, augmenter=dataclasses.replace(lf.augmenter, chatter_guard=guard))
    dt = vehicle.control_dt_s
    samples = [(k * dt, inp.omega_rad_s, inp.u_b_nm) for k, inp in enumerate(inputs)]

    def run():
        aug = Augmenter(lf, vehicle)
        step = aug.step
        for t, w, ub in samples:
            step(t, w, ub)

    return _best(run, repeat) / len(samples) * 1e6


def bench_engine(repeat: int, record: bool) -> tuple[float, int]:
    sc = load_scenario("paper-load")
    lf = law_for("l1", sc)
    n = int(round(sc.config.duration_s * sc.vehicle.control_rate_hz))
    best = _best(lambda: engine.run(sc, lf, record=record), repeat)
    return n / best, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="law steps per timing run")
    ap.add_argument("--repeat", type=int, default=5, help="timing runs; the best is reported")
    args = ap.parse_args()

    vehicle = load_scenario("paper-load").vehicle
    inputs = _inputs(args.steps)
    print(f"calibration: {calibration_ns():.1f} ns per plain-float loop iteration")
    print(f"mavaug law benchmarks  (python {platform.python_version()}, "
          f"{platform.machine()}, best of {args.repeat})")
    print(f"{'what':44s} {'measured':>14s}   target")
    rows = [
        ("3-axis L1 step (law.step)", bench_law("l1", vehicle, inputs, args.repeat)),
        ("3-axis MRAC step (law.step)", bench_law("mrac", vehicle, inputs, args.repeat)),
        ("off step (law.step)", bench_law("off", vehicle, inputs, args.repeat)),
    ]
    for name, us in rows:
        ok = "ok" if us <= LAW_TARGET_US else "MISSED"
        print(f"{name:44s} {us:10.2f} us   <= {LAW_TARGET_US:.0f} us   {ok}")
    us = bench_augmenter(vehicle, inputs, args.repeat)
    us_off = bench_augmenter(vehicle, inputs, args.repeat, guard=False)
    print(f"{'Augmenter.step, L1 (law + safety wrapper)':44s} {us:10.2f} us   (no target)")
    print(f"{'  the same with the chatter guard off':44s} {us_off:10.2f} us   (the guard costs "
          f"{us - us_off:.2f} us, {us / us_off:.2f}x, measured in this run)")
    for record in (True, False):
        tps, n = bench_engine(max(1, args.repeat // 2), record)
        ok = "ok" if tps >= TICKS_TARGET else "MISSED"
        label = f"in-process tick, paper-load L1 (record={record})"
        print(f"{label:44s} {tps:10.0f} /s   >= {TICKS_TARGET:,.0f} /s   {ok}"
              f"   ({n} ticks in {n / tps:.2f} s)")


if __name__ == "__main__":
    main()
