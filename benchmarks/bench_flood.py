"""Flood both programs with hostile datagrams during a lockstep paper-load run.

    python benchmarks/bench_flood.py [--datagrams 200000] [--signing] [--seed 1] [--json]

One clean run, then one flooded run, each ``sitl-plant --lockstep --scenario paper-load`` against
``mavaug connect`` (two processes; this script is the third, the flooder). Once the run is in
progress (the plant's CSV shows vehicle time >= 0.1 s) the flooder sends ``--datagrams``
datagrams, shuffled, to every port the two programs listen on: the companion's bound port, the
plant's link towards the companion (its ephemeral local port) and a bound command port of the
plant. The categories are those of ``tests/support/fuzz.py`` (random bytes, truncated, bad CRC,
CRC-valid with wrong lengths / unknown ids / unknown incompat flags, valid messages from sources
that are not allowed, valid messages with NaN / inf / out-of-range fields or old time stamps,
and values the consumer must refuse); with ``--signing`` both programs run with a key and the
flood adds unsigned, MAVLink 1, wrong-key, forged far-future, forged-stream and replayed frames
(genuine frames recorded in the clean run's .tlog).

The flooder keeps each target socket's kernel queue below half its buffer (it reads
``/proc/net/udp``), so every datagram reaches the program's decoder; the kernel's own drop count
per socket is printed and must be 0.

Pass (all printed): both processes exit 0, no traceback in either's output, the flood finished
while the run was in progress, lockstep misses 0, the paper-load indicators of the flooded run
equal the clean run's, and so does every number in the plant's per-tick CSV (attitude, u_b, u_a,
u_cmd: nothing from a bad frame reached u_a); every drop is counted by reason, exactly as a
reference decoder predicts from the datagrams sent, and the counts appear in mavaug's status
lines, its final line, and the plant's summary and stats.

The run and the checks are ``tests/support/flood.py`` (``one_run``, ``compare``), shared with
``tests/system/test_hostile_flood.py``; this script adds the long flood and the report.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # the helpers shared with the tests: tests/support/

from support.flood import compare, one_run, tlog_frames  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--datagrams", type=int, default=200_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--signing", action="store_true", help="both programs with a key")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--keep", help="keep the run directories here")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="mavaug-flood-") as tmp:
        wd = Path(a.keep or tmp)
        wd.mkdir(parents=True, exist_ok=True)
        key_path = None
        if a.signing:
            key_path = wd / "flood.key"
            key_path.write_bytes(os.urandom(32))
        log = (lambda s: None) if a.json else (lambda s: print(s, flush=True))
        log(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
        log("clean run ...")
        clean = one_run(wd, "clean", 0, a.seed, key_path)
        recorded = None
        if a.signing:
            frames = tlog_frames(Path(clean["dir"]) / "mavaug.tlog")
            signed = [f for f in frames if f[0] == 0xFD and f[2] & 1]
            recorded = {"plant": [f for f in signed if (f[5], f[6]) == (1, 191)][:5000],
                        "companion": [f for f in signed if (f[5], f[6]) == (1, 1)][:5000]}
        log(f"flooded run ({a.datagrams} datagrams) ...")
        flooded = one_run(wd, "flooded", a.datagrams, a.seed, key_path, recorded)
        checks = compare(clean, flooded)
    res = {"clean": clean, "flooded": flooded, "checks": checks, "pass": all(checks.values())}
    if a.json:
        print(json.dumps(res, indent=2, default=str))
        return 0 if res["pass"] else 1
    f = flooded
    print(f"\nflood: {sum(f['sent'].values())} datagrams in {f['flood_wall_s']:.2f} s wall "
          f"({sum(f['sent'].values()) / f['flood_wall_s']:.0f}/s), vehicle time "
          f"{f['flood_start_vehicle_s']:.2f} -> {f['flood_end_vehicle_s']:.2f} s of 20 s; "
          f"to mavaug {f['sent'].get('companion', 0)} (port {f['ports']['companion']}), to the "
          f"plant {f['sent'].get('plant', 0)} (ports {f['ports']['plant']}); kernel drops "
          f"{f['kernel_drops']}; signing {'on' if a.signing else 'off'}")
    for tgt in ("companion", "plant"):
        print(f"  categories sent to {tgt}: " + ", ".join(
            f"{k} {v}" for k, v in sorted(f["categories"][tgt].items())))
    for tgt, got in (("mavaug", f["mavaug_drops"]), ("plant", f["plant_drops"])):
        exp = f["expected"]["companion" if tgt == "mavaug" else "plant"]
        print(f"  {tgt} drops by reason (counted / predicted):")
        for r in sorted(set(got) | set(exp["drops"])):
            print(f"    {r:22s} {got.get(r, 0):8d} / {exp['drops'].get(r, 0):8d}")
        if not a.signing:
            print(f"    {'decoded, then refused':22s} {exp['accepted']:8d} (PARAM_SET out of "
                  "range / engage param1 not 0 or 1)")
    print(f"  plant: param_rejected {f['plant_stats']['param_rejected']}, lockstep misses "
          f"{f['plant_stats']['lockstep_misses']}, {f['plant_stats']['ticks']} ticks in "
          f"{f['plant_stats']['wall_s']:.2f} s ({f['plant_stats']['ticks_per_s']:.0f} ticks/s; "
          f"clean {clean['plant_stats']['ticks_per_s']:.0f})")
    if a.signing:
        print(f"  signing streams: plant {f['plant_signing']['streams']}, evicted "
              f"{f['plant_signing']['streams_evicted']}")
    print(f"  mavaug last status line: {f['mavaug_last_status_line']}")
    print(f"  mavaug final line: {f['mavaug_done_line']}")
    print(f"  plant summary: {f['plant_summary_line']}")
    print("\nindicators        clean              flooded")
    for k in clean["indicators"]:
        print(f"  {k:16s} {clean['indicators'][k]!r:18} {flooded['indicators'][k]!r}")
    print("\nchecks:")
    for k, v in checks.items():
        print(f"  [{'PASS' if v else 'FAIL'}] {k}")
    print("\nPASS" if res["pass"] else "\nFAIL")
    return 0 if res["pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
