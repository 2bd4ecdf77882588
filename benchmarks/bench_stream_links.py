"""Byte rates and load indicators of sitl-plant + mavaug connect over UDP, TCP and a pty at a baud.

    python benchmarks/bench_stream_links.py [--runs 3] [--duration 4] [--load-at 2]
                                            [--baud 921600] [--json]

1. What the vehicle's 500 Hz tick costs on the wire (MAVLink 2 frames as the encoder makes them,
   no signing): HIGHRES_IMU, ATTITUDE, ATTITUDE_QUATERNION, ACTUATOR_CONTROL_TARGET, and the pair
   the law needs, in bytes/s against BAUD/10 (8N1).
2. Lockstep, one run per transport: the load's indicators (reaction time, max and average error,
   the energy of u_a over the window) and their relative difference to the UDP run (0 when every
   frame arrives whole).
3. Real time, ``--runs`` runs per transport, interleaved (udp, tcp, pty, udp, ...): the same
   indicators (median), their differences to UDP's median, the spread of UDP's own runs (the
   floor a transport's difference is read against), the share of ticks flown with a u_a, the
   status line's byte rates on the pty, the telemetry the vehicle left out to fit, and each
   run's stale events and missed ticks at the companion (no attack: a transport should add none).

The machine's load moves the real-time figures (stalls make the companion stale); the load
average and the same-run calibration figure are printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # the helpers shared with the tests: tests/support/

from support.calibration import calibration_ns  # noqa: E402
from support.stream_links import differences, one_run  # noqa: E402

KEYS = ("reaction_s", "max_error_deg", "avg_error_deg", "energy_u_a")


def wire_cost(baud: int) -> dict:
    from mavaug.mavlink import codec
    e = codec.Encoder(*codec.PLANT)
    t_us = 123_456_789
    sizes = {
        "HIGHRES_IMU": len(e.highres_imu(t_us, (0.1, -0.2, 0.3), (0.1, 0.2, -9.8))),
        "ATTITUDE": len(e.attitude(t_us // 1000, (0.01, -0.02, 0.5), (0.1, -0.2, 0.3))),
        "ATTITUDE_QUATERNION": len(e.attitude_quaternion(t_us // 1000, (0.99, 0.01, -0.1, 0.05),
                                                         (0.1, -0.2, 0.3))),
        "ACTUATOR_CONTROL_TARGET": len(e.actuator_control_target(t_us, (0.1, -0.2, 0.03))),
    }
    cap = baud / 10.0
    tick = sum(sizes.values())
    pair = sizes["HIGHRES_IMU"] + sizes["ACTUATOR_CONTROL_TARGET"]
    return {"bytes": sizes, "tick_bytes": tick, "tick_bytes_s": 500 * tick,
            "pair_bytes_s": 500 * pair, "capacity_bytes_s": cap,
            "tick_share": 500 * tick / cap, "pair_share": 500 * pair / cap}


def stale_missed(mavaug_out: str) -> tuple:
    """``(stale events, missed ticks)`` from the companion's final line (-1 when it has none)."""
    m = re.search(r"mavaug: done: .*?missed(?: ticks)? (\d+), stale events (\d+)", mavaug_out)
    return (int(m.group(2)), int(m.group(1))) if m else (-1, -1)


