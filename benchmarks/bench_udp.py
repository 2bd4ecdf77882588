"""MAVLink-over-UDP performance: lockstep ticks/s, and mavaug's CPU and latency at 1 kHz real time.

    python benchmarks/bench_udp.py [--runs 3] [--rt-seconds 10] [--json]

1. Lockstep: ``sitl-plant --lockstep`` (a subprocess) against the companion runtime (this
   process), paper-load, 20 s of vehicle time at 500 Hz = 10,000 ticks. Printed: the loop's
   ticks/s (the plant's own count, from its first to its last tick; target >= 5,000), the run's
   wall time including process start-up, lockstep misses, receive-to-send latency.
2. Real time at 1 kHz: ``sitl-plant --realtime`` with the control rate overridden to 1 kHz, and
   ``mavaug connect`` as a separate process. Printed: mavaug's CPU share of one core
   (utime + stime from /proc over the steady part; target <= 20 %) and its receive-to-send
   latency p50 / p99 over the run (from mavaug's own summary; target p99 <= 200 us). Latency is
   measured from the return of ``recvfrom`` to the call of ``sendto`` of the answer.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # tests/support

from mavaug.companion import Companion  # noqa: E402
from support.calibration import calibration_ns  # noqa: E402
from support.procenv import child_env  # noqa: E402
from mavaug.config import law_for, load_scenario  # noqa: E402
from mavaug.mavlink.links.udp import UdpLink, free_udp_port  # noqa: E402


def _env():
    return child_env(ROOT)


def lockstep_run(tmp: Path, law: str = "l1") -> dict:
    sc = load_scenario("paper-load")
    link = UdpLink("udp:127.0.0.1:0")
    port = link.local_address[1]
    stats = tmp / "plant.json"
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "sitl_plant.cli", "--scenario", "paper-load",
                             "--lockstep", "--out", f"udpout:127.0.0.1:{port}", "--wait-companion",
                             "30", "--quiet", "--stats-json", str(stats)],
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    comp = Companion(link, law_for(law, sc), sc.vehicle, quiet=True, out=lambda s: None)
    comp.connect(30.0)
    st = comp.run(until=lambda: proc.poll() is not None)
    comp.close()
    proc.wait(30)
    wall = time.monotonic() - t0
    ps = json.loads(stats.read_text())
    return {"ticks": ps["ticks"], "loop_ticks_per_s": ps["ticks_per_s"], "run_wall_s": wall,
            "lockstep_misses": ps["lockstep_misses"],
            "latency_p50_us": st.latency_percentile_us(50),
            "latency_p99_us": st.latency_percentile_us(99)}


def _cpu_s(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def realtime_1khz(tmp: Path, seconds: float) -> dict:
    scen = tmp / "rt1k.toml"
    vehicle = (ROOT / "configs" / "vehicle.toml").as_posix()
    scen.write_text(f'[scenario]\nname = "rt1k"\nvehicle = "{vehicle}"\n'
                    f"duration_s = {seconds + 4.0}\n"
                    '[reference]\nkind = "pulse"\naxis = "pitch"\namplitude_deg = 30.0\n'
                    'start_s = 1.0\nperiod_s = 10.0\nduty = 0.5\n'
                    '[[events]]\nt_s = 3.0\nkind = "load"\narm = 3\nmass_kg = 0.5\n'
                    '[vehicle_overrides]\ncontrol_rate_hz = 1000.0\nphysics_rate_hz = 4000.0\n')
    port = free_udp_port()
    mav = subprocess.Popen([sys.executable, "-c",
                            "import sys; from mavaug.cli import main; sys.argv[0]='mavaug'; main()",
                            "connect", f"udp:127.0.0.1:{port}", "--law", "l1",
                            "--config", str(scen),
                            "--duration", str(seconds + 5.5)],
                           env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    plant = subprocess.Popen([sys.executable, "-m", "sitl_plant.cli", "--scenario", str(scen),
                              "--realtime", "--out", f"udpout:127.0.0.1:{port}", "--quiet",
                              "--stats-json", str(tmp / "rt.json")],
                             env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(2.5)  # connect, then let it settle
    c0, w0 = _cpu_s(mav.pid), time.monotonic()
    time.sleep(seconds - 1.0)
    c1, w1 = _cpu_s(mav.pid), time.monotonic()
    out, err = mav.communicate(timeout=60)
    plant.wait(60)
    m = re.search(r"done: (\d+) ticks in ([\d.]+) s, latency p50 (\d+) us p99 (\d+) us", out)
    if not m:
        raise RuntimeError(f"mavaug did not finish cleanly:\n{out}\n{err}")
    rates = [float(x) for x in re.findall(r"rate\s+([\d.]+) Hz", out)]
    ps = json.loads((tmp / "rt.json").read_text())
    return {"cpu_percent_of_one_core": 100.0 * (c1 - c0) / (w1 - w0),
            "latency_p50_us": float(m.group(3)), "latency_p99_us": float(m.group(4)),
            "ticks_answered": int(m.group(1)), "median_rate_hz": sorted(rates)[len(rates) // 2],
            "plant_ua_timeouts": ps["ua_timeout_ticks"], "plant_overruns": ps["overruns"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--rt-seconds", type=float, default=10.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        ls = [lockstep_run(tmp) for _ in range(a.runs)]
        rt = realtime_1khz(tmp, a.rt_seconds)
    best = max(ls, key=lambda r: r["loop_ticks_per_s"])
    res = {"lockstep": {"runs": ls, "best_loop_ticks_per_s": best["loop_ticks_per_s"],
                        "median_loop_ticks_per_s":
                            sorted(r["loop_ticks_per_s"] for r in ls)[len(ls) // 2]},
           "realtime_1khz": rt, "cpus": os.cpu_count(), "load_avg": os.getloadavg()}
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; calibration "
          f"{calibration_ns():.1f} ns per plain-float loop iteration")
    print("lockstep over UDP, paper-load 20 s at 500 Hz (10,000 ticks), L1 engaged:")
    for r in ls:
        print(f"  loop {r['loop_ticks_per_s']:7.0f} ticks/s   run incl. start-up "
              f"{r['run_wall_s']:.2f} s"
              f"   misses {r['lockstep_misses']}   latency p50 {r['latency_p50_us']:.0f} us"
              f" p99 {r['latency_p99_us']:.0f} us")
    print(f"  median {res['lockstep']['median_loop_ticks_per_s']:.0f} ticks/s (target >= 5000)")
    print(f"real time at 1 kHz, mavaug connect as its own process ({a.rt_seconds:g} s):")
    print(f"  CPU {rt['cpu_percent_of_one_core']:.1f} % of one core (target <= 20 %)")
    print(f"  receive-to-send latency p50 {rt['latency_p50_us']:.0f} us, p99 "
          f"{rt['latency_p99_us']:.0f} us (target p99 <= 200 us)")
    print(f"  answered {rt['ticks_answered']} ticks, median status-line rate "
          f"{rt['median_rate_hz']:.0f} Hz; plant: u_a timeouts {rt['plant_ua_timeouts']}, "
          f"overruns {rt['plant_overruns']}")


if __name__ == "__main__":
    main()
