"""A stalled or killed companion: the largest step of the applied u_a at the vehicle's motors.

    python benchmarks/bench_stall.py [--random N] [--seed S]

The real programs on loopback fly paper-load (0.5 kg on arm 3 at 7 s, so the companion holds
u_a of about -1.4 N m on pitch, 70 % of the 2 N m limit). At 9 s of vehicle time the companion
is stopped (SIGSTOP) for a while and continued (SIGCONT), or killed (SIGKILL). From the plant's
per-tick CSV, the largest change of the applied pitch u_a from one tick to the next over the
steps of a transition, as a share of the torque limit: a step is a transition's when either of
its ticks flew without a valid u_a, or with a u_a other than the one the companion logged for
the tick that u_a echoes (the vehicle's guard, sitl_plant/ua_guard.py, was holding it back; in
real time the vehicle may fly an earlier tick's answer, which is not a transition). Steps where the
vehicle applied exactly what the companion asked on both ticks are the law's own response
(several per cent a tick at a reference edge or a load onset is right) and are printed apart.
The target is that no transition step exceeds 1 % of the limit.

Rows: the fixed cases (SIGSTOP 0.3 s and 2 s in real time, 2 s in lockstep, SIGKILL in both
modes), then ``--random N`` SIGSTOPs of random length in 0.05-3 s, alternating modes. The first
line is a same-run calibration (ns per plain-float loop iteration).
"""

from __future__ import annotations

import argparse
import random
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/support

from support.calibration import calibration_ns  # noqa: E402
from support.stall import trial  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=4, metavar="N")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    cases = [("realtime", "stop", 0.3), ("realtime", "stop", 2.0), ("lockstep", "stop", 2.0),
             ("realtime", "kill", 0.0), ("lockstep", "kill", 0.0)]
    cases += [(("realtime", "lockstep")[i % 2], "stop", round(rng.uniform(0.05, 3.0), 2))
              for i in range(a.random)]
    print(f"calibration: {calibration_ns():.1f} ns per plain-float loop iteration")
    worst = 0.0
    for mode, action, stop_s in cases:
        with tempfile.TemporaryDirectory() as tmp:
            r = trial(mode, action, stop_s, Path(tmp))
        worst = max(worst, r["max_step_pct"])
        what = f"SIGSTOP {stop_s:.2f} s" if action == "stop" else "SIGKILL"
        print(f"{mode:9s} {what:15s} largest transition step {r['max_step_pct']:5.2f} % of the "
              f"limit (at {r['at_s']:.3f} s, {r['transition_steps']} transition steps; u_a held "
              f"{r['held_nm']:+.2f} N m; {r['invalid_ticks']} ticks without a valid u_a; the "
              f"law's own largest step {r['law_step_pct']:.2f} %)")
    # 0.005 points: the CSV holds the torques to 7 significant digits
    print(f"worst {worst:.2f} % (target <= 1 %): {'PASS' if worst <= 1.005 else 'FAIL'}")


if __name__ == "__main__":
    main()
