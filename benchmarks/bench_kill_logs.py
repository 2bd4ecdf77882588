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
"""

from __future__ import annotations

import argparse
import csv as csvmod
import json
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

PY = sys.executable
MAVAUG = [PY, "-c", "import sys; from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()"]
PLANT = [PY, "-m", "sitl_plant.cli"]
MAVLOGDUMP = str(Path(PY).parent / "mavlogdump.py")
SLACK_S = 0.005          # a frame's stamp in the two logs differs by the UDP transit, < 1 ms


def _env():
    env = dict(os.environ)
    extra = env.get("PYTHONPATH")
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + extra if extra else "")
    env["MAVLINK20"] = "1"
    return env


def free_port() -> int:
    from mavaug.mavlink.link import free_udp_port
    return free_udp_port()


# ---------------------------------------------------------------------------------------------
# readers


def walk_tlog(data: bytes):
    """(number of complete records, offset of the end of the last one) by the .tlog framing."""
    off, n, size = 0, 0, len(data)
    while off + 8 + 2 <= size:
        stx = data[off + 8]
        ln = data[off + 9]
        if stx == 0xFD:
            if off + 11 > size:
                break
            length = 8 + 10 + ln + 2 + (13 if data[off + 10] & 1 else 0)
        elif stx == 0xFE:
            length = 8 + 6 + ln + 2
        else:
            raise ValueError(f"no MAVLink magic at offset {off + 8}")
        if off + length > size:
            break
        off += length
        n += 1
    return n, off


def read_tlog(path):
    """Every message pymavlink reads from ``path``: list of (t_s, type, src, time_usec|None).

    Raises whatever pymavlink raises; BAD_DATA is returned as a type."""
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(path), dialect="common")
    out = []
    try:
        while True:
            msg = m.recv_msg()
            if msg is None:
                break
            tp = msg.get_type()
            out.append((msg._timestamp, tp, (msg.get_srcSystem(), msg.get_srcComponent()),
                        getattr(msg, "time_usec", None)))
    finally:
        m.close()
    return out


def check_tlog(path, dump: bool = True) -> dict:
    r = {"exists": Path(path).exists(), "ok": False, "records": 0, "torn_bytes": 0,
         "bad_data": 0, "error": None, "last_t": None, "msgs": []}
    if not r["exists"]:
        r["ok"] = True  # killed before it was opened: nothing to read, nothing lost
        return r
    data = Path(path).read_bytes()
    try:
        n, end = walk_tlog(data)
    except ValueError as exc:
        r["error"] = f"framing: {exc}"
        return r
    r["records"], r["torn_bytes"] = n, len(data) - end
    try:
        msgs = read_tlog(path)
    except Exception as exc:  # noqa: BLE001 - what we test is that there is none
        r["error"] = f"pymavlink: {type(exc).__name__}: {exc}"
        return r
    r["bad_data"] = sum(1 for m in msgs if m[1] == "BAD_DATA")
    good = [m for m in msgs if m[1] != "BAD_DATA"]
    r["msgs"] = good
    r["last_t"] = good[-1][0] if good else None
    ok = r["bad_data"] == 0 and len(good) == n
    if ok and dump and n:
        p = subprocess.run([PY, MAVLOGDUMP, str(path)], capture_output=True, text=True,
                           timeout=120, env=_env())
        lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
        if p.returncode != 0 or len(lines) != n:
            ok = False
            r["error"] = f"mavlogdump: rc {p.returncode}, {len(lines)} lines for {n} records: " \
                         f"{p.stderr.strip()[-200:]}"
    if not ok and r["error"] is None:
        r["error"] = f"pymavlink read {len(good)} messages, {r['bad_data']} BAD_DATA, of {n}"
    r["ok"] = ok
    return r


def check_csv(path, time_col: str) -> dict:
    """Read with the csv module: every complete line has the header's columns and numbers."""
    r = {"exists": Path(path).exists(), "ok": False, "rows": 0, "torn": 0, "error": None,
         "last_time": None}
    if not r["exists"]:
        r["ok"] = True
        return r
    text = Path(path).read_text()
    if not text:
        r["ok"] = True  # created, killed before the header (mavaug writes it at connect)
        return r
    complete = text if text.endswith("\n") else text[:text.rfind("\n") + 1]
    r["torn"] = 0 if text.endswith("\n") else 1
    rows = list(csvmod.reader(complete.splitlines()))
    if not rows:
        r["ok"] = True
        return r
    head = rows[0]
    try:
        col = head.index(time_col)
        for i, row in enumerate(rows[1:], 2):
            if len(row) != len(head):
                raise ValueError(f"line {i}: {len(row)} fields for {len(head)} columns")
            for x in row:
                float(x)
    except ValueError as exc:
        r["error"] = str(exc)
        return r
    r["rows"] = len(rows) - 1
    r["last_time"] = float(rows[-1][col]) if len(rows) > 1 else None
    r["ok"] = True
    return r


def _first_after(stamps, t_after, t_kill):
    """The first reference stamp in (t_after + slack, t_kill - slack), or None."""
    for t in stamps:
        if t > t_after + SLACK_S:
            return t if t < t_kill - SLACK_S else None
    return None


# ---------------------------------------------------------------------------------------------
# one trial


def _sizes(paths):
    out = []
    for p in paths:
        try:
            out.append(os.stat(p).st_size)
        except OSError:
            out.append(-1)
    return out


