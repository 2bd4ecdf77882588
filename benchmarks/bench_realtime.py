"""Real-time figures at 500 Hz over UDP: the timing claims the system tests no longer assert.

    python benchmarks/bench_realtime.py [--only stale,answering,fallback,can] [--seconds 10]
                                        [--episodes 5] [--json]

``sitl-plant --realtime`` and ``mavaug connect`` as separate processes on 127.0.0.1, the vehicle of
configs/vehicle.toml holding 0.5 kg on arm 3 from 0.3 s (u_a ~ -1.37 N m). What a loaded machine
changes is printed here, with the target each figure had as a test assertion; the tests keep
the behaviour (tests/system/test_hostile_stale.py, test_mavlink_connect.py,
test_mavlink_fallback.py, tests/integration/test_can_adapter.py).

1. stale: the plant is frozen (SIGSTOP) for 0.35 s, ``--episodes`` times. From mavaug's .tlog
   (wall stamps): the answer to the last tick before the freeze (target < 2 ms after it came in),
   stale detected = the first fade output (target <= 15 ms: 2.5 input periods plus the burst
   allowance, at most 5 periods, mavaug/companion/timing.py; docs/MAVLINK.md, Hostile input), u_a
   exactly 0 (target <= 200 ms after the last input), and the fade's steps.
2. answering: ``--seconds`` of steady flight. mavaug's status-line rates (target > 400 Hz) and
   receive-to-send latency; from the plant's CSV the share of ticks flown with a u_a (target
   >= 90 % of the ticks mavaug answered) and with the answer to that very tick; mavaug's stale
   episodes (stalls of the plant >= stale_s = 5 ms; the tests allowed 3 per run); the plant's
   overruns. Then SIGINT: the wall time to mavaug's exit, and whether the ramp-out finished
   (u_a and gain 0) inside its ramp_s + 1 s wall deadline.
3. fallback: SIGKILL mavaug, start a new one. The wall time until it answers; over the 1 s
   after it is back, the share of ticks answered in that very tick (target > 90 %) and of ticks
   flown without a u_a (target < 2 %). (The plant's 20 ms u_a timeout is vehicle time: a test.)
4. can: PythonCanDriver on a virtual bus: receive(0.0004 s) (target < 0.1 s), receive(0.05 s)
   (target 0.04 to 0.5 s), a dronecan node's spin(0.05 s) (target < 1 s), and the stock driver's
   receive(0.0004), which waits 0.4 s (clash 2 of mavaug/can/adapter.py).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # tests/support

from mavaug.mavlink import codec  # noqa: E402
from mavaug.mavlink.links.udp import free_udp_port  # noqa: E402
from support.tlog_read import tlog_records  # noqa: E402
from support.procenv import child_env  # noqa: E402

PY = sys.executable
MAVAUG = [PY, "-c", "import sys; from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()"]
PLANT = [PY, "-m", "sitl_plant.cli"]
LIMIT_NM = 2.0     # pitch torque limit, configs/vehicle.toml
DT = 0.002         # 500 Hz


def _env():
    return child_env(ROOT)


class _Proc:
    def __init__(self, argv, work: Path, name: str):
        self.out_path, self.err_path = work / f"{name}.out", work / f"{name}.err"
        self._o, self._e = open(self.out_path, "wb"), open(self.err_path, "wb")
        self.p = subprocess.Popen(argv, stdout=self._o, stderr=self._e, env=_env(), cwd=str(ROOT))

    @property
    def out(self) -> str:
        return self.out_path.read_text(errors="replace")

    @property
    def err(self) -> str:
        return self.err_path.read_text(errors="replace")

    def stop(self, sig=signal.SIGINT, timeout=60.0):
        t0 = time.monotonic()
        if self.p.poll() is None:
            self.p.send_signal(sig)
        try:
            rc = self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            rc = self.p.wait(10)
        self._o.close()
        self._e.close()
        return rc, time.monotonic() - t0


def _scenario(work: Path) -> Path:
    p = work / "load.toml"
    veh = (ROOT / "configs" / "vehicle.toml").as_posix()
    p.write_text(f'[scenario]\nname = "load"\nvehicle = "{veh}"\nduration_s = 3600.0\n'
                 '[[events]]\nt_s = 0.3\nkind = "load"\narm = 3\nmass_kg = 0.5\n')
    return p


def _read_csv(path):
    text = Path(path).read_text()
    lines = text.splitlines()
    if not text.endswith("\n"):
        lines = lines[:-1]
    names = lines[0].split(",")
    data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]]).reshape(-1, len(names))
    return np.rec.fromarrays(data.T, names=names)


def _csv_last(path):
    """The last complete row of a CSV being written (dict), or {}."""
    try:
        with open(path, "rb") as fh:
            head = fh.readline().decode().rstrip("\n").split(",")
            size = fh.seek(0, 2)
            fh.seek(max(0, size - 8192))
            lines = fh.read().split(b"\n")[:-1]
    except (FileNotFoundError, UnicodeDecodeError):
        return {}
    for ln in reversed(lines):
        v = ln.decode(errors="replace").split(",")
        if len(v) == len(head):
            try:
                return dict(zip(head, map(float, v)))
            except ValueError:
                return {}
    return {}


def _wait(pred, timeout_s=60.0, what="condition"):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(0.02)
    raise RuntimeError(f"timed out after {timeout_s} s waiting for {what}")


def _pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q / 100.0 * (len(xs) - 1))))] if xs else float("nan")


# ---------------------------------------------------------------------------------------------


def stale(work: Path, episodes: int) -> dict:
    work.mkdir(parents=True, exist_ok=True)
    port, scen = free_udp_port(), _scenario(work)
    csv, tlog = work / "mavaug.csv", work / "mavaug.tlog"
    plant = _Proc(PLANT + ["--realtime", "--scenario", str(scen), "--out",
                           f"udpout:127.0.0.1:{port}"], work, "plant")
    m = _Proc(MAVAUG + ["connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", str(scen),
                        "--csv", str(csv), "--log", str(tlog), "--quiet"], work, "mavaug")
    try:
        for k in range(episodes):
            t_at = 1.5 + 1.2 * k
            _wait(lambda t_at=t_at: _csv_last(csv).get("t_s", 0) > t_at, 60, f"t > {t_at}")
            plant.p.send_signal(signal.SIGSTOP)
            time.sleep(0.35)
            plant.p.send_signal(signal.SIGCONT)
        t_end = 1.5 + 1.2 * episodes
        _wait(lambda: _csv_last(csv).get("t_s", 0) > t_end, 60, f"t > {t_end}")
    finally:
        plant.stop()
        m.stop()
    recs = tlog_records(tlog)
    rx = [(t, s) for t, s in recs if type(s) is codec.Imu and (s.sysid, s.compid) == codec.PLANT]
    tx = [(t, s) for t, s in recs if type(s) is codec.SetActuatorTarget]
    t_rx = np.array([t for t, _ in rx])
    rows = []
    for g in np.flatnonzero(np.diff(t_rx) > 0.2):
        t_last, last = rx[g]
        t_back = rx[g + 1][0]
        echo = [(t, s) for t, s in tx if t_last <= t < t_back and s.time_usec == last.time_usec]
        if len(echo) < 2:
            continue
        answer, fade = echo[0], echo[1:]
        u = np.array([answer[1].torque_norm[1]] + [s.torque_norm[1] for _, s in fade]) * LIMIT_NM
        zero = np.flatnonzero(u == 0.0)
        steps = np.abs(np.diff(u[:zero[0] + 1])) if len(zero) else np.abs(np.diff(u))
        rows.append({"answer_ms": (answer[0] - t_last) * 1e3,
                     "detect_ms": (fade[0][0] - t_last) * 1e3,
                     "zero_ms": (fade[zero[0] - 1][0] - t_last) * 1e3 if len(zero) else None,
                     "u0_nm": float(u[0]), "steps": int(len(steps)),
                     "largest_step_pct": float(steps.max() / LIMIT_NM * 100) if len(steps) else 0})
    return {"episodes": rows}


def answering(work: Path, seconds: float) -> dict:
    work.mkdir(parents=True, exist_ok=True)
    port, scen = free_udp_port(), _scenario(work)
    csv, pcsv, pjson = work / "mavaug.csv", work / "plant.csv", work / "plant.json"
    plant = _Proc(PLANT + ["--realtime", "--scenario", str(scen), "--out",
                           f"udpout:127.0.0.1:{port}", "--csv", str(pcsv), "--stats-json",
                           str(pjson)], work, "plant")
    m = _Proc(MAVAUG + ["connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", str(scen),
                        "--csv", str(csv)], work, "mavaug")
    try:
        _wait(lambda: _csv_last(csv).get("gain", 0) == 1.0, 60, "mavaug engaged")
        time.sleep(seconds)
        rc, stop_s = m.stop()
    finally:
        m.stop()
        plant.stop()
    out = m.out
    rates = [float(x) for x in re.findall(r"rate\s+([\d.]+) Hz", out)][1:-1]  # whole windows
    done = re.search(r"done: (\d+) ticks in ([\d.]+) s, latency p50 (\d+) us p99 (\d+) us", out)
    d, p = _read_csv(csv), _read_csv(pcsv)
    ps = json.loads(pjson.read_text())
    live = (p["t_s"] >= d["t_s"][0]) & (p["t_s"] <= d["t_s"][-1])
    fresh = live & (p["u_a_valid"] == 1) & (np.abs(p["u_a_echo_s"] - p["t_s"]) < 1e-9)
    ramp_s = 0.5
    return {"status_rates_hz": rates, "latency_p50_us": float(done.group(3)) if done else None,
            "latency_p99_us": float(done.group(4)) if done else None,
            "ticks_answered": len(d), "plant_ticks_while_answering": int(live.sum()),
            "share_flown_with_u_a": float(p["u_a_valid"][live].sum() / max(1, len(d))),
            "share_answered_in_that_tick": float(fresh.sum() / max(1, live.sum())),
            "stale_episodes": int(d["stale_events"][-1]),
            "stale_episodes_per_min": float(d["stale_events"][-1]
                                            / max(1e-9, (d["t_s"][-1] - d["t_s"][0]) / 60)),
            "plant_overruns": ps["overruns"], "plant_ua_timeouts": ps["ua_timeout_ticks"],
            "stop_exit_rc": rc, "stop_to_exit_s": stop_s,
            "ramp_out_finished": bool(d["u_a_pitch_nm"][-1] == 0.0 and d["gain"][-1] == 0.0),
            "ramp_out_deadline_s": ramp_s + 1.0}


def fallback(work: Path) -> dict:
    work.mkdir(parents=True, exist_ok=True)
    port, scen = free_udp_port(), _scenario(work)
    c1, c2, pcsv = work / "first.csv", work / "second.csv", work / "plant.csv"
    plant = _Proc(PLANT + ["--realtime", "--scenario", str(scen), "--out",
                           f"udpout:127.0.0.1:{port}", "--csv", str(pcsv)], work, "plant")
    margs = ["connect", f"udp:127.0.0.1:{port}", "--law", "l1", "--config", str(scen), "--quiet"]
    first = _Proc(MAVAUG + margs + ["--csv", str(c1)], work, "first")
    second = None
    try:
        _wait(lambda: _csv_last(c1).get("t_s", 0) > 2.5, 60, "the first companion")
        first.stop(signal.SIGKILL)
        t_restart = time.monotonic()
        second = _Proc(MAVAUG + margs + ["--csv", str(c2)], work, "second")
        _wait(lambda: c2.exists() and _csv_last(c2), 60, "the second companion to answer")
        back_wall_s = time.monotonic() - t_restart
        _wait(lambda: _csv_last(c2).get("gain", 0) == 1.0, 60, "the second companion's ramp-in")
        time.sleep(1.0)
    finally:
        plant.stop()
        if second is not None:
            second.stop(signal.SIGTERM)
    p, d2 = _read_csv(pcsv), _read_csv(c2)
    k_back = int(np.flatnonzero((p["u_a_valid"] == 1) & (p["t_s"] >= d2["t_s"][0]))[0])
    w = slice(k_back, k_back + int(1.0 / DT))
    fresh = np.abs(p["u_a_echo_s"][w] - p["t_s"][w]) < 1e-6
    return {"restart_to_first_answer_wall_s": back_wall_s,
            "after_back_share_answered_in_that_tick": float(fresh.mean()),
            "after_back_share_without_u_a": float((p["u_a_valid"][w] == 0).mean())}


def can_waits() -> dict:
    import uuid

    import dronecan
    from dronecan.driver.python_can import PythonCAN

    from mavaug.can.adapter import PythonCanDriver, make_node

    def timed(f):
        t0 = time.monotonic()
        f()
        return time.monotonic() - t0

    res = {}
    drv = PythonCanDriver(f"virtual:b-{uuid.uuid4().hex[:8]}")
    try:
        res["ours_receive_0.0004_s"] = timed(lambda: drv.receive(0.0004))
        res["ours_receive_0.05_s"] = timed(lambda: drv.receive(0.05))
    finally:
        drv.close()
    ch = f"b-{uuid.uuid4().hex[:8]}"
    tx, rx = make_node(f"virtual:{ch}", node_id=42), make_node(f"virtual:{ch}")
    try:
        tx.broadcast(dronecan.uavcan.equipment.esc.RawCommand(cmd=[1, 2, 3, 4]))
        res["ours_node_spin_0.05_s"] = timed(lambda: rx.spin(0.05))
    finally:
        tx.close()
        rx.close()
    stock = PythonCAN(f"b-{uuid.uuid4().hex[:8]}", bustype="virtual", bitrate=1_000_000)
    try:
        res["stock_receive_0.0004_s"] = timed(lambda: stock.receive(0.0004))
    finally:
        stock.close()
    return res


# ---------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="stale,answering,fallback,can")
    ap.add_argument("--seconds", type=float, default=10.0, help="steady flight for 'answering'")
    ap.add_argument("--episodes", type=int, default=5, help="freezes for 'stale'")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    only = set(a.only.split(","))
    res = {"cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory(prefix="bench_realtime_") as tmp:
        tmp = Path(tmp)
        if "stale" in only:
            res["stale"] = stale(tmp / "stale", a.episodes)
        if "answering" in only:
            res["answering"] = answering(tmp / "answering", a.seconds)
        if "fallback" in only:
            res["fallback"] = fallback(tmp / "fallback")
        if "can" in only:
            res["can"] = can_waits()
    if a.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"machine: {res['cpus']} CPUs, load average {res['load_avg_1min']:.2f}")
    if "stale" in res:
        eps = res["stale"]["episodes"]
        print(f"stale: {len(eps)} freezes of the plant (SIGSTOP 0.35 s), from mavaug's .tlog")
        for e in eps:
            z = f"{e['zero_ms']:6.1f}" if e["zero_ms"] is not None else "  none"
            print(f"  answer {e['answer_ms']:5.2f} ms  detected {e['detect_ms']:5.2f} ms  "
                  f"u_a 0 at {z} ms  from {e['u0_nm']:+.3f} N m in {e['steps']} steps, "
                  f"largest {e['largest_step_pct']:.3f} % of the limit")
        if eps:
            det = [e["detect_ms"] for e in eps]
            zs = [e["zero_ms"] for e in eps if e["zero_ms"] is not None]
            print(f"  detection: best {min(det):.2f} ms, worst {max(det):.2f} ms (target <= "
                  f"{7.5 * DT * 1e3:.0f} ms = 2.5 periods + at most 5 of bursts); zero: worst "
                  f"{max(zs) if zs else float('nan'):.1f} ms (target <= 200 ms); answer: worst "
                  f"{max(e['answer_ms'] for e in eps):.2f} ms (target < 2 ms)")
    if "answering" in res:
        r = res["answering"]
        rates = r["status_rates_hz"]
        print(f"answering: {a.seconds:g} s of steady flight at 500 Hz")
        if rates:
            print(f"  status-line rate: min {min(rates):.1f}, median {_pct(rates, 50):.1f}, max "
                  f"{max(rates):.1f} Hz (target > 400 Hz)")
        print(f"  receive-to-send latency p50 {r['latency_p50_us']:.0f} us, p99 "
              f"{r['latency_p99_us']:.0f} us")
        print(f"  {r['ticks_answered']} ticks answered; the plant flew a u_a on "
              f"{100 * r['share_flown_with_u_a']:.1f} % of them (target >= 90 %), the answer to "
              f"that very tick on {100 * r['share_answered_in_that_tick']:.1f} %")
        print(f"  stale episodes {r['stale_episodes']} ({r['stale_episodes_per_min']:.1f}/min; "
              f"the tests allowed 3 per run); plant overruns {r['plant_overruns']}, u_a timeouts "
              f"{r['plant_ua_timeouts']}")
        print(f"  stop (SIGINT): exit {r['stop_exit_rc']} after {r['stop_to_exit_s']:.2f} s; "
              f"ramp-out {'finished' if r['ramp_out_finished'] else 'CUT SHORT'} (deadline "
              f"{r['ramp_out_deadline_s']:g} s of wall time)")
    if "fallback" in res:
        r = res["fallback"]
        print("fallback: SIGKILL mavaug, start another")
        print(f"  restart to its first answer: {r['restart_to_first_answer_wall_s']:.2f} s wall")
        print(f"  1 s after it is back: {100 * r['after_back_share_answered_in_that_tick']:.1f} % "
              f"answered in that very tick (target > 90 %), "
              f"{100 * r['after_back_share_without_u_a']:.2f} % flown without a u_a (target < 2 %)")
    if "can" in res:
        r = res["can"]
        print("can: waits on a virtual bus")
        print(f"  ours: receive(0.0004) {1e3 * r['ours_receive_0.0004_s']:.2f} ms (target < 100), "
              f"receive(0.05) {1e3 * r['ours_receive_0.05_s']:.1f} ms (target 40 to 500), "
              f"node spin(0.05) {1e3 * r['ours_node_spin_0.05_s']:.1f} ms (target < 1000)")
        print(f"  stock driver: receive(0.0004) {1e3 * r['stock_receive_0.0004_s']:.0f} ms "
              f"(the timeout taken as ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
