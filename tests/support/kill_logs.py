"""One SIGKILL trial of the two programs' logs, and the readers that check what a kill left.

Shared by ``benchmarks/bench_kill_logs.py`` (the 100-kill run, whose docstring says what a trial
checks and what passes) and ``tests/system/test_logs_survive.py``. :func:`run_trial` starts a
fresh ``sitl-plant --scenario paper-load`` / ``mavaug connect --law l1`` pair from this checkout
over UDP loopback, both writing a .tlog and a CSV, kills one of them, stops the other, and
returns the checks and figures: :func:`check_tlog` (the framing walk of :func:`walk_tlog`,
pymavlink's reader :func:`read_tlog`, and ``mavlogdump.py``), :func:`check_csv` (the ``csv``
module), and how much of the victim's tail was lost.
"""

from __future__ import annotations

import csv as csvmod
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

from support.procenv import child_env

ROOT = Path(__file__).resolve().parents[2]  # the checkout: tests/support/kill_logs.py

PY = sys.executable
MAVAUG = [PY, "-c", "import sys; from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()"]
PLANT = [PY, "-m", "sitl_plant.cli"]
MAVLOGDUMP = str(Path(PY).parent / "mavlogdump.py")
SLACK_S = 0.005          # a frame's stamp in the two logs differs by the UDP transit, < 1 ms


def _env():
    return child_env(ROOT, MAVLINK20="1")


def free_port() -> int:
    from mavaug.mavlink.links.udp import free_udp_port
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
              after_logging: bool = False, after_flushes: int = 1, lost: bool = True) -> dict:
    """One pair of processes, one SIGKILL of ``victim`` ("mavaug" or "plant") at ``kill_at_s``
    after its start (``after_logging``: after both its files grew past their header
    ``after_flushes`` times, seen from outside); returns the checks and figures. ``lost``:
    also read the survivor's .tlog (pymavlink, 1-2 s for a few 10 000 records) for how much of
    the victim's tail was lost (``tlog_lost_s``, ``csv_lost_s``, ``ref_ok``)."""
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
                raise RuntimeError(f"{victim}'s logs did not grow {after_flushes} times within "
                                   f"60 s (they grew {len(growth[0])} and {len(growth[1])} times)")
            time.sleep(0.002 if t_kill_plan is None else min(0.002, t_kill_plan - now))
            cur = _sizes(watch)
            t = time.time()
            for i in range(2):
                if cur[i] > last[i] and last[i] > 0:   # grew past its (possibly empty) start
                    growth[i].append(t)
            last = cur
            if t_kill_plan is None and min(len(growth[0]), len(growth[1])) >= after_flushes:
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
    res["tlog"] = {k: v for k, v in tl.items() if k != "msgs"}
    res["csv"] = cv
    res["ok"] = bool(tl["ok"] and cv["ok"] and early_exit is None)
    if early_exit is not None:
        res["error"] = f"the victim had exited ({early_exit}) before the kill"
    res["tlog_gap_s"] = (t_kill - tl["last_t"]) if tl["last_t"] is not None else None
    res["flush_gaps_s"] = [b - a for g in growth for a, b in zip(g, g[1:])]
    if lost:
        ref = check_tlog(rt, dump=False)
        res["ref_ok"] = ref["ok"]
        res.update(_lost_tail(ref["msgs"], tl, cv, victim, vt, vc, t_kill))
    return res


def _lost_tail(rmsgs, tl, cv, victim, vt, vc, t_kill) -> dict:
    """How old the oldest record and row the kill lost are, s, against the survivor's
    .tlog ``rmsgs`` (:func:`read_tlog`'s tuples)."""
    res = {}

    # -- lost tail ----------------------------------------------------------------------------
    me = (1, 191) if victim == "mavaug" else (1, 1)
    other = (1, 1) if victim == "mavaug" else (1, 191)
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
    return res
