"""Logs survive SIGKILL: kill mavaug (and sitl-plant) at random moments, then
read what they left.

    python benchmarks/bench_kill_logs.py [--kills 50] [--plant-kills 50] [--seed 0] [--json]
                                         [--keep DIR]

Each trial is a fresh pair of processes over UDP loopback, ``sitl-plant --scenario paper-load``
(real time or lockstep, drawn at random) and ``mavaug connect --law l1``, both writing a .tlog and
a CSV. The victim (mavaug for ``--kills``, the plant for ``--plant-kills``) gets SIGKILL at a
moment drawn uniformly over its first ``--window`` seconds (start-up included); the survivor is
then stopped with SIGTERM (handled as Ctrl-C), which flushes its logs. Then, for the victim's files:

- the .tlog is read with ``pymavlink.mavutil.mavlink_connection`` (and ``mavlogdump.py``): no
  exception, no BAD_DATA, and as many messages as the file holds complete records (counted by
  walking the framing); bytes after the last complete record are "torn" (counted);
- the CSV is read with the ``csv`` module: every line that ends in ``\\n`` has the header's
  column count and parses as numbers; a last line without ``\\n`` is "torn" (counted);
- the lost tail: the survivor's .tlog holds every frame the victim sent or received (the same
  bytes, stamped within a millisecond), so the first record the victim had produced but not
  flushed is the first such frame after the victim's last record on disk; lost = kill time -
  its time stamp (0 if there is none). For the CSV the reference is the frames carrying the
  victim's ticks (its SET_ACTUATOR_CONTROL_TARGET answers / the plant's HIGHRES_IMU).
  Wall clock (``time.time``, the clock of the .tlog stamps) throughout. Also printed: kill time -
  last record on disk (the plain gap), and the flush interval seen from outside (the victim's
  file sizes sampled every ~2 ms until the kill).

Pass: every file OK, max lost <= 1 s.

A trial and its readers are ``tests/support/kill_logs.py`` (``run_trial``), shared with
``tests/system/test_logs_survive.py``; this script draws the kills and sums them up.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # the helpers shared with the tests: tests/support/

from support.kill_logs import run_trial  # noqa: E402


def _pct(xs, q):
    if not xs:
        return float("nan")
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q / 100.0 * (len(xs) - 1))))]


def _why(r) -> str:
    return r.get("error") or r["tlog"]["error"] or r["csv"]["error"] or "?"


def summarise(results) -> dict:
    lost = [max(r["tlog_lost_s"], r["csv_lost_s"]) for r in results]
    gaps = [r["tlog_gap_s"] for r in results if r["tlog_gap_s"] is not None]
    flush = [g for r in results for g in r["flush_gaps_s"]]
    n_files = sum(int(r["tlog"]["exists"]) + int(r["csv"]["exists"]) for r in results)
    bad = [r for r in results if not r["ok"]]
    return {
        "kills": len(results),
        "by_victim": {v: sum(1 for r in results if r["victim"] == v) for v in ("mavaug", "plant")},
        "by_mode": {m: sum(1 for r in results if r["mode"] == m) for m in ("realtime", "lockstep")},
        "files": n_files,
        "files_ok": n_files - sum(int(not r["tlog"]["ok"]) + int(not r["csv"]["ok"])
                                  for r in results),
        "trials_failed": len(bad),
        "killed_before_tlog_opened": sum(1 for r in results if not r["tlog"]["exists"]),
        "tlog_records_total": sum(r["tlog"]["records"] for r in results),
        "csv_rows_total": sum(r["csv"]["rows"] for r in results),
        "torn_tlog_tails": sum(1 for r in results if r["tlog"]["torn_bytes"]),
        "torn_csv_rows": sum(r["csv"]["torn"] for r in results),
        "lost_max_s": max(lost) if lost else float("nan"),
        "lost_median_s": _pct(lost, 50),
        "lost_p95_s": _pct(lost, 95),
        "tlog_lost_max_s": max(r["tlog_lost_s"] for r in results),
        "csv_lost_max_s": max(r["csv_lost_s"] for r in results),
        "gap_kill_to_last_record_max_s": max(gaps) if gaps else float("nan"),
        "gap_kill_to_last_record_median_s": _pct(gaps, 50),
        "flush_interval_p50_s": _pct(flush, 50),
        "flush_interval_p99_s": _pct(flush, 99),
        "flush_interval_max_s": max(flush) if flush else float("nan"),
        "errors": [(r["victim"], r["mode"], r["kill_at_s"], _why(r)) for r in bad],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--kills", type=int, default=50, help="SIGKILLs of mavaug")
    ap.add_argument("--plant-kills", type=int, default=50, help="SIGKILLs of sitl-plant")
    ap.add_argument("--window", type=float, default=3.5,
                    help="kill moment uniform in [0.05, WINDOW] s after the victim's start")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-dump", action="store_true", help="skip mavlogdump.py (faster)")
    ap.add_argument("--keep", help="keep the trials' files in this directory")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rng = random.Random(a.seed)
    base = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="bench_kill_logs_"))
    plan = ["mavaug"] * a.kills + ["plant"] * a.plant_kills
    rng.shuffle(plan)
    results = []
    t0 = time.monotonic()
    for i, victim in enumerate(plan):
        lockstep = rng.random() < 0.5
        at = rng.uniform(0.05, a.window)
        r = run_trial(base / f"trial{i:03d}", victim, lockstep, at, dump=not a.no_dump)
        results.append(r)
        if not a.json:
            print(f"{i + 1:3d}/{len(plan)} kill {victim:6s} {r['mode']:8s} at {at:5.2f} s: "
                  f"{'OK ' if r['ok'] else 'BAD'} tlog {r['tlog']['records']:6d} rec "
                  f"(torn {r['tlog']['torn_bytes']} B) csv {r['csv']['rows']:5d} rows "
                  f"(torn {r['csv']['torn']}) lost tlog {r['tlog_lost_s']:.3f} s csv "
                  f"{r['csv_lost_s']:.3f} s" + (f"  {_why(r)}" if not r["ok"] else ""), flush=True)
    s = summarise(results)
    s["wall_s"] = time.monotonic() - t0
    if not a.keep:
        shutil.rmtree(base, ignore_errors=True)
    if a.json:
        print(json.dumps(s, indent=1))
    else:
        print(f"\nkills {s['kills']} (mavaug {s['by_victim']['mavaug']}, plant "
              f"{s['by_victim']['plant']}; realtime {s['by_mode']['realtime']}, lockstep "
              f"{s['by_mode']['lockstep']}) in {s['wall_s']:.0f} s")
        print(f"files OK {s['files_ok']}/{s['files']} ({s['killed_before_tlog_opened']} kills came "
              f"before the .tlog was opened); {s['tlog_records_total']} tlog records and "
              f"{s['csv_rows_total']} CSV rows read; torn tails: tlog {s['torn_tlog_tails']}, "
              f"CSV {s['torn_csv_rows']}")
        print(f"lost (oldest unflushed record at the kill): max {s['lost_max_s']:.3f} s, median "
              f"{s['lost_median_s']:.3f} s, p95 {s['lost_p95_s']:.3f} s (tlog max "
              f"{s['tlog_lost_max_s']:.3f}, CSV max {s['csv_lost_max_s']:.3f})")
        print(f"kill - last record on disk: max {s['gap_kill_to_last_record_max_s']:.3f} s, "
              f"median {s['gap_kill_to_last_record_median_s']:.3f} s")
        print(f"flush interval seen from outside: p50 {s['flush_interval_p50_s']:.3f} s, p99 "
              f"{s['flush_interval_p99_s']:.3f} s, max {s['flush_interval_max_s']:.3f} s")
        for e in s["errors"]:
            print("  failed:", e)
    passed = s["trials_failed"] == 0 and s["lost_max_s"] <= 1.0
    if not a.json:
        print("PASS" if passed else "FAIL")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
