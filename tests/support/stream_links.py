"""One real-time load run of ``sitl-plant`` and ``mavaug connect`` over a transport (UDP, a
TCP connection, a pseudo-terminal paced to a baud), and the indicators of the run.

Used by tests/system/test_stream_links.py (one short run per transport) and
benchmarks/bench_stream_links.py (longer runs, the byte rates and the indicator differences).

The scenario: zero reference, 0.5 kg on arm 3 at ``load_at_s``, the indicators (reaction time,
maximum and average error against the undisturbed response, :func:`mavaug.metrics.indicators`)
over ``window_s`` after it, from the vehicle's per-tick CSV; the energy of u_a over the window.
"""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from support.procenv import child_env

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
MAVAUG = [PY, "-c", "import sys; from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()"]
PLANT = [PY, "-m", "sitl_plant.cli"]
VEHICLE_TOML = ROOT / "configs" / "vehicle.toml"


def _env():
    return child_env(ROOT)


def free_tcp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
    finally:
        s.close()


def free_udp_port() -> int:
    from mavaug.mavlink.links import udp
    return udp.free_udp_port()


def scenario(path: Path, duration_s: float, load_at_s: float) -> Path:
    path.write_text(f'[scenario]\nname = "stream-load"\nvehicle = "{VEHICLE_TOML.as_posix()}"\n'
                    f"duration_s = {duration_s}\n[[events]]\nt_s = {load_at_s}\n"
                    'kind = "load"\narm = 3\nmass_kg = 0.5\n')
    return path


def _wait_text(path: Path, pattern: str, deadline_s: float, proc) -> re.Match:
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        m = re.search(pattern, path.read_text(errors="replace")) if path.exists() else None
        if m:
            return m
        if proc.poll() is not None:
            break
        time.sleep(0.02)
    raise AssertionError(f"no {pattern!r} in {path} within {deadline_s} s:\n"
                         + (path.read_text(errors="replace") if path.exists() else ""))


def one_run(wd: Path, transport: str, duration_s: float = 3.0, load_at_s: float = 1.5,
            baud: int = 921600, deadline_s: float = 60.0, tlog: bool = False,
            lockstep: bool = False) -> dict:
    """Run the pair over ``transport`` (``udp``, ``tcp`` or ``pty``), in real time or in
    lockstep (the vehicle waits up to 30 s for each answer: no miss on a loaded machine);
    returns the figures."""
    wd.mkdir(parents=True, exist_ok=True)
    sc = scenario(wd / "scenario.toml", duration_s, load_at_s)
    if transport == "udp":
        port = free_udp_port()
        plant_url, comp_url = f"udpout:127.0.0.1:{port}", f"udp:127.0.0.1:{port}"
    elif transport == "tcp":
        port = free_tcp_port()
        plant_url, comp_url = f"tcpin:127.0.0.1:{port}", f"tcp:127.0.0.1:{port}"
    elif transport == "pty":
        plant_url, comp_url = f"pty:{baud}", None
    else:
        raise ValueError(transport)
    files = {k: open(wd / f"{k}", "wb") for k in ("plant.out", "plant.err", "mavaug.out",
                                                  "mavaug.err")}
    extra = ["--log", str(wd / "plant.tlog")] if tlog else []
    mode = ["--lockstep", "--lockstep-timeout", "30"] if lockstep else ["--realtime"]
    plant = subprocess.Popen(PLANT + [*mode, "--scenario", str(sc), "--out", plant_url,
                                      "--csv", str(wd / "plant.csv"), "--wait-companion", "60",
                                      *extra],
                             stdout=files["plant.out"], stderr=files["plant.err"], env=_env(),
                             cwd=str(ROOT))
    mav = None
    try:
        if comp_url is None:
            m = _wait_text(wd / "plant.err", r"connect with (serial:\S+)", deadline_s, plant)
            comp_url = m.group(1)
        extra = ["--log", str(wd / "mavaug.tlog")] if tlog else []
        mav = subprocess.Popen(MAVAUG + ["connect", comp_url, "--law", "l1", "--config", str(sc),
                                         "--csv", str(wd / "mavaug.csv"), "--status-period",
                                         # a lockstep run is over in a few tenths of a second
                                         # (the vehicle then ends it): status lines that often
                                         "0.05" if lockstep else "0.5",
                                         "--heartbeat-timeout", str(deadline_s), *extra],
                               stdout=files["mavaug.out"], stderr=files["mavaug.err"],
                               env=_env(), cwd=str(ROOT))
        plant_rc = plant.wait(deadline_s + duration_s)
        try:    # it ends by itself on the vehicle's end of run; a SIGINT sent at once could
            mav_rc = mav.wait(1.0)    # come first, and its ramp-out, with no tick, is stale
        except subprocess.TimeoutExpired:
            mav.send_signal(signal.SIGINT)
            mav_rc = mav.wait(deadline_s)
    finally:
        for p in (plant, mav):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(10)
        for f in files.values():
            f.close()
    res = {"transport": transport, "plant_rc": plant_rc, "mavaug_rc": mav_rc,
           "mavaug_out": (wd / "mavaug.out").read_text(errors="replace"),
           "mavaug_err": (wd / "mavaug.err").read_text(errors="replace"),
           "plant_err": (wd / "plant.err").read_text(errors="replace"), "dir": str(wd)}
    res.update(indicators(wd / "plant.csv", sc, load_at_s, duration_s - load_at_s))
    res["link_rates"] = link_rates(res["mavaug_out"])
    res["summary"] = next((ln for ln in res["plant_err"].splitlines()
                           if ln.startswith(("sitl-plant: realtime:",
                                             "sitl-plant: lockstep:"))), "")
    return res


