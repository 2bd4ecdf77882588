"""One lockstep paper-load run of the two programs, optionally flooded with hostile datagrams.

Shared by ``benchmarks/bench_flood.py`` (the long flood, and its clean twin) and
``tests/system/test_hostile_flood.py`` (a short one); ``benchmarks/bench_signing.py`` uses
:func:`one_run` for its clean runs with and without a key. :func:`one_run` starts
``sitl-plant --lockstep --scenario paper-load`` and ``mavaug connect`` from this checkout
(two processes; the caller is the third, the flooder), sends the datagrams of
:func:`make_flood` (:mod:`support.fuzz`) to every port the two programs listen on once the run
is in progress, keeps each target socket's kernel queue below half its buffer, and collects the
exit codes, drop counters by reason, status lines and paper-load's indicators. :func:`compare`
gives the pass/fail checks of a flooded run against its clean twin (see bench_flood.py's
docstring for what they demand).
"""

from __future__ import annotations

import json
import random
import re
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from mavaug.mavlink.codec import signing
from mavaug.mavlink.links.udp import free_udp_port

from . import fuzz

from support.procenv import child_env

ROOT = Path(__file__).resolve().parents[2]  # the checkout: tests/support/flood.py
MAVAUG = [sys.executable, "-c",
          "import sys; from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()"]
PLANT = [sys.executable, "-m", "sitl_plant.cli"]
#: the plant CSV columns compared number for number
COMPARED = ("t_s", "roll_rad", "pitch_rad", "yaw_rad", "omega_roll_rad_s", "omega_pitch_rad_s",
            "omega_yaw_rad_s", "u_b_roll_nm", "u_b_pitch_nm", "u_b_yaw_nm", "u_a_roll_nm",
            "u_a_pitch_nm", "u_a_yaw_nm", "u_cmd_roll_nm", "u_cmd_pitch_nm", "u_cmd_yaw_nm",
            "u_a_valid")
PAST_US = 100_000  # the flood starts once vehicle time passed this: stamps below it are old


def _env():
    return child_env(ROOT)


def udp_sockets() -> dict:
    """local port -> (rx_queue bytes, kernel drops) of the 127.0.0.1 UDP sockets."""
    out = {}
    with open("/proc/net/udp") as fh:
        next(fh)
        for line in fh:
            f = line.split()
            host, port = f[1].split(":")
            if host != "0100007F":
                continue
            rxq = int(f[4].split(":")[1], 16)
            out[int(port, 16)] = (rxq, int(f[-1]))
    return out


def read_csv(path) -> np.ndarray:
    text = Path(path).read_text()
    lines = text.splitlines()
    if not text.endswith("\n"):
        lines = lines[:-1]
    names = lines[0].split(",")
    if len(lines) < 2:
        return np.zeros(0, dtype=[(n, float) for n in names])
    data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    return np.rec.fromarrays(data.T, names=names)


def _csv_t(path) -> float:
    try:
        with open(path) as fh:
            lines = fh.read().splitlines()
        if len(lines) < 3:
            return -1.0
        return float(lines[-2].split(",")[1])
    except (OSError, ValueError, IndexError):
        return -1.0


def tlog_frames(path) -> list:
    """The frames of a .tlog (8-byte timestamp, then one MAVLink frame, repeated)."""
    data = Path(path).read_bytes()
    out, i, n = [], 0, len(data)
    while i + 8 < n:
        j = i + 8
        m = data[j]
        if m == 0xFD:
            ln = 12 + data[j + 1] + (13 if data[j + 2] & 1 else 0)
        elif m == 0xFE:
            ln = 8 + data[j + 1]
        else:
            break
        out.append(data[j:j + ln])
        i = j + ln
    return out


