"""Ticks in bursts and with jitter, in real time: stale events and the share of ticks that fly u_a.

    python benchmarks/bench_bursts.py [--modes pass,bunch,jitter] [--seconds 10] [--pauses 3]
                                      [--json]

``sitl-plant --realtime`` (configs/vehicle.toml, 0.5 kg on arm 3 from 0.3 s: u_a ~ -1.37 N m),
``tests/support/burst_relay.py`` and ``mavaug connect`` as separate processes on 127.0.0.1. The
relay delivers the vehicle's ticks to mavaug as they come (``pass``), 2 or 3 at a time every 5
to 6 ms (``bunch``, like ArduPilot's SITL), or each 2 +- 2 ms late in order (``jitter``); mavaug's
answers go back at once. Once mavaug holds the load, for ``--seconds``:

- mavaug's stale events (its CSV's ``stale_events``), and how many of them followed a tick that
  came later than the 10 ms burst allowance (a process or the link stalled:
  ``burst_relay.stale_events_explained``), and its stale ticks;
- the arrival gaps over 5 ms mavaug saw (each a stale event by the old arrival-gap rule);
- from the plant's CSV, the share of its ticks that flew mavaug's u_a holding the load (a valid
  u_a below -1.0 N m; ``burst_relay.flown_share``), and that flew any valid u_a;
- the relay's ticks per release, release gaps and holds.

Then ``--pauses`` times the relay forwards nothing for 100 ms: from mavaug's .tlog, the time from
the last tick to the first stale-fade output (``detect_ms``) and the fade's largest step. Figures
only: nothing here is asserted (tests/system/test_burst_relay.py asserts the behaviour).
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # tests/support

from mavaug.mavlink.links.udp import free_udp_port  # noqa: E402
from support.burst_relay import (arrivals, flown_share, pause_fades,  # noqa: E402
                                 stale_events_explained)
from support.procenv import child_env  # noqa: E402

# the same helpers as the real-time benchmark beside it (benchmarks/ is sys.path[0] here)
from bench_realtime import _csv_last, _wait  # noqa: E402

PY = sys.executable
MAVAUG = [PY, "-c", "import sys; from mavaug.cli import main; sys.argv[0] = 'mavaug'; main()"]
PLANT = [PY, "-m", "sitl_plant.cli"]
RELAY = [PY, str(ROOT / "tests" / "support" / "burst_relay.py")]


class _Proc:
    def __init__(self, argv, work: Path, name: str):
        self.out_path, self.err_path = work / f"{name}.out", work / f"{name}.err"
        self._o, self._e = open(self.out_path, "wb"), open(self.err_path, "wb")
        self.p = subprocess.Popen(argv, stdout=self._o, stderr=self._e, env=child_env(ROOT),
                                  cwd=str(ROOT))

    @property
    def out(self) -> str:
        return self.out_path.read_text(errors="replace")

    def stop(self, sig=signal.SIGINT, timeout=60.0):
        if self.p.poll() is None:
            self.p.send_signal(sig)
            try:
                self.p.wait(timeout)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(10)
        self._o.close()
        self._e.close()


def _read_csv(path):
    import numpy as np
    text = Path(path).read_text()
    lines = text.splitlines()
    if not text.endswith("\n"):
        lines = lines[:-1]
    names = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:]]
    data = np.array([[float(x) for x in r] for r in rows if len(r) == len(names)])
    return np.rec.fromarrays(data.reshape(-1, len(names)).T, names=names)


def one_mode(work: Path, mode: str, seconds: float, pauses: int) -> dict:
    import numpy as np
    work.mkdir(parents=True, exist_ok=True)
    vport, cport = free_udp_port(), free_udp_port()
    scen = work / "load.toml"
    scen.write_text(f'[scenario]\nname = "load"\nvehicle = '
                    f'"{(ROOT / "configs" / "vehicle.toml").as_posix()}"\nduration_s = 3600.0\n'
                    '[[events]]\nt_s = 0.3\nkind = "load"\narm = 3\nmass_kg = 0.5\n')
    csv, tlog, pcsv = work / "mavaug.csv", work / "mavaug.tlog", work / "plant.csv"
    rjson = work / "relay.json"
    relay = _Proc(RELAY + [str(vport), str(cport), str(rjson), "--mode", mode], work, "relay")
    procs = [relay]
    try:
        _wait(lambda: "relay: ready" in relay.out, 30, "the relay")
        m = _Proc(MAVAUG + ["connect", f"udp:127.0.0.1:{cport}", "--law", "l1", "--config",
                            str(scen), "--csv", str(csv), "--log", str(tlog)], work, "mavaug")
        procs.append(m)
        plant = _Proc(PLANT + ["--realtime", "--scenario", str(scen), "--out",
                               f"udpout:127.0.0.1:{vport}", "--csv", str(pcsv), "--quiet"],
                      work, "plant")
        procs.append(plant)
        _wait(lambda: (r := _csv_last(csv)).get("gain", 0) == 1.0 and r["u_a_pitch_nm"] < -1.0, 60,
              "mavaug holding the load")
        t0 = _csv_last(csv)["t_s"]
        time.sleep(seconds)
        t1 = _csv_last(csv)["t_s"]
        for k in range(pauses):
            relay.p.send_signal(signal.SIGUSR1)
            _wait(lambda k=k: relay.out.count("relay: paused") > k, 30, "the pause")
            _wait(lambda: (r := _csv_last(csv)).get("gain", 0) == 1.0 and r["u_a_pitch_nm"] < -1.0
                  and r["stale"] == 0, 60, "mavaug holding the load again")
            time.sleep(0.2)
        plant.stop()
        m.stop()
        relay.stop(signal.SIGTERM)
    finally:
        for p in procs:
            p.stop(signal.SIGKILL, 10)
    d, p = _read_csv(csv), _read_csv(pcsv)
    r = json.loads(rjson.read_text())
    share, n, valid, of_valid = flown_share(p, t0, t1)
    wd = (d["t_s"] >= t0) & (d["t_s"] <= t1)
    ev = d["stale_events"][wd]
    fades = [f for f in pause_fades(tlog, r["pauses"]) if f is not None]
    explained, unexplained = stale_events_explained(d, tlog, t0, t1)
    t_rx, stamp = arrivals(tlog)
    wr = (stamp >= t0) & (stamp <= t1)
    notes = [ln for ln in m.out.splitlines() if "measured" in ln or "SIM_" in ln]
    return {"mode": mode, "window_s": float(t1 - t0), "plant_ticks": n,
            "stale_events": int(ev[-1] - ev[0]) if len(ev) else None,
            "stale_events_after_a_late_tick": len(explained),
            "stale_events_unexplained": len(unexplained),
            "stale_ticks": int(np.count_nonzero(d["stale"][wd])),
            "arrival_gaps_over_5ms": int(np.count_nonzero(np.diff(t_rx[wr]) > 0.005)),
            "share_flown_holding_load": share,
            "share_flown_any_valid_u_a": valid,
            "share_of_valid_holding_load": of_valid,
            "relay_mean_ticks_per_release": r["mean_ticks_per_release"],
            "relay_release_gap_ms": r["release_gap_ms"], "relay_hold_ms": r["hold_ms"],
            "pause_detect_ms": [f["detect_ms"] for f in fades],
            "pause_fade_steps": [max(0, f["answers"] - 1) for f in fades],
            "pause_largest_step_pct": [f["largest_step_pct"] for f in fades],
            "mavaug_notes": notes}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", default="pass,bunch,jitter")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--pauses", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--work", help="keep the runs' files in this directory")
    a = ap.parse_args(argv)
    res = []
    with tempfile.TemporaryDirectory() as tmp:
        if a.work:
            tmp = a.work
        for mode in a.modes.split(","):
            res.append(one_mode(Path(tmp) / mode, mode, a.seconds, a.pauses))
            if not a.json:
                r = res[-1]
                det = ", ".join(f"{x:.1f}" for x in r["pause_detect_ms"] if x is not None)
                print(f"{mode:7s} {r['window_s']:5.1f} s, {r['plant_ticks']} plant ticks: "
                      f"stale events {r['stale_events']} ({r['stale_events_after_a_late_tick']}"
                      f" after a tick > 10 ms late), stale ticks {r['stale_ticks']}, arrival "
                      f"gaps > 5 ms {r['arrival_gaps_over_5ms']}; "
                      f"u_a flown holding the load on {100 * r['share_flown_holding_load']:.2f} %"
                      f" (a valid u_a on {100 * r['share_flown_any_valid_u_a']:.2f} %, of "
                      f"those {100 * r['share_of_valid_holding_load']:.2f} % holding it); relay "
                      f"{r['relay_mean_ticks_per_release'] or 0:.2f} ticks/release, gap p50 "
                      f"{r['relay_release_gap_ms']['p50'] or 0:.2f} ms, hold p50/max "
                      f"{r['relay_hold_ms']['p50']:.2f}/{r['relay_hold_ms']['max']:.2f} ms; "
                      f"100 ms pause: stale detected after [{det}] ms, largest fade step "
                      f"{max(r['pause_largest_step_pct'], default=0):.2f} % of the limit",
                      flush=True)
                for ln in r["mavaug_notes"]:
                    print(f"        {ln}")
    if a.json:
        print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