def _row(name, r, ref=None) -> str:
    s = (f"  {name:10s} reaction {r['reaction_s']:.3f} s  max {r['max_error_deg']:.3f} deg  "
         f"avg {r['avg_error_deg']:.3f} deg  energy {r['energy_u_a']:.3f}  u_a applied "
         f"{100 * r['ua_applied_share']:.1f} %")
    if ref is not None:
        d = differences(r, ref)
        s += "  vs udp: " + " ".join(f"{k.split('_')[0]} {100 * v:+.1f} %" for k, v in d.items())
    return s


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--load-at", type=float, default=2.0)
    ap.add_argument("--baud", type=int, default=921600)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    out = {"load_average": os.getloadavg()[0], "calibration_ns": calibration_ns()}
    w = out["wire"] = wire_cost(a.baud)
    print(f"machine: {os.cpu_count()} CPUs, load average {out['load_average']:.2f}; calibration "
          f"{out['calibration_ns']:.1f} ns per plain-float loop iteration")
    print(f"1. the 500 Hz tick on the wire, against {a.baud} baud ({w['capacity_bytes_s']:.0f} "
          "bytes/s at 8N1):")
    for k, v in w["bytes"].items():
        print(f"  {k:24s} {v:3d} bytes  {500 * v:6d} bytes/s")
    print(f"  {'tick':24s} {w['tick_bytes']:3d} bytes  {w['tick_bytes_s']:6d} bytes/s = "
          f"{100 * w['tick_share']:.1f} % of the capacity")
    print(f"  {'the pair the law needs':24s}      {w['pair_bytes_s']:6d} bytes/s = "
          f"{100 * w['pair_share']:.1f} % (HIGHRES_IMU + ACTUATOR_CONTROL_TARGET)")
    kw = dict(duration_s=a.duration, load_at_s=a.load_at, baud=a.baud)
    with tempfile.TemporaryDirectory(prefix="mavaug-streams-") as tmp:
        tmp = Path(tmp)
        print(f"2. lockstep, {a.duration:g} s, 0.5 kg on arm 3 at {a.load_at:g} s:")
        ls = {tr: one_run(tmp / f"ls-{tr}", tr, lockstep=True, **kw)
              for tr in ("udp", "tcp", "pty")}
        for tr, r in ls.items():
            print(_row(tr, r, None if tr == "udp" else ls["udp"]))
        out["lockstep"] = {tr: {k: r[k] for k in KEYS} for tr, r in ls.items()}
        print(f"3. real time, {a.runs} runs per transport, interleaved:")
        rt = {"udp": [], "tcp": [], "pty": []}
        for i in range(a.runs):
            for tr in rt:
                rt[tr].append(one_run(tmp / f"rt-{tr}-{i}", tr, **kw))
        med = {tr: {k: statistics.median(r[k] for r in runs) for k in
                    (*KEYS, "ua_applied_share")} for tr, runs in rt.items()}
        for tr in rt:
            print(_row(f"{tr} median", med[tr], None if tr == "udp" else med["udp"]))
        sm = {tr: [stale_missed(r["mavaug_out"]) for r in runs] for tr, runs in rt.items()}
        print("  the companion's stale events (missed ticks), run by run: " + "; ".join(
            f"{tr} " + ", ".join(f"{a} ({b})" for a, b in v) for tr, v in sm.items()))
        out["realtime_stale_missed"] = sm
        spread = {k: (max(r[k] for r in rt["udp"]) - min(r[k] for r in rt["udp"]))
                  / med["udp"][k] if med["udp"][k] else 0.0 for k in KEYS}
        print("  udp's own spread (max - min over the median): "
              + " ".join(f"{k.split('_')[0]} {100 * v:.1f} %" for k, v in spread.items()))
        rates = [x for r in rt["pty"] for x in r["link_rates"][1:-1]]  # not the first and last
        if rates:
            rx = statistics.median(x[0] for x in rates)
            tx = statistics.median(x[1] for x in rates)
            print(f"  pty at {a.baud}: the companion's status lines, median: rx {rx:.1f} kB/s, "
                  f"tx {tx:.1f} kB/s of {rates[0][2]:.1f} kB/s ({100 * rx / rates[0][2]:.0f} %)")
            out["pty_rx_kB_s"], out["pty_tx_kB_s"] = rx, tx
        for r in rt["pty"][:1]:
            print("  vehicle summary (pty):", r["summary"].split("drops:", 1)[-1].strip())
        out["realtime_median"] = med
        out["realtime_udp_spread"] = spread
        out["realtime_diff_vs_udp"] = {tr: differences(med[tr], med["udp"])
                                       for tr in ("tcp", "pty")}
    if a.json:
        print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
