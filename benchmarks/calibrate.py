"""Calibrate the baseline gains so the nominal row of paper-load lands on the paper's.

The paper gives neither the inertia, damping, motor lag and delay nor the baseline gains. With the
plant's unknowns at the starting point of docs/DESIGN.md §4, this grid searches attitude P, rate P
and rate I and scores the nominal (adaptation off) row against 1.07 s / 4.61 deg / 2.80 deg by the
largest relative error. It prints the best points; the chosen one is written by hand into
configs/vehicle.toml, with this script named in its comment. Run: python benchmarks/calibrate.py
"""

from __future__ import annotations

import dataclasses
import itertools

from mavaug import engine, metrics
from mavaug.config import law_for, load_scenario

PAPER = (1.07, 4.61, 2.80)


def score(row):
    got = (row.reaction_s, row.max_error_deg, row.avg_error_deg)
    return max(abs(g - p) / p for g, p in zip(got, PAPER))


def main():
    sc = load_scenario("paper-load")
    off = law_for("off", sc)
    t0, win = sc.config.disturbance_t_s, sc.config.window_s
    results = []
    for ap, rp, ri in itertools.product((2.4, 2.7, 3.0, 3.3), (5.7, 6.5, 7.5, 8.5),
                                        (1.0, 1.25, 1.5, 1.75)):
        base = dataclasses.replace(sc.vehicle.baseline, attitude_p_1_s=(ap, ap, 2.0),
                                   rate_p_nm_s_rad=(rp, rp, 1.0), rate_i_nm_rad=(ri, ri, 0.3))
        veh = dataclasses.replace(sc.vehicle, baseline=base)
        des = engine.run(sc, off, events=False, vehicle=veh, duration_s=t0 + win + 0.1,
                         record=False)
        r = engine.run(sc, off, vehicle=veh, duration_s=t0 + win + 0.1, record=False)
        row = metrics.indicators(r.t_s, r.theta_rad, des.theta_rad, t0, win)
        results.append((score(row), ap, rp, ri, row))
    results.sort(key=lambda x: x[0])
    print("score  att_P  rate_P  rate_I  reaction_s  max_err_deg  avg_err_deg")
    for s, ap, rp, ri, row in results[:8]:
        print(f"{s:5.3f}  {ap:5.2f}  {rp:6.2f}  {ri:6.2f}  {row.reaction_s:10.3f}  "
              f"{row.max_error_deg:11.3f}  {row.avg_error_deg:11.3f}")


if __name__ == "__main__":
    main()