def indicators(plant_csv: Path, sc_path: Path, t0_s: float, window_s: float) -> dict:
    """The load's indicators from the vehicle's tick CSV, and the share of ticks flown with u_a."""
    from mavaug import engine, metrics
    from mavaug.config import law_for, load_scenario
    from mavaug.demo import rebuild_result
    sc = load_scenario(str(sc_path))
    run = rebuild_result(sc, "l1", plant_csv, None)
    des = engine.run(sc, law_for("off", sc), events=False)
    n = min(len(run.t_s), len(des.theta_rad))
    row = metrics.indicators(run.t_s[:n], run.theta_rad[:n], des.theta_rad[:n], t0_s,
                             min(window_s, run.t_s[n - 1] - t0_s))
    m = (run.t_s >= t0_s) & (run.t_s <= t0_s + window_s)
    pl = np.genfromtxt(plant_csv, delimiter=",", names=True)
    applied = pl["u_a_valid"]
    return {**row.as_dict(), "ticks": int(len(run.t_s)),
            "energy_u_a": metrics.energy(run.t_s[m], run.u_a_nm[m, run.axis]),
            "ua_applied_share": float(np.mean(applied > 0.5))}


def engine_indicators(sc_path: Path, t0_s: float, window_s: float) -> dict:
    """The same indicators of the in-process engine's run (no wire), which lockstep over UDP
    matches to float32 rounding (tests/system/test_mavlink_lockstep.py)."""
    from mavaug import engine, metrics
    from mavaug.config import law_for, load_scenario
    sc = load_scenario(str(sc_path))
    run = engine.run(sc, law_for("l1", sc))
    des = engine.run(sc, law_for("off", sc), events=False)
    row = metrics.indicators(run.t_s, run.theta_rad, des.theta_rad, t0_s, window_s)
    m = (run.t_s >= t0_s) & (run.t_s <= t0_s + window_s)
    return {**row.as_dict(), "ticks": int(len(run.t_s)),
            "energy_u_a": metrics.energy(run.t_s[m], run.u_a_nm[m, run.axis])}


def link_rates(mavaug_out: str) -> list:
    """The status lines' (rx, tx, capacity) kB/s of a stream link (capacity None on TCP)."""
    out = []
    for m in re.finditer(r"link rx ([\d.]+) kB/s tx ([\d.]+) kB/s(?: of ([\d.]+) kB/s)?",
                         mavaug_out):
        out.append((float(m.group(1)), float(m.group(2)),
                    float(m.group(3)) if m.group(3) else None))
    return out


def differences(run: dict, ref: dict) -> dict:
    """Relative differences of the indicators, run against ref."""
    keys = ("reaction_s", "max_error_deg", "avg_error_deg", "energy_u_a")
    return {k: (run[k] - ref[k]) / ref[k] if ref[k] else float("inf") for k in keys}
