"""Monte Carlo of random faults, as a campaign: the baseline alone against the adaptive laws.

Runs ``--episodes`` episodes of the campaign spec ``--spec`` (default ``campaign-load``: thrust
losses, load steps, sensor noise, an extra input delay switched on mid-run, inertia and motor-lag
mismatch, each episode drawn from its own generator of ``--seed``; docs/CAMPAIGNS.md) on an
embedded Dask cluster of ``--workers`` processes, into a temporary folder (or ``--out``). Every
law flies the same episodes; every tick of every run is checked (projection bounds, u_a limit,
finiteness). Prints the campaign's summary (loss of control with its Wilson interval, the flags,
the indicators against the desired response, each adaptive law paired with off), the pass
criteria of :func:`mavaug.campaign.report.criteria` and the run's cost. Exit status 1 if a
criterion fails.

Usage::

    .venv/bin/python benchmarks/bench_monte_carlo.py [--spec campaign-load] [--episodes 1000]
        [--seed 0] [--workers 2] [--laws off,l1,mrac] [--core batch] [--out DIR] [--json FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

from mavaug.campaign import report
from mavaug.campaign.rows import CORES
from mavaug.campaign.runner import run_campaign
from mavaug.campaign.spec import load_spec
from mavaug.laws import OFF_LAW, law_names


def _spec(a):
    spec = load_spec(a.spec).with_episodes(a.episodes)
    c = dataclasses.replace(spec.campaign, seed=a.seed)
    if a.laws:
        c = dataclasses.replace(c, laws=tuple([OFF_LAW] + [k for k in a.laws.split(",")
                                                           if k and k != OFF_LAW]))
    return dataclasses.replace(spec, campaign=c)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="campaign-load", help="a campaign spec (name or path)")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--laws", default="",
                    help="comma-separated law kinds; 'off' is always flown (default: the spec's)")
    ap.add_argument("--core", choices=CORES, default="batch")
    ap.add_argument("--out", metavar="DIR", help="keep the campaign here (default: a temporary "
                    "folder, removed)")
    ap.add_argument("--json", metavar="FILE", help="also write the summary as JSON")
    a = ap.parse_args(argv)
    if a.episodes < 1:
        ap.error("--episodes must be at least 1")
    bad = [k for k in a.laws.split(",") if k and k not in law_names()]
    if bad:
        ap.error(f"unknown law(s) {bad}; allowed: {', '.join(law_names())}")
    spec = _spec(a)
    with tempfile.TemporaryDirectory(prefix="bench-mc-") as tmp:
        out = Path(a.out) if a.out else Path(tmp) / "campaign"
        cost = run_campaign(spec, out, workers=a.workers, core=a.core,
                            info=lambda s: print(s, file=sys.stderr))
        cols, _ = report.load(out)
    s = report.summarise(cols, list(spec.laws))
    print(f"Monte Carlo: campaign {spec.campaign.name} ({spec.path}), seed {a.seed}, "
          f"{spec.campaign.duration_s:g} s episodes, core {a.core}")
    print(report.format_summary(s))
    print()
    ok = True
    for text, holds in report.criteria(s):
        ok &= holds
        print(f"  {'PASS' if holds else 'FAIL'}  {text}")
    runs = a.episodes * len(spec.laws)
    print()
    print(f"run time {cost.wall_s:.1f} s wall for {a.episodes} episodes x {len(spec.laws)} laws "
          f"= {runs} runs on {cost.workers} worker(s) (cluster start {cost.startup_s:.1f} s); "
          f"{cost.cpu_s:.1f} CPU-s, {cost.cpu_s / runs * 1e3:.2f} CPU-ms per run")
    print(f"command: .venv/bin/python benchmarks/bench_monte_carlo.py --spec {a.spec} "
          f"--episodes {a.episodes} --seed {a.seed} --workers {a.workers} "
          f"--laws {','.join(spec.laws)} --core {a.core}")
    if a.json:
        Path(a.json).write_text(json.dumps(s, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