def indicators(plant_csv, companion_csv, duration_s) -> dict:
    """paper-load's indicators from the plant's per-tick CSV (and sup e from mavaug's)."""
    from mavaug import engine, metrics
    from mavaug.config import law_for, load_scenario
    from mavaug.demo import rebuild_result
    sc = load_scenario("paper-load")
    run = rebuild_result(sc, "l1", plant_csv, None)
    des = engine.run(sc, law_for("off", sc), events=False)
    n = len(run.t_s)
    c = sc.config
    row = metrics.indicators(run.t_s, run.theta_rad, des.theta_rad[:n], c.disturbance_t_s,
                             min(c.window_s, run.t_s[-1] - c.disturbance_t_s))
    d = read_csv(companion_csv)
    e = np.column_stack([d["e_roll_rad_s"], d["e_pitch_rad_s"], d["e_yaw_rad_s"]])
    return {**row.as_dict(),
            "mse_vs_ref_deg2": metrics.mse_deg2(run.theta_rad, run.ref_rad[:, run.axis]),
            "energy_u_a": metrics.energy(run.t_s, run.u_a_nm[:, run.axis]),
            "sup_e_rad_s": metrics.sup_abs(d["t_s"], e, 0.5), "ticks": n}


def make_flood(flood: int, seed: int, key_path=None, recorded=None, weights=None):
    """The datagrams for each target (half each), what a reference decoder predicts for them,
    and the count per category."""
    k = signing.load_key(key_path) if key_path else None
    cats = fuzz.CATEGORIES + (fuzz.SIGNING_CATEGORIES if k else ())
    rec = recorded or {}
    per = {"companion": flood // 2, "plant": flood - flood // 2}
    datagrams, expected, categories = {}, {}, {}
    now_ts = signing.wall_timestamp()
    for tgt, n in per.items():
        h = fuzz.Hostile(tgt, seed=seed * 7 + (tgt == "plant"), past_us=PAST_US, key=k,
                         recorded=rec.get(tgt, ()))
        c = [x for x in cats if x != "replay" or rec.get(tgt)]
        b = h.batch(n, c, weights)
        datagrams[tgt] = b
        # primed like a running target: its genuine stream already heard (with a key)
        ver = signing.Verifier(k) if k else None
        genuine = {(0, *((1, 191) if tgt == "plant" else (1, 1))): now_ts} if k else {}
        expected[tgt] = fuzz.expected_drops(tgt, [d for _, d in b], ver, genuine)
        categories[tgt] = dict(Counter(cat for cat, _ in b))
    return datagrams, expected, categories


def one_run(workdir: Path, name: str, flood: int = 0, seed: int = 1, key_path=None,
            recorded=None, duration_s: float | None = None, weights=None, pace: bool = True,
            lockstep_timeout_s: float | None = None) -> dict:
    """One lockstep paper-load run, flooded with ``flood`` datagrams (0: clean).

    ``pace``: spread the flood over the run (else send it as fast as the targets' queues allow,
    from 0.1 s of vehicle time on); ``lockstep_timeout_s``: the plant's wall-clock wait for each
    tick's answer (default: the plant's own)."""
    wd = workdir / name
    wd.mkdir(parents=True, exist_ok=True)
    res = {"name": name, "flood_requested": flood}
    if flood:  # made before the run starts: during the run the flooder only sends
        datagrams, res["expected"], res["categories"] = make_flood(flood, seed, key_path,
                                                                    recorded, weights)
    comp_port, cmd_port = free_udp_port(), free_udp_port()
    pcsv, pjson, ccsv, ctlog = (wd / "plant.csv", wd / "plant.json", wd / "mavaug.csv",
                                wd / "mavaug.tlog")
    key = ["--signing-key", str(key_path)] if key_path else []
    dur = ["--duration", str(duration_s)] if duration_s else []
    if lockstep_timeout_s is not None:
        dur += ["--lockstep-timeout", str(lockstep_timeout_s)]
    perr, pout = open(wd / "plant.err", "wb"), open(wd / "plant.out", "wb")
    cerr, cout = open(wd / "mavaug.err", "wb"), open(wd / "mavaug.out", "wb")
    mav = subprocess.Popen(MAVAUG + ["connect", f"udp:127.0.0.1:{comp_port}", "--law", "l1",
                                     "--config", "paper-load", "--csv", str(ccsv), "--log",
                                     str(ctlog), "--status-period", "0.05",
                                     "--heartbeat-timeout", "60"] + key,
                           stdout=cout, stderr=cerr, env=_env(), cwd=str(ROOT))
    plant = subprocess.Popen(PLANT + ["--lockstep", "--scenario", "paper-load", "--out",
                                      f"udpout:127.0.0.1:{comp_port}", "--out",
                                      f"udp:127.0.0.1:{cmd_port}", "--wait-companion", "60",
                                      "--csv", str(pcsv), "--stats-json", str(pjson)] + dur + key,
                             stdout=pout, stderr=perr, env=_env(), cwd=str(ROOT))
    try:
        # the plant's ports: the udpout link's local port, from its start-up line
        end = time.monotonic() + 30
        plant_ports = None
        while time.monotonic() < end and plant_ports is None:
            m = re.search(r"links: udpout:127\.0\.0\.1:\d+ \(local 127\.0\.0\.1:(\d+)\)",
                          (wd / "plant.err").read_text(errors="replace"))
            if m:
                plant_ports = [int(m.group(1)), cmd_port]
            time.sleep(0.01)
        if plant_ports is None:
            raise RuntimeError("the plant did not report its links")
        res["ports"] = {"companion": [comp_port], "plant": plant_ports}
        sent = Counter()
        if flood:
            plan = []
            for tgt, b in datagrams.items():
                ports = res["ports"][tgt]
                plan += [(("127.0.0.1", ports[i % len(ports)]), d, tgt, cat)
                         for i, (cat, d) in enumerate(b)]
            random.Random(seed).shuffle(plan)
            # wait for the run to be in progress
            end = time.monotonic() + 60
            while _csv_t(pcsv) < PAST_US * 1e-6:
                if time.monotonic() > end or plant.poll() is not None:
                    raise RuntimeError("the run did not start")
                time.sleep(0.005)
            res["flood_start_vehicle_s"] = _csv_t(pcsv)
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(("127.0.0.1", 0))
            sock.setblocking(False)
            watch = set(res["ports"]["companion"] + res["ports"]["plant"])
            limit = 1 << 20  # bytes in a target's kernel queue (its buffer is 4 MB)
            kdrops0 = {p: v[1] for p, v in udp_sockets().items() if p in watch}
            kdrops = dict(kdrops0)
            t0 = time.monotonic()
            waits = 0
            # spread the flood over the run: keep the share sent just ahead of the share of
            # vehicle time flown (from the plant's CSV), ending by 85 % of the run
            t_v0 = res["flood_start_vehicle_s"]
            t_end = 0.85 * (duration_s or 20.0)
            total = len(plan)
            t_v = t_v0
            next_csv = 0.0
            for i, (addr, d, tgt, _cat) in enumerate(plan):
                if i % 64 == 0:
                    while pace:
                        now = time.monotonic()
                        if now >= next_csv:
                            t_v = max(t_v, _csv_t(pcsv))
                            next_csv = now + 0.02
                        share = min(1.0, (t_v - t_v0) / max(1e-9, t_end - t_v0) + 0.03)
                        if i <= share * total or plant.poll() is not None:
                            break
                        time.sleep(0.001)
                    while True:
                        q = udp_sockets()
                        for p in watch:
                            if p in q:
                                kdrops[p] = q[p][1]
                        if not any(q.get(p, (0, 0))[0] > limit for p in watch):
                            break
                        waits += 1
                        time.sleep(0.0002)
                    if plant.poll() is not None:
                        break
                try:
                    sock.sendto(d, addr)
                except BlockingIOError:
                    time.sleep(0.0005)
                    sock.sendto(d, addr)
                sent[tgt] += 1
            res["flood_wall_s"] = time.monotonic() - t0
            res["flood_end_vehicle_s"] = _csv_t(pcsv)
            res["flooder_waits"] = waits
            res["sent"] = dict(sent)
            res["run_in_progress_at_end"] = plant.poll() is None
            # kernel drops on the targets' sockets, up to when they close
            while plant.poll() is None:
                q = udp_sockets()
                for p in watch:
                    if p in q:
                        kdrops[p] = q[p][1]
                time.sleep(0.02)
            res["kernel_drops"] = {p: kdrops.get(p, 0) - kdrops0.get(p, 0) for p in watch}
            sock.close()
        plant.wait(300)
        res["plant_exit"] = plant.returncode
        # the companion goes stale once the plant is gone; stop it (ramps out, exits 0)
        time.sleep(0.2)
        mav.send_signal(signal.SIGINT)
        mav.wait(30)
        res["mavaug_exit"] = mav.returncode
    finally:
        for p in (plant, mav):
            if p.poll() is None:
                p.kill()
                p.wait(10)
        for fh in (perr, pout, cerr, cout):
            fh.close()
    pst = json.loads(pjson.read_text())
    mout = (wd / "mavaug.out").read_text(errors="replace")
    errs = (wd / "plant.err").read_text(errors="replace") + (wd / "mavaug.err").read_text(
        errors="replace") + mout
    res["tracebacks"] = errs.count("Traceback")
    res["plant_stats"] = {k: pst[k] for k in ("ticks", "lockstep_misses", "ua_applied_ticks",
                                               "param_sets", "param_rejected", "ticks_per_s",
                                               "wall_s")}
    res["plant_drops"] = pst["drops"]
    if "signing" in pst:
        res["plant_signing"] = pst["signing"]
    done = [ln for ln in mout.splitlines() if "mavaug: done:" in ln]
    res["mavaug_done_line"] = done[-1] if done else None
    res["mavaug_drops"] = _parse_drops(done[-1]) if done else None
    status = [ln for ln in mout.splitlines() if ln.startswith("mavaug: t=")]
    res["mavaug_last_status_line"] = status[-1] if status else None
    res["status_lines_with_drops"] = sum(1 for ln in status if "drops 0" not in ln)
    res["plant_summary_line"] = next((ln for ln in (wd / "plant.err").read_text(
        errors="replace").splitlines() if ln.startswith("sitl-plant: lockstep:")), None)
    res["indicators"] = indicators(pcsv, ccsv, duration_s)
    res["dir"] = str(wd)
    return res


def _parse_drops(line: str) -> dict:
    m = re.search(r"drops (\d+)(?: \(([^)]*)\))?", line)
    if not m:
        return {}
    out = {}
    if m.group(2):
        for part in m.group(2).split(", "):
            k, v = part.rsplit(" ", 1)
            out[k] = int(v)
    return out


def compare(clean: dict, flooded: dict) -> dict:
    """The pass/fail checks of a flooded run against its clean twin."""
    a = read_csv(Path(clean["dir"]) / "plant.csv")
    b = read_csv(Path(flooded["dir"]) / "plant.csv")
    same_csv = len(a) == len(b) and all(np.array_equal(a[c], b[c]) for c in COMPARED)
    ca = read_csv(Path(clean["dir"]) / "mavaug.csv")
    cb = read_csv(Path(flooded["dir"]) / "mavaug.csv")
    cols = [c for c in ca.dtype.names if c not in ("latency_us",)]
    same_companion = len(ca) == len(cb) and all(np.array_equal(ca[c], cb[c]) for c in cols)
    exp_p = Counter(flooded["expected"]["plant"]["drops"])
    exp_c = Counter(flooded["expected"]["companion"]["drops"])
    got_p = Counter(flooded["plant_drops"]) - Counter(clean["plant_drops"])
    got_c = Counter(flooded["mavaug_drops"]) - Counter(clean["mavaug_drops"] or {})
    checks = {
        "both exit 0": flooded["plant_exit"] == 0 and flooded["mavaug_exit"] == 0,
        "no traceback": flooded["tracebacks"] == 0 and clean["tracebacks"] == 0,
        "flood sent in full while the run was in progress":
            sum(flooded["sent"].values()) == flooded["flood_requested"]
            and flooded["run_in_progress_at_end"],
        "kernel dropped nothing": all(v == 0 for v in flooded["kernel_drops"].values()),
        "no lockstep miss": flooded["plant_stats"]["lockstep_misses"] == 0,
        "indicators equal": clean["indicators"] == flooded["indicators"],
        "plant CSV equal (u_a included)": same_csv,
        "mavaug CSV equal (all but latency)": same_companion,
        "plant drops by reason as predicted": got_p == exp_p,
        "mavaug drops by reason as predicted": got_c == exp_c,
        "PARAM_SETs refused as predicted":
            flooded["plant_stats"]["param_rejected"] - clean["plant_stats"]["param_rejected"]
            == (flooded["expected"]["plant"]["accepted"]
                if not flooded.get("plant_signing") else 0),
        "drops shown in status lines": flooded["status_lines_with_drops"] > 0,
    }
    return checks
