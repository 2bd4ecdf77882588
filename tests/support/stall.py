"""A companion stopped (SIGSTOP, SIGCONT) or killed mid-flight, and the steps of the applied u_a
at the vehicle's motors: shared by ``benchmarks/bench_stall.py`` (every case, with figures) and
``tests/system/test_stall.py`` (a short one). See the benchmark's docstring for the measure.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from mavaug.mavlink.links.udp import free_udp_port

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
MAVAUG = [PY, "-c", "import sys; from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()"]
PLANT = [PY, "-m", "sitl_plant.cli"]
LIMIT_NM = 2.0


def _last_t(path: Path) -> float:
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - 4096))
            lines = fh.read().decode(errors="replace").splitlines()
    except FileNotFoundError:
        return 0.0
    for ln in reversed(lines[1:-1]):
        try:
            return float(ln.split(",")[1])
        except (ValueError, IndexError):
            continue
    return 0.0


def trial(mode: str, action: str, stop_s: float, work: Path, scenario: str = "paper-load",
          event_at_s: float = 9.0, after_s: float = 3.0) -> dict:
    """One run; ``action`` is "stop" (SIGSTOP for ``stop_s``, then SIGCONT) or "kill", at
    ``event_at_s`` of vehicle time (the load must be held by then); measured from 0.5 s before
    it to ``after_s`` after it."""
    port = free_udp_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    csv = work / "plant.csv"
    plant = subprocess.Popen(PLANT + [f"--{mode}", "--scenario", scenario, "--duration",
                                      "3600", "--out", f"udpout:127.0.0.1:{port}",
                                      "--wait-companion", "60", "--csv", str(csv), "--quiet"],
                             env=env, stderr=subprocess.DEVNULL)
    comp_csv = work / "mavaug.csv"
    comp = subprocess.Popen(MAVAUG + ["connect", f"udp:127.0.0.1:{port}", "--law", "l1",
                                      "--config", scenario, "--quiet", "--csv", str(comp_csv)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        end = time.monotonic() + 120
        while _last_t(csv) < event_at_s and time.monotonic() < end:
            time.sleep(0.02)
        if action == "kill":
            comp.send_signal(signal.SIGKILL)
        else:
            comp.send_signal(signal.SIGSTOP)
            time.sleep(stop_s)
            comp.send_signal(signal.SIGCONT)
        t_event = _last_t(csv)
        end = time.monotonic() + 120
        while _last_t(csv) < t_event + after_s and time.monotonic() < end:
            time.sleep(0.02)
    finally:
        comp.send_signal(signal.SIGCONT)
        comp.send_signal(signal.SIGINT)
        try:
            comp.wait(30)
        except subprocess.TimeoutExpired:
            comp.kill()
        plant.send_signal(signal.SIGINT)
        plant.wait(30)
    d = _read(csv)
    c = _read(comp_csv)
    # what the companion asked for each tick (its last answer to that tick)
    asked = dict(zip(np.round(c["time_usec"]).astype(np.int64).tolist(), c["u_a_pitch_nm"]))
    w = d["t_s"] >= event_at_s - 0.5
    # the tick whose answer the vehicle flew: in real time the newest answer within its timeout,
    # which may be an earlier tick's (u_a_echo_s), in lockstep always this tick's
    echo_us = np.round(d["u_a_echo_s"][w] * 1e6).astype(np.int64)
    ua, valid = d["u_a_pitch_nm"][w], d["u_a_valid"][w] == 1
    want = np.array([asked.get(int(t), np.nan) for t in echo_us])
    as_asked = valid & (np.abs(ua - want) <= 1e-5)   # float32 on the wire
    steps = np.abs(np.diff(ua))
    trans = ~(as_asked[1:] & as_asked[:-1])
    k = int(np.argmax(np.where(trans, steps, -1.0)))
    law = float(np.max(np.where(~trans, steps, 0.0)))
    return {"max_step_pct": 100 * steps[k] / LIMIT_NM, "at_s": float(d["t_s"][w][k + 1]),
            "law_step_pct": 100 * law / LIMIT_NM, "transition_steps": int(trans.sum()),
            "held_nm": float(d["u_a_pitch_nm"][d["t_s"] < event_at_s][-1]),
            "invalid_ticks": int(np.sum(~valid))}


def _read(path: Path) -> dict:
    rows = path.read_text().splitlines()
    names = rows[0].split(",")
    return dict(zip(names, np.array([[float(x) for x in r.split(",")] for r in rows[1:-1]]).T))
