"""Monte Carlo of random faults: baseline alone against L1 and MRAC.

Draws ``--episodes`` episodes from ``numpy.random.default_rng(--seed)`` (thrust losses on random
pitch motors, load steps on random arms, sensor noise, an extra input delay; each event at a random
time, so in a random order; see :mod:`mavaug.montecarlo` for the ranges and definitions), flies each
with every law on the same faults, checks every sample (projection bounds, u_a limit, finiteness),
and prints the invariants, the loss-of-control shares and the distribution of the average error,
adaptive against off, with its run time. Exit status 1 if a criterion fails.

Usage::

    .venv/bin/python benchmarks/bench_monte_carlo.py [--episodes 1000] [--seed 0] [--workers 2]
                                                     [--laws off,l1,mrac] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from mavaug import montecarlo as mc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=mc.default_workers())
    ap.add_argument("--laws", default=",".join(mc.LAWS),
                    help="comma-separated law kinds; 'off' is always flown (default off,l1,mrac)")
    ap.add_argument("--json", metavar="FILE", help="also write the summary as JSON")
    a = ap.parse_args(argv)
    if a.episodes < 1:
        ap.error("--episodes must be at least 1")
    laws = ["off"] + [k for k in a.laws.split(",") if k and k != "off"]
    bad = [k for k in laws if k not in mc.LAWS]
    if bad:
        ap.error(f"unknown law(s) {bad}; allowed: {', '.join(mc.LAWS)}")

    done = [0]
    t0 = time.perf_counter()
    step = max(1, a.episodes // 10)

    def progress(n):
        done[0] += n
        if done[0] % step == 0 or done[0] == a.episodes:
            print(f"  {done[0]}/{a.episodes} episodes, {time.perf_counter() - t0:.1f} s",
                  file=sys.stderr, flush=True)

    res = mc.run_monte_carlo(a.episodes, a.seed, laws=laws, workers=a.workers, progress=progress)
    s = mc.summarise(res)
    print(mc.format_summary(s, res.spec))
    print()
    ok = True
    for text, holds in mc.criteria(s):
        ok &= holds
        print(f"  {'PASS' if holds else 'FAIL'}  {text}")
    runs = a.episodes * len(laws)
    ticks = sum(r["samples"] for r in s["laws"].values())
    print()
    print(f"run time {res.wall_s:.1f} s for {a.episodes} episodes x {len(laws)} laws = {runs} runs "
          f"({ticks} ticks) on {res.workers} worker(s): {res.wall_s / runs * 1e3:.1f} ms per run, "
          f"{ticks / res.wall_s / 1e3:.1f} k ticks/s")
    print(f"command: .venv/bin/python benchmarks/bench_monte_carlo.py --episodes {a.episodes} "
          f"--seed {a.seed} --workers {a.workers} --laws {','.join(laws)}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(s, fh, indent=2)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