def run_trial(work: Path, victim: str, lockstep: bool, kill_at_s: float, dump: bool = True,
              after_logging: bool = False) -> dict:
    """One pair of processes, one SIGKILL of ``victim`` ("mavaug" or "plant") at ``kill_at_s``
    after its start (``after_logging``: after both its files first grew past their header);
    returns the checks and figures."""
    work.mkdir(parents=True, exist_ok=True)
    port = free_port()
    pt, pc, mt, mc = (work / "plant.tlog", work / "plant.csv", work / "mavaug.tlog",
                      work / "mavaug.csv")
    pargs = PLANT + ["--scenario", "paper-load", "--duration", "60",
                     "--out", f"udpout:127.0.0.1:{port}", "--log", str(pt), "--csv", str(pc),
                     "--quiet"]
    pargs += ["--lockstep", "--wait-companion", "30"] if lockstep else ["--realtime"]
    margs = MAVAUG + ["connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", "paper-load",
                      "--log", str(mt), "--csv", str(mc), "--quiet", "--heartbeat-timeout", "30"]
    files = {"plant": (pt, pc), "mavaug": (mt, mc)}
    outs = {}
    procs = {}
    try:
        for name, argv in (("plant", pargs), ("mavaug", margs)):
            outs[name] = open(work / f"{name}.err", "wb")
            t0 = time.time()
            procs[name] = (subprocess.Popen(argv, stdout=outs[name], stderr=subprocess.STDOUT,
                                            env=_env(), cwd=str(ROOT)), t0)
        vp, t_spawn = procs[victim]
        watch = files[victim]
        t_kill_plan = None if after_logging else t_spawn + kill_at_s
        growth = [[], []]          # times at which each file grew
        last = _sizes(watch)
        while True:
            now = time.time()
            if t_kill_plan is not None and now >= t_kill_plan:
                break
            if now > t_spawn + 60.0:
                raise RuntimeError(f"{victim} did not start logging within 60 s")
            time.sleep(0.002 if t_kill_plan is None else min(0.002, t_kill_plan - now))
            cur = _sizes(watch)
            t = time.time()
            for i in range(2):
                if cur[i] > last[i] and last[i] > 0:   # grew past its (possibly empty) start
                    growth[i].append(t)
            last = cur
            if t_kill_plan is None and growth[0] and growth[1]:
                t_kill_plan = t + kill_at_s
        early_exit = vp.poll()
        t_kill = time.time()
        vp.send_signal(signal.SIGKILL)
        vp.wait(10)
        survivor = "plant" if victim == "mavaug" else "mavaug"
        sp = procs[survivor][0]
        if sp.poll() is None:
            sp.send_signal(signal.SIGTERM)  # the same as Ctrl-C once running; silent before
        try:
            src = sp.wait(30)
        except subprocess.TimeoutExpired:
            sp.kill()
            src = "timeout"
    finally:
        for p, _ in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(10)
        for fh in outs.values():
            fh.close()

    vt, vc = files[victim]
    rt = files["plant" if victim == "mavaug" else "mavaug"][0]
    res = {"victim": victim, "mode": "lockstep" if lockstep else "realtime",
           "kill_at_s": kill_at_s, "early_exit": early_exit, "survivor_rc": src}
    tl = check_tlog(vt, dump=dump)
    cv = check_csv(vc, "time_usec" if victim == "mavaug" else "t_s")
    ref = check_tlog(rt, dump=False)
    res["tlog"] = {k: v for k, v in tl.items() if k != "msgs"}
    res["csv"] = cv
    res["ref_ok"] = ref["ok"]
    res["ok"] = bool(tl["ok"] and cv["ok"] and early_exit is None)
    if early_exit is not None:
        res["error"] = f"the victim had exited ({early_exit}) before the kill"

    # -- lost tail ----------------------------------------------------------------------------
    me = (1, 191) if victim == "mavaug" else (1, 1)
    other = (1, 1) if victim == "mavaug" else (1, 191)
    rmsgs = ref["msgs"]
    # every frame of the pair: what the victim sent and what it received (all in the reference)
    ref_stamps = [m[0] for m in rmsgs if m[2] in (me, other)]
    if tl["last_t"] is not None:
        t_after = tl["last_t"]
    else:
        # nothing on disk: the victim's log opened at its mtime (or never: nothing to lose)
        try:
            t_after = os.stat(vt).st_mtime
        except OSError:
            t_after = math.inf
    t_first_lost = _first_after(ref_stamps, t_after, t_kill)
    res["tlog_lost_s"] = 0.0 if t_first_lost is None else t_kill - t_first_lost
    res["tlog_gap_s"] = (t_kill - tl["last_t"]) if tl["last_t"] is not None else None
    # CSV: one row per tick; the reference is the frames carrying the victim's ticks
    if victim == "mavaug":
        ticks = [(m[3], m[0]) for m in rmsgs if m[1] == "SET_ACTUATOR_CONTROL_TARGET"
                 and m[2] == me]
        last_row_us = cv["last_time"]
    else:
        ticks = [(m[3], m[0]) for m in rmsgs if m[1] == "HIGHRES_IMU" and m[2] == me]
        last_row_us = None if cv["last_time"] is None else round(cv["last_time"] * 1e6)
    csv_opened = cv["exists"] and Path(vc).stat().st_size > 0
    if not csv_opened:
        # no header yet: mavaug opens its CSV when the vehicle answers; lost = rows since then
        t_csv_open = (os.stat(vc).st_mtime if cv["exists"] else math.inf)
        cand = [t for _, t in ticks if t > t_csv_open + SLACK_S]
    elif last_row_us is None:
        cand = [t for _, t in ticks]
    else:
        cand = [t for us, t in ticks if us is not None and us > last_row_us]
    cand = [t for t in cand if t < t_kill - SLACK_S]
    res["csv_lost_s"] = (t_kill - cand[0]) if cand else 0.0
    res["flush_gaps_s"] = [b - a for g in growth for a, b in zip(g, g[1:])]
    return res


# ---------------------------------------------------------------------------------------------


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
